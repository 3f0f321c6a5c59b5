"""Scenario files: TOML -> validated, frozen dataclasses (:mod:`statetime.scenario.model`).

Every key, default and check is listed in ``docs/scenarios.md``. Parsing happens once,
here; solvers receive typed objects, never dictionaries. Any problem raises
:class:`~statetime.errors.ScenarioError` naming the file and the key path.
"""

from __future__ import annotations

import importlib.resources
import json
import math
import os
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

import statetime.scenario.model as scenario_model
from statetime.errors import ScenarioError, UsageError, did_you_mean
from statetime.models import model_class
from statetime.models.frames import dcm_from_tilt
from statetime.quadrature import minimum_points
from statetime.sampling import MAX_ROWS as MAX_SAMPLE_ROWS  # the 30 s flight at 1e-5 s is 3e6
from statetime.scenario.model import (  # noqa: F401  (re-exported: the public names of the model)
    AXISYMMETRY_TOL,
    EXUDYN_INTEGRATORS,
    FORMULATIONS,
    GATE_KEYS,
    KINEMATICS,
    LINEAR_SOLVERS,
    LINEARIZATIONS,
    MAX_ELEMENTS_PER_INTERVAL,
    MAX_MESH_LEVELS,
    MAX_NEWTON,
    MAX_QUADRATURE_POINTS,
    MAX_STEPS,
    MIN_RTOL,
    NAME_PATTERN,
    NEWTON_VARIANTS,
    ORTHONORMAL_TOL,
    SLAB_INTERFACES,
    STRATEGIES,
    TRIANGLE_ROUNDING,
    Aero,
    Craft,
    Environment,
    Gates,
    Initial,
    Limits,
    OutputSettings,
    Pulses,
    ReferenceSettings,
    Scenario,
    StatetimeSettings,
)  # fmt: skip
from statetime.scenario.model import formulation as registered_formulation
from statetime.scenario.parse import (
    MAX_SCENARIO_BYTES,
    Table,
    check_regular_file,
    perturbed_document,
    read_number_table,
)
from statetime.scenario.pulse_train import parse_pulses
from statetime.scenario.schema import FILE_KEYS, declared, read_keys

MAX_TABLE_ROWS = 100_000  # aerodynamic table rows: far more than any measured C11 law has
TABLE_COLUMNS = ("c11", "lift", "drag", "moment")  # the header of an aerodynamic table CSV
# The largest characteristic magnitude (speed, rate, force, ...) that a scenario may imply: its
# square and its products with the others stay far from overflow (1e308).
MAX_MAGNITUDE = 1e100


def bundled_scenarios() -> Path:
    """The folder of the scenario files that ship with the package (``statetime.scenarios``;
    in a checkout the top-level ``scenarios/``). Benchmark-size ones are in its ``scale/``."""
    return Path(str(importlib.resources.files("statetime.scenarios")))


def scenario_path(path: str | Path) -> Path:
    """``path`` itself if it exists, else the bundled scenario of that name (``type200-3s``,
    ``scale/type200-15s``, with or without ``.toml``); else ``path`` unchanged (reading it
    then fails with the file named)."""
    path = Path(path)
    if path.exists() or path.is_absolute():
        return path
    bundled = bundled_scenarios() / path.with_suffix(".toml")
    return bundled if bundled.is_file() else path


def bundled_names() -> list[str]:
    """The bundled scenarios' names, as :func:`scenario_path` takes them (``type200-3s``, ``scale/type200-15s``)."""
    root = bundled_scenarios()
    return sorted(p.relative_to(root).with_suffix("").as_posix() for p in root.rglob("*.toml"))


def _bundled_hint(path: Path) -> str:
    """`` (did you mean 'x'?); bundled: a, b, ...`` for a name that is not a file (a mistyped bundled one)."""
    names = bundled_names()
    typed = path.with_suffix("").as_posix() if path.suffix == ".toml" else path.as_posix()
    return f"{did_you_mean(typed, names)}; bundled: {', '.join(names)}"


def load_scenario(path: str | Path, settings: dict[str, object] | None = None, *,
                  origin: str = "--set") -> Scenario:  # fmt: skip
    """Read and validate one scenario TOML file, or a bundled scenario by name (see
    :func:`scenario_path`), with ``settings`` (key path -> value, as ``--set`` gives them)
    applied to the file's own document before it is validated (:func:`overridden`).

    Raises
    ------
    ScenarioError
        If the file cannot be read or parsed, or any key is unknown, mistyped, non-finite
        or physically impossible. The message names the file and the key path.
    """
    path = scenario_path(path)
    source = str(path)
    check_regular_file(path, source, "", MAX_SCENARIO_BYTES)
    try:
        text = path.read_bytes().decode("utf-8-sig")  # a byte-order mark is not part of the TOML
    except FileNotFoundError as exc:
        if path.is_absolute():
            raise ScenarioError(source, "", f"cannot read file ({exc.strerror or exc})") from None
        raise ScenarioError(source, "", f"no such file, nor a bundled scenario{_bundled_hint(path)}") from None
    except OSError as exc:
        raise ScenarioError(source, "", f"cannot read file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(source, "", f"not UTF-8 text (byte {exc.start}): is it a scenario file?") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "", f"not valid TOML ({exc})") from None
    except ValueError as exc:  # e.g. an integer literal of more than 4300 digits
        raise ScenarioError(source, "", f"not valid TOML ({exc})") from None
    except RecursionError:
        raise ScenarioError(source, "", f"arrays or tables nested more deeply than Python can read; a scenario "
                            f"nests at most {MAX_NESTING}") from None  # fmt: skip
    check_nesting(data, source)
    data = perturbed_document(data, path.name)
    if not settings:
        return scenario_from_dict(data, source=source, base_dir=path.parent)
    try:
        return scenario_from_dict(overridden(data, settings, source, origin), source=source, base_dir=path.parent)
    except ScenarioError as exc:
        raise _from(exc, settings, origin) from None


def scenario_from_dict(data: dict, *, source: str = "<dict>", base_dir: Path | None = None) -> Scenario:
    """Validate a parsed TOML document (a dict) into a :class:`Scenario`."""
    top = Table(data, "", source)
    keys = read_keys(top, Scenario)
    name, duration, description, tags = keys["name"], keys["duration"], keys["description"], keys["tags"]
    if not re.fullmatch(NAME_PATTERN, name):
        raise ScenarioError(source, "name", f"must be 1-64 letters, digits, '.', '_' or '-', starting with a letter "
                                            f"or digit (it names output folders), got {name!r}")  # fmt: skip

    _unknown_sections(top)
    body = model_class(keys["model"])
    _unread_sections(top, body)
    rigid = "craft" in body.sections  # the rigid body's sections: required by it, refused by a model of other fields
    craft = _craft(top.table("craft", required=True)) if rigid else None
    environment = _declared(top.table("environment"), Environment)
    aero = _aero(top.table("aero"), base_dir or Path("."))
    initial = _initial(top.table("initial", required=True)) if rigid else None
    parameters = _parameters(top.table("parameters"), body)
    pulses = parse_pulses(top.table("pulses"), duration, base_dir or Path("."))
    statetime = _statetime(top.table("statetime"))
    reference = _declared(top.table("reference"), ReferenceSettings)
    output = _output(top.table("output"))
    gates = _declared(top.table("gates"), Gates) if rigid else _field_gates(top.table("gates"), body)
    limits = _declared(top.table("limits"), Limits)
    _misplaced_keys(top)
    top.finish()
    if output.sample != "nodes" and duration / output.sample > MAX_SAMPLE_ROWS:
        raise ScenarioError(source, "output.sample", f"{output.sample:g} s over {duration:g} s is "
                            f"{duration / output.sample:.3g} sample rows; at most {MAX_SAMPLE_ROWS:.0e}")  # fmt: skip
    if statetime.pulse_offset and aero.linearization == "sliding":
        message = "the sliding linearisation expands about the state just after each pulse: use pulse_offset = 0"
        raise ScenarioError(source, "statetime.pulse_offset", message)
    scenario = Scenario(
        name=name,
        duration=duration,
        craft=craft,
        initial=initial,
        description=description,
        tags=tags,
        model=keys["model"],
        parameters=parameters,
        environment=environment,
        aero=aero,
        pulses=pulses,
        statetime=statetime,
        reference=reference,
        output=output,
        gates=gates,
        limits=limits,
        source=source,
    )
    _check_magnitudes(scenario)
    model_class(scenario.model).validate(scenario)  # what only the model knows it cannot state

    def fail(key: str, message: str):
        raise ScenarioError(source, f"statetime.{key}", message)

    # what the model's own discretisation of the formulation can carry (a generic one: fewer backends)
    try:
        discretisation = registered_formulation(scenario.statetime.formulation, scenario.model)
    except UsageError as error:
        raise ScenarioError(source, "statetime.formulation", str(error)) from None
    discretisation.check_settings(scenario.statetime, fail)
    return scenario


def _unknown_sections(top: Table) -> None:
    """A table at the top level that is no section (``[crafts]``) is refused as what it is, before a
    section it was meant to be is reported missing."""
    sections = [*(k.name for k in declared(Scenario) if k.kind == "table"), "parameters"]
    for name in top.unread():
        if isinstance(top.data[name], dict) and name not in sections:
            top.fail(name, f"unknown section [{name}]{did_you_mean(name, sections)}; the sections: "
                           f"{', '.join(sections)}")  # fmt: skip


def _unread_sections(top: Table, body) -> None:
    """A section of the rigid body's (``[craft]``, ``[aero]``) in the file of a model that reads none
    is refused naming it: its numbers would describe nothing."""
    for name in ("craft", "initial", "environment", "aero"):
        if top.has(name) and name not in body.sections:
            top.fail(name, f"model {body.name!r} reads no [{name}] (a rigid body's section; a model's own numbers "
                           "go in [parameters]): remove it")  # fmt: skip


def _parameters(t: Table, body) -> tuple[tuple[str, Any], ...]:
    """``[parameters]``: the model's declared parameters (:attr:`statetime.models.Model.parameters`), each
    a number or a list of as many numbers as its default has, the default where not given."""
    declared_here = dict(body.parameters)
    if t.data and not declared_here:
        t.fail(next(iter(t.data)), f"model {body.name!r} declares no parameters: remove [parameters]")
    out = []
    for name, parameter in declared_here.items():
        if isinstance(parameter.default, tuple):
            value = tuple(t.vector(name, len(parameter.default), list(parameter.default)))
        else:
            value = t.number(name, parameter.default)
        out.append((name, value))
    for name in t.unread():
        t.fail(name, f"unknown parameter of model {body.name!r}{did_you_mean(name, declared_here)}; its parameters: "
                     f"{', '.join(declared_here)}")  # fmt: skip
    return tuple(out)


def _field_gates(t: Table, body) -> Gates:
    """``[gates]`` of a model of fields other than the rigid body's: one gate per field, by its name
    (max |y_f - y_f_ref| in the field's unit), each > 0."""
    names = [f.name for f in body.state.fields]
    gates = []
    for name in list(t.data):
        if name not in names:
            t.fail(name, f"model {body.name!r} has no field {name!r}{did_you_mean(name, names)}; its gates are its "
                         f"fields: {', '.join(names)}")  # fmt: skip
        value = t.number(name)
        if not value > 0:
            t.fail(name, f"must be > 0, got {value}")
        gates.append((name, value))
    t.finish()
    return Gates(fields=tuple(gates))


def _misplaced_keys(top: Table) -> None:
    """A top-level key that is a section's key (``order = 3`` for ``statetime.order``, from a file or
    ``--set order=3``) is refused naming the section's key."""
    sections = {k.name: k.section for k in declared(Scenario) if k.kind == "table"}
    for name in top.unread():
        owners = [f"{section}.{name}" for section, cls in sections.items() if name in {k.name for k in declared(cls)}]
        owners += [key for key in FILE_KEYS if key.rpartition(".")[2] == name]
        if owners:
            top.fail(name, f"unknown key at the top level (did you mean {' or '.join(repr(o) for o in owners)}?)")


def _declared(t: Table, section: type):
    """A section whose keys have no form of their own and no rule between them: its declarations'."""
    value = section(**read_keys(t, section))
    t.finish()
    return value


def _craft(t: Table) -> Craft:
    keys = read_keys(t, Craft)
    mass, inertia, spin_rate = keys["mass"], list(keys["inertia"]), keys["spin_rate"]
    for i, value in enumerate(inertia):
        if value <= 0:
            t.fail(f"inertia[{i}]", f"must be > 0, got {value}")
    for i in range(3):
        others = sum(inertia) - inertia[i]
        if inertia[i] > others * (1 + TRIANGLE_ROUNDING):
            t.fail(f"inertia[{i}]", f"violates the triangle inequality ({inertia[i]} > {others})")
    axisymmetric = abs(inertia[1] - inertia[2]) <= AXISYMMETRY_TOL * inertia[1]
    if spin_rate != 0 and not axisymmetric:
        t.fail("inertia[2]", "a spinning body (spin_rate != 0) must be axisymmetric: I2 == I3")
    if axisymmetric:  # equal within round-off is equal: every solver then takes the axisymmetric path alike
        inertia[2] = inertia[1]
    t.finish()
    return Craft(mass=mass, inertia=tuple(inertia), spin_rate=spin_rate)


def _aero(t: Table, base_dir: Path) -> Aero:
    keys = read_keys(t, Aero)
    model = keys["model"]
    if model == "table":
        for name in ("lift", "drag", "moment"):
            if t.has(name):
                t.fail(name, "the table model reads its coefficients from aero.table; remove this key")
        rows = _aero_table(t, base_dir)
    elif t.has("table"):
        t.fail("table", f"is read only with model = 'table' (model is {model!r})")
    aero = Aero(**keys, table=rows if model == "table" else ())
    t.finish()
    return aero


def _aero_table(t: Table, base_dir: Path) -> tuple[tuple[float, float, float, float], ...]:
    """``[aero] table``: a CSV file (header ``c11,lift,drag,moment``, relative to the scenario
    file) or inline rows [[C11, cL, cD, cM], ...]; C11 strictly increasing inside [-1, 1] (how many rows
    the law needs is the rigid body's to say: :meth:`statetime.models.rigid_body.model.RigidBody.validate`)."""
    value = t.raw("table", required=True)
    if isinstance(value, str):
        rows = read_number_table(t, "table", base_dir / value, TABLE_COLUMNS, MAX_TABLE_ROWS, "aerodynamic table")
    elif isinstance(value, list):
        if len(value) > MAX_TABLE_ROWS:
            t.fail("table", f"{len(value)} rows; at most {MAX_TABLE_ROWS}")
        rows = [tuple(row) for row in t.matrix("table", len(value), len(TABLE_COLUMNS))]
    else:
        t.fail(
            "table", f"must be a CSV file name or a list of [c11, lift, drag, moment] rows, got {type(value).__name__}"
        )
    c = [row[0] for row in rows]
    if not all(math.isfinite(v) for row in rows for v in row):
        t.fail("table", "every entry must be finite")
    if any(b <= a for a, b in zip(c, c[1:], strict=False)):
        t.fail("table", "C11 (the first column) must be strictly increasing")
    if c and (c[0] < -1.0 or c[-1] > 1.0):
        t.fail("table", f"C11 is a cosine: the rows must lie in [-1, 1], got [{c[0]:g}, {c[-1]:g}]")
    return tuple(tuple(float(v) for v in row) for row in rows)


def _initial(t: Table) -> Initial:
    keys = read_keys(t, Initial)
    if t.has("dcm") and t.has("tilt_deg"):
        t.fail("dcm", "give either tilt_deg or dcm, not both")
    if t.has("dcm"):
        dcm = t.matrix("dcm", 3, 3)
        c = np.asarray(dcm)
        defect = np.linalg.norm(c.T @ c - np.eye(3))
        det = np.linalg.det(c)
        if defect <= ORTHONORMAL_TOL and det < 0:
            t.fail("dcm", f"is a reflection, not a rotation (det = {det:.6g}; must be +1)")
        if defect > ORTHONORMAL_TOL or abs(det - 1) > ORTHONORMAL_TOL:
            t.fail("dcm", f"must be orthonormal with det +1 (|C^T C - I| = {defect:.3g}, det = {det:.6g})")
    else:
        tilt = t.number("tilt_deg", default=FILE_KEYS["initial.tilt_deg"].default)
        bounds = FILE_KEYS["initial.tilt_deg"].schema
        if not bounds["minimum"] <= tilt <= bounds["maximum"]:
            t.fail("tilt_deg", f"must be within [{bounds['minimum']}, {bounds['maximum']}] degrees, got {tilt:g}")
        dcm = dcm_from_tilt(tilt).tolist()
    t.finish()
    return Initial(**keys, dcm=tuple(tuple(float(v) for v in row) for row in dcm))


def _statetime(t: Table) -> StatetimeSettings:
    keys = read_keys(t, StatetimeSettings, skip=("mesh_sequence",))
    continuation = keys["continuation"]
    if not continuation or continuation[0] != 0.0 or continuation[-1] != 1.0:
        t.fail("continuation", "must start at 0.0 and end at 1.0")
    if any(b <= a for a, b in zip(continuation, continuation[1:], strict=False)):
        t.fail("continuation", "must be strictly increasing")
    sequence = tuple(t.number_list("mesh_sequence", default=list(StatetimeSettings().mesh_sequence)))
    if any(m != int(m) or m < 1 for m in sequence):
        t.fail("mesh_sequence", "must list whole numbers of elements per interval, each >= 1")
    if len(sequence) > MAX_MESH_LEVELS:  # each level solves the whole flight (and nests the next)
        t.fail("mesh_sequence", f"lists {len(sequence)} coarser meshes; at most {MAX_MESH_LEVELS} (each one solves the "
                                "whole flight: two or three are the ones that pay)")  # fmt: skip
    sequence = tuple(int(m) for m in sequence)
    if any(b <= a for a, b in zip(sequence, sequence[1:], strict=False)):
        t.fail("mesh_sequence", "must be strictly increasing (coarsest first)")
    settings = StatetimeSettings(**keys, mesh_sequence=sequence)
    if sequence and settings.strategy != "newton":
        t.fail("mesh_sequence", "sequences the whole-flight Newton: it needs strategy = 'newton'")
    if sequence and sequence[-1] >= settings.elements_per_interval:
        t.fail("mesh_sequence", f"must be coarser than elements_per_interval = {settings.elements_per_interval}")
    if settings.tolerance and settings.pulse_offset:
        t.fail("tolerance", "adapts meshes whose pulses sit on element boundaries: it needs pulse_offset = 0")
    if settings.tolerance and sequence:
        t.fail("tolerance", "starts from elements_per_interval and refines it: leave mesh_sequence out")
    registered_formulation(settings.formulation).check_settings(settings, t.fail)  # its orders, backends, pulse offsets
    minimum = minimum_points(settings.order)
    if 0 < settings.quadrature_points < minimum:
        t.fail("quadrature_points", f"must be 0 (automatic) or >= {minimum} for order {settings.order}")
    t.finish()
    return settings


def _output(t: Table) -> OutputSettings:
    if not t.has("sample"):
        t.finish()
        return OutputSettings()
    raw = t.raw("sample")
    if raw == "nodes":
        sample: str | float = "nodes"
    elif isinstance(raw, (int, float)) and not isinstance(raw, bool):
        sample = t.number("sample", positive=True)
    else:
        t.fail("sample", f'must be "nodes" or a positive spacing in s, got {raw!r}')
    t.finish()
    return OutputSettings(sample=sample)


def _check_magnitudes(sc: Scenario) -> None:
    """Reject numbers that are finite but whose motion overflows: the weight, speeds, rates,
    distance and aerodynamic load they imply must stay below MAX_MAGNITUDE."""
    craft, env, init = sc.craft, sc.environment, sc.initial
    if craft is None:  # a model of its own: its numbers are its to judge (Model.validate)
        return
    _, linear, angular = sc.pulses.arrays()
    gained = _abs_sum(linear) / craft.mass  # m/s, an upper bound on what the pulses add
    speed = math.hypot(*init.velocity) + gained + env.gravity * sc.duration
    coefficient = max(abs(c) for c in (*sc.aero.lift, *sc.aero.drag, *sc.aero.moment))
    tabulated = max((abs(v) for row in sc.aero.table for v in row[1:]), default=0.0)
    aero_key = "aero.table" if tabulated > coefficient else "aero"
    coefficient = max(coefficient, tabulated)
    load_factor = 0.5 * env.air_density * env.reference_area * max(env.reference_length, 1.0) * coefficient
    checks = [
        ("craft.mass", craft.mass * env.gravity, "weight"),
        ("craft.inertia", max(craft.inertia), "inertia"),
        ("initial.velocity", math.hypot(*init.velocity), "initial speed"),
        ("initial.position", math.hypot(*init.position), "initial distance"),
        ("initial.angular_velocity", math.hypot(*init.angular_velocity) + abs(craft.spin_rate), "rate"),
        ("pulses.linear_impulse", gained, "speed gained from the pulses"),
        ("pulses.angular_impulse", _abs_sum(angular) / min(craft.inertia), "rate gained from the pulses"),
        ("duration", env.gravity * sc.duration, "speed gained from gravity"),
        ("duration", math.hypot(*init.position) + speed * sc.duration, "distance flown"),
        (aero_key, load_factor * speed**2 if speed <= MAX_MAGNITUDE else speed, "aerodynamic load"),
    ]
    for key, value, what in checks:
        if not value <= MAX_MAGNITUDE:
            raise ScenarioError(sc.source, key, f"implies {value:.3g} (SI) for the {what}; the motion would overflow "
                                                f"double precision (at most {MAX_MAGNITUDE:g})")  # fmt: skip


def _abs_sum(values: np.ndarray) -> float:
    """Sum of |values| in Python floats: inf, not a RuntimeWarning, when it overflows."""
    return sum(abs(float(v)) for v in np.ravel(values))


def _revalidate(scenario: Scenario) -> Scenario:
    return scenario_from_dict(scenario.to_document(), source=scenario.source)


scenario_model.VALIDATORS[:] = [_revalidate]  # Scenario.replace / with_statetime validate their copies


def _set_from_python(scenario: Scenario, settings: dict) -> Scenario:
    return with_settings(scenario, settings, origin="Scenario.replace")


scenario_model.SETTERS[:] = [_set_from_python]


MAX_NESTING = 16  # levels of arrays and tables in a scenario (the deepest bundled one has 3)


def check_nesting(value, source: str, key: str = "") -> None:
    """ScenarioError naming the first key path nested deeper than MAX_NESTING (walked without
    recursion: a document of 1,000 nested arrays must not exhaust the stack here either)."""
    stack = [(value, key, 0)]
    while stack:
        item, path, depth = stack.pop()
        if not isinstance(item, (dict, list)):
            continue
        if depth >= MAX_NESTING:
            raise ScenarioError(source, path, f"nested more than {MAX_NESTING} levels deep")
        children = item.items() if isinstance(item, dict) else enumerate(item)
        for name, child in children:
            child_path = (
                f"{path}.{name}"
                if isinstance(item, dict) and path
                else str(name)
                if isinstance(item, dict)
                else f"{path}[{name}]"
            )
            stack.append((child, child_path, depth + 1))


def parse_assignment(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` of a ``--set`` argument: KEY a key path (``statetime.order``, ``duration``),
    VALUE a TOML value (``3``, ``1e-9``, ``[0.0, 1.0]``, ``"sweep"``; a bare word is a string)."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError("--set", text, "must be KEY=VALUE, e.g. statetime.order=3")
    if "\n" in value or "\r" in value:
        raise ScenarioError("--set", key, "must be one value on one line (a new line would start other keys)")
    try:
        parsed = tomllib.loads(f"value = {value.strip()}")
    except tomllib.TOMLDecodeError:
        return key, value.strip()
    except RecursionError:
        raise ScenarioError("--set", key, f"nested more deeply than Python can read; at most {MAX_NESTING}") from None
    if set(parsed) != {"value"}:
        raise ScenarioError("--set", key, f"must be one TOML value, got {value.strip()!r}")
    check_nesting(parsed["value"], "--set", key)
    return key, parsed["value"]


# Keys that say the same thing another way: an override of one replaces the others (the initial
# attitude as a tilt or a matrix; the pulses as a train, a list or a table, whose impulses are its
# columns; the tabulated law's coefficients are its rows).
TRAIN = ("pulses.start", "pulses.rate", "pulses.count")
ALTERNATIVES: dict[str, tuple[str, ...]] = {
    "initial.tilt_deg": ("initial.dcm",),
    "initial.dcm": ("initial.tilt_deg",),
    **{key: ("pulses.times", "pulses.table") for key in TRAIN},
    "pulses.times": (*TRAIN, "pulses.table"),
    "pulses.table": (*TRAIN, "pulses.times", "pulses.linear_impulse", "pulses.angular_impulse"),
    "aero.table": ("aero.lift", "aero.drag", "aero.moment"),
}
PATH_KEYS = ("pulses.table", "aero.table")  # values that name a file


def overridden(document: dict, settings: dict[str, object], source: str, origin: str = "--set") -> dict:
    """A copy of ``document`` with ``settings`` (key path -> value) set, each replacing the keys that
    say the same thing another way (ALTERNATIVES; ``aero.model`` other than 'table' drops the
    table, 'table' the coefficients). A file named by an override is relative to the current
    folder, like every path on the command line; one named in a file, to the file's folder."""
    document = json.loads(json.dumps(document))
    for path, value in settings.items():
        *sections, key = path.split(".")
        table = document
        for section in sections:
            table = table.setdefault(section, {})
            if not isinstance(table, dict):
                raise ScenarioError(source, path, f"{section} is not a table ({origin})")
        dropped = list(ALTERNATIVES.get(path, ()))
        if path == "aero.model":
            dropped = ["aero.lift", "aero.drag", "aero.moment"] if value == "table" else ["aero.table"]
        for other in dropped:
            if other not in settings:
                _, _, name = other.rpartition(".")
                document.get(other.split(".")[0], {}).pop(name, None)
        if path in PATH_KEYS and isinstance(value, str):
            value = os.path.abspath(value)
        table[key] = value
    return document


def _from(exc: ScenarioError, settings: dict, origin: str) -> ScenarioError:
    """``exc`` saying where its value came from, when an override set it."""
    if any(exc.key == k or exc.key.startswith(f"{k}[") for k in settings):
        return ScenarioError(exc.source, exc.key, f"{exc.detail} ({origin})")
    return exc


def with_settings(scenario: Scenario, settings: dict[str, object], *, origin: str = "an override") -> Scenario:
    """``scenario`` with settings replaced (key paths ``"section.key"`` or top-level keys; see
    :func:`overridden`), validated as a file would be: a bad value is a ScenarioError naming the
    key and saying where the value came from (``origin``)."""
    if not settings:
        return scenario
    try:
        return scenario_from_dict(overridden(scenario.to_document(), settings, scenario.source, origin),
                                  source=scenario.source)  # fmt: skip
    except ScenarioError as exc:
        raise ScenarioError(exc.source, exc.key, f"{exc.detail} ({origin})") from None


def to_toml(document: dict) -> str:
    """A scenario document (:meth:`Scenario.to_document`) as TOML text that
    :func:`scenario_from_dict` reads back: top-level keys first, then one table per section."""
    import json

    def value(v) -> str:
        return json.dumps(v)  # numbers, strings, booleans and nested lists are TOML inline values too

    lines = [f"{k} = {value(v)}" for k, v in document.items() if not isinstance(v, dict)]
    for section, table in document.items():
        if isinstance(table, dict):
            lines += ["", f"[{section}]", *(f"{k} = {value(v)}" for k, v in table.items())]
    return "\n".join(lines)
