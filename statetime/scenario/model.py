"""The scenario model: frozen dataclasses with the keys and defaults of docs/scenarios.md.

Build them with :func:`statetime.scenario.load.load_scenario` (a TOML file) or
:func:`statetime.scenario.load.scenario_from_dict`, which validate every key.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from statetime.errors import ScenarioError, UsageError, did_you_mean
from statetime.models import DEFAULT as DEFAULT_MODEL
from statetime.models import model_class
from statetime.models import registered as model_names

LINEARIZATIONS = ("exact", "sliding")
KINEMATICS = ("galerkin", "paper")
# block: block forward substitution (default); direct: LAPACK banded LU; splu: SuperLU; gmres: GMRES-ILU
# the names of statetime.fem.linear.BACKENDS (the scenario model does not import the discretisation;
# tests/test_architecture.py checks the two lists agree): their capabilities are on the classes
LINEAR_SOLVERS = ("block", "direct", "gmres", "splu", "scan")
NEWTON_VARIANTS = ("full", "modified")
SCAN_ENGINES = ("numpy", "jax")
STRATEGIES = ("newton", "sweep")  # whole-flight Newton with continuation, or the same equations marched
SLAB_INTERFACES = ("auto", "pipeline", "propagator", "prefix")
# [statetime] formulation -> "module:Class", a statetime.fem.formulation.Formulation: the one registry of
# formulations. A class is imported when it is first asked for (as a solver is, statetime.solvers), so
# the model does not import the discretisation; a third formulation is one module and one line here.
FORMULATIONS = {
    "cg": "statetime.fem.rigid_body.cg:ContinuousGalerkin",
    "dg": "statetime.fem.rigid_body.dg:DiscontinuousGalerkin",
}
# Exudyn's DynamicSolverType names that the reference accepts (explicit and implicit).
EXUDYN_INTEGRATORS = (
    "RK44",
    "RK33",
    "RK67",
    "DOPRI5",
    "ODE23",
    "ExplicitEuler",
    "ExplicitMidpoint",
    "GeneralizedAlpha",
    "TrapezoidalIndex2",
    "VelocityVerlet",
)
GATE_KEYS = ("height", "velocity", "drag", "angular_rate", "attitude")
# A name is a folder name: letters, digits, '.', '_', '-', starting with a letter or digit.
NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9._-]{0,63}"
ORTHONORMAL_TOL = 1e-9  # bound on |C^T C - I| and |det C - 1| for an explicit dcm
AXISYMMETRY_TOL = 1e-12  # relative bound on |I2 - I3| / I2 for a spinning body
# a flat plate (I1 = I2 + I3) meets the triangle inequality with equality; allow its rounding
TRIANGLE_ROUNDING = 1e-12


def formulations() -> tuple[str, ...]:
    """The registered formulations' names (the choices of ``[statetime] formulation``)."""
    return tuple(FORMULATIONS)


def aero_models() -> tuple[str, ...]:
    """The coefficient laws a scenario may name (``[aero] model``): the rigid body's, whose section ``[aero]``
    is (:meth:`statetime.models.rigid_body.model.RigidBody.aero_laws`: the built-ins and the installed
    plugins'); the model is found by its registry name, as every model is."""
    return model_class(DEFAULT_MODEL).aero_laws()


# a pulse's impulse: one triple for every pulse, or one triple per pulse
IMPULSE_SCHEMA = {"anyOf": [{"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
                            {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 3,
                                                        "maxItems": 3}}]}  # fmt: skip


@functools.cache
def formulation(name: str, model: str | None = None):
    """The formulation registered as ``name`` (:data:`FORMULATIONS`): the one instance of its class,
    whose attributes are its capabilities and whose methods its hooks (statetime.fem.formulation).
    With ``model`` (a registered model's name): the discretisation that model's
    :attr:`statetime.models.base.Model.formulations` names for it (the generic first-order ones bound
    to the model's state, or a model's own), with the same capabilities."""
    if model is None:
        module, _, cls = FORMULATIONS[name].partition(":")
        return getattr(importlib.import_module(module), cls)()
    from statetime.models import model_class

    owner = model_class(model)
    if owner.formulations is None:  # the model's own kernels are the registry's
        return formulation(name)
    if name not in owner.formulations:
        raise UsageError(f"model {model!r} has no discretisation of formulation {name!r}; it has "
                         f"{', '.join(map(repr, owner.formulations))}")  # fmt: skip
    module, _, cls = owner.formulations[name].partition(":")
    found = getattr(importlib.import_module(module), cls)
    bind = getattr(found, "bound", None)  # a generic discretisation takes its node size from the model's state
    return (bind(owner) if bind is not None else found)()


# Upper bounds on counts: far beyond any flight this machine can solve (the resource estimate
# of statetime.running.resources is the real limit), low enough that no count overflows an index.
MAX_ELEMENTS_PER_INTERVAL = 10_000_000
MAX_NEWTON = 1000
MAX_QUADRATURE_POINTS = 64  # Gauss, exact to degree 127: the integrands are degree 3k + 1 (k <= 3) times smooth aero
MAX_STEPS = 10**12
MAX_MESH_LEVELS = 8  # [statetime] mesh_sequence entries
MAX_ADAPT_CYCLES = 30  # [statetime] max_adapt_cycles
# [statetime] tolerance_goal: the goals whose error the rigid body's estimate (statetime.fem.rigid_body.estimate)
# bounds, each in words and its unit
GOALS = {
    "final_height": ("the height at the final time", "m"),
    "final_position": ("the position at the final time (the norm of its error)", "m"),
    "apogee": ("the greatest height of the flight", "m"),
    "final_rates": ("the angular rates at the final time (the norm of their error; the body's and the despun "
                    "frame's differ by the constant spin)", "rad/s"),
    "final_attitude": ("the attitude at the final time (the angle of its error, |dC|_F / sqrt(2) to first "
                       "order)", "rad"),
}  # fmt: skip
TOLERANCE_GOALS = tuple(GOALS)
MIN_RTOL = 100 * 2.0**-52  # the references' relative tolerances (SciPy's own floor)
SCIPY_METHODS = ("DOP853", "RK45", "Radau", "LSODA", "BDF")


def key(default=dataclasses.MISSING, unit: str = "-", meaning: str = "", *, minimum=None, maximum=None, above=None,
        below=None, choices=None, why: str = "", schema: dict | None = None, open: bool = False):  # fmt: skip
    """A scenario key's one declaration: its default (none: required), unit ("-" for none), meaning,
    and what a value must be: ``minimum`` / ``maximum`` (inclusive), ``above`` / ``below`` (exclusive),
    ``choices`` (a tuple, or a function that returns the registered names), ``why`` (said with a bound
    that is broken). The parser validates every key from this (:func:`statetime.scenario.schema.read_keys`),
    the JSON Schema and the docs' key reference are derived from it (:mod:`statetime.scenario.schema`);
    ``schema`` gives the JSON Schema of a key with more than one form (a file name or rows); ``open``: the
    key's entries are the section's other keys (named by the model: a gate per field)."""
    rules = {"minimum": minimum, "maximum": maximum, "above": above, "below": below, "choices": choices, "why": why,
             "schema": schema, "open": open or None}  # fmt: skip
    return field(default=default, metadata={"unit": unit, "meaning": meaning,
                                            **{k: v for k, v in rules.items() if v not in (None, "")}})  # fmt: skip


@dataclass(frozen=True)
class Craft:
    """Rigid body: mass in kg, principal inertia [I1, I2, I3] in kg m^2 (I1 about d1),
    spin_rate in rad/s (body relative to the despun frame)."""

    mass: float = key(unit="kg", meaning="mass of the craft", above=0)
    inertia: tuple[float, float, float] = key(
        unit="kg m^2", meaning="principal moments [I1, I2, I3] in D; I1 about d1 (each > 0, a triangle)"
    )
    spin_rate: float = key(0.0, "rad/s", "body spin relative to the despun frame (needs I2 = I3 when not 0)")


@dataclass(frozen=True)
class Environment:
    """Gravity (m/s^2, along -n1), air density (kg/m^3), S (m^2) and l (m)."""

    gravity: float = key(9.80665, "m/s^2", "gravity along -n1", minimum=0)
    air_density: float = key(1.225, "kg/m^3", "air density rho", minimum=0)
    reference_area: float = key(0.01169, "m^2", "reference area S", minimum=0)
    reference_length: float = key(0.122, "m", "reference length l in M = q S l cM", minimum=0)


@dataclass(frozen=True)
class Aero:
    """Aerodynamic model: name, linearisation, the quadratic coefficients in C11 (``paper``)
    and the table rows (C11, cL, cD, cM) (``table``)."""

    model: str = key(
        "none", "-", "coefficient law: 'none', 'paper' (quadratic in C11), 'table', or a plugin's", choices=aero_models
    )
    linearization: str = key(
        "exact",
        "-",
        "'exact', or 'sliding' (the paper's linearisation about each interval's start)",
        choices=LINEARIZATIONS,
    )
    lift: tuple[float, float, float] = key((0.0, 0.0, 0.0), "-", "cL = l0 + l1 C11 + l2 C11^2 (model 'paper')")
    drag: tuple[float, float, float] = key((0.0, 0.0, 0.0), "-", "cD, the same form")
    moment: tuple[float, float, float] = key((0.0, 0.0, 0.0), "-", "cM, the same form")
    table: tuple[tuple[float, float, float, float], ...] = key(
        (),
        "-",
        "model 'table': a CSV file (c11,lift,drag,moment) or inline rows [[C11, cL, cD, cM], ...]",
        schema={
            "anyOf": [
                {"type": "string"},
                {
                    "type": "array",
                    "items": {"type": "array", "items": {"type": "number"}, "minItems": 4, "maxItems": 4},
                },
            ]
        },
    )

    @property
    def active(self) -> bool:
        return self.model != "none"


@dataclass(frozen=True)
class Initial:
    """State at t = 0: position and velocity in N (m, m/s), attitude C0 = ^N C^D,
    angular velocity omega0 of D in D components (rad/s)."""

    position: tuple[float, float, float] = key((0.0, 0.0, 0.0), "m", "x0 in N")
    velocity: tuple[float, float, float] = key((0.0, 0.0, 0.0), "m/s", "v0 in N")
    dcm: tuple[tuple[float, float, float], ...] = key(
        ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), "-", "C0 = ^N C^D, orthonormal, det +1 (or tilt_deg)"
    )
    angular_velocity: tuple[float, float, float] = key((0.0, 0.0, 0.0), "rad/s", "omega0 of D, D components")


@dataclass(frozen=True)
class Pulses:
    """Pulse train: times (s, strictly increasing, inside (0, duration)), linear impulses
    G_h (N s) and angular impulses H_h (N m s), both in D components, one row per pulse."""

    times: tuple[float, ...] = key((), "s", "pulse times, strictly increasing inside (0, duration)")
    linear_impulse: tuple[tuple[float, float, float], ...] = key(
        (), "N s", "G_h in D: one triple for every pulse, or one per pulse", schema=IMPULSE_SCHEMA
    )
    angular_impulse: tuple[tuple[float, float, float], ...] = key(
        (), "N m s", "H_h in D: one triple for every pulse, or one per pulse", schema=IMPULSE_SCHEMA
    )

    @property
    def count(self) -> int:
        return len(self.times)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return times (P,), G (P, 3) and H (P, 3) as float arrays."""
        p = len(self.times)
        return (
            np.asarray(self.times, dtype=float).reshape(p),
            np.asarray(self.linear_impulse, dtype=float).reshape(p, 3),
            np.asarray(self.angular_impulse, dtype=float).reshape(p, 3),
        )


@dataclass(frozen=True)
class StatetimeSettings:
    """Discretisation and solver settings of the state-time method."""

    formulation: str = key(
        "cg",
        "-",
        "'cg': continuous Galerkin in time, the paper's (second-order form, k = 1-4); "
        "'dg': discontinuous Galerkin in time (first-order form, upwind, k = 0-4)",
        choices=formulations,
    )
    # the orders are the formulation's (Formulation.orders): its check names them
    order: int = key(2, "-", "polynomial degree k of the elements: 1-4 (cg), 0-4 (dg)",
                     schema={"type": "integer", "minimum": 0, "maximum": 3})  # fmt: skip
    pulse_offset: float = key(
        0.0,
        "-",
        "dg only: each pulse inside its element at this fraction of an element from the start "
        "(the jump in the weak form); 0: every pulse on an element boundary (the jump upwind)",
        minimum=0,
        below=1,
        why="a fraction of an element",
    )
    elements_per_interval: int = key(
        12, "-", "elements between consecutive breakpoints (0, the pulses, T)", minimum=1,
        maximum=MAX_ELEMENTS_PER_INTERVAL,
    )  # fmt: skip
    kinematics: str = key(
        "galerkin", "-", "Poisson test functions: 'galerkin' (Legendre, O(h^2k)) or 'paper'", choices=KINEMATICS
    )
    continuation: tuple[float, ...] = key(
        (0.0, 0.5, 1.0), "-", "aerodynamic scale of each Newton stage, 0 to 1 (strictly increasing)"
    )
    newton_tol: float = key(1e-10, "-", "Newton's tolerance on the scaled residual", above=0)
    max_newton: int = key(25, "-", "Newton iterations per continuation stage", minimum=1, maximum=MAX_NEWTON)
    linear_solver: str = key(
        "block",
        "-",
        "linear backend: 'block', 'direct', 'splu', 'gmres' or 'scan' (the element recurrence by an associative scan)",
        choices=LINEAR_SOLVERS,
    )
    scan_engine: str = key(
        "numpy", "-", "linear_solver = 'scan': 'numpy' (each level one batched product) or 'jax' "
        "(jax.lax.associative_scan in float64, XLA on the CPU or a GPU; the optional extra .[accel])",
        choices=SCAN_ENGINES,
    )  # fmt: skip
    quadrature_points: int = key(
        0, "-", "Gauss points per element; 0: ceil((3k+1)/2) + 1", minimum=0, maximum=MAX_QUADRATURE_POINTS
    )
    # relative; double precision floors near cond(J) * eps (1e-12 .. 1e-9)
    gmres_tol: float = key(1e-8, "-", "relative tolerance of linear_solver = 'gmres'", above=0)
    newton: str = key(
        "full", "-", "'modified': keep the factorisation while the residual contracts fast", choices=NEWTON_VARIANTS
    )
    strategy: str = key(
        "newton", "-", "'newton': the whole flight at once; 'sweep': the same equations marched", choices=STRATEGIES
    )
    slab_interface: str = key(
        "auto",
        "-",
        "time slabs under mpiexec: 'pipeline' (the interface state rank to rank), "
        "'propagator' (response columns, then a recurrence on rank 0), 'prefix' (response columns, then a "
        "parallel prefix over the ranks: ceil(log2 P) rounds) or 'auto' (pipeline up to 12 ranks, then prefix)",
        choices=SLAB_INTERFACES,
    )
    mesh_sequence: tuple[int, ...] = key(
        (),
        "-",
        "coarser elements_per_interval solved first (coarsest first, the "
        "continuation on it), each the next mesh's initial guess; strategy 'newton'; at most 8",
    )
    tolerance: float = key(
        0.0,
        "goal's unit",
        "m for the height and position goals, rad/s for final_rates, rad for final_attitude: adapt the mesh until "
        "the estimated error of tolerance_goal is below this (elements_per_interval is the "
        "starting mesh, refined where the dual-weighted residual's element shares are large); 0: the mesh of "
        "elements_per_interval",
        minimum=0,
    )
    tolerance_goal: str = key(
        "final_height",
        "-",
        "what tolerance bounds: 'final_height', 'final_position' (the norm of its error), 'apogee' (the greatest "
        "height), 'final_rates' (the norm of the angular rates' error, rad/s) or 'final_attitude' (the angle of the "
        "attitude's error, rad)",
        choices=TOLERANCE_GOALS,
    )
    max_adapt_cycles: int = key(
        8, "-", "solve-estimate-refine cycles of a tolerance before the run fails", minimum=1, maximum=MAX_ADAPT_CYCLES
    )


@dataclass(frozen=True)
class ReferenceSettings:
    """Settings of the time-marching references."""

    exudyn_integrator: str = key(
        "RK44", "-", "Exudyn integrator (explicit or implicit DynamicSolverType)", choices=EXUDYN_INTEGRATORS
    )
    exudyn_step: float = key(1.0e-5, "s", "Exudyn's step (DOPRI5, ODE23: the first and the largest step)", above=0)
    scipy_method: str = key("DOP853", "-", "SciPy integrator: DOP853, RK45, Radau, LSODA or BDF", choices=SCIPY_METHODS)
    scipy_rtol: float = key(1.0e-11, "-", "SciPy's relative tolerance (atol = rtol x 1e-3)", minimum=MIN_RTOL,
                            why="100 ulp: no integrator resolves less")  # fmt: skip
    exudyn_rtol: float = key(1.0e-10, "-", "relative tolerance of Exudyn's adaptive integrators (DOPRI5, ODE23)",
                             minimum=MIN_RTOL, why="100 ulp: no integrator resolves less")  # fmt: skip


@dataclass(frozen=True)
class OutputSettings:
    """Sampling: ``"nodes"`` (every element boundary) or a spacing in s (float)."""

    sample: str | float = key(
        "nodes", "s", "'nodes' (every element boundary) or a sample spacing",
        schema={"anyOf": [{"const": "nodes"}, {"type": "number", "exclusiveMinimum": 0}]},
    )  # fmt: skip


@dataclass(frozen=True)
class Limits:
    """Work budget of every solver run: ``max_steps`` units of work (integrator steps, Newton
    iterations, marched windows) and ``wall_time`` seconds; past either the run fails."""

    wall_time: float = key(3600.0, "s", "wall-time budget of every solver run", above=0)
    max_steps: int = key(10_000_000, "-", "work budget: integrator steps, Newton iterations, marched windows",
                         minimum=1, maximum=MAX_STEPS)  # fmt: skip


@dataclass(frozen=True)
class Gates:
    """CI gates, state-time against SciPy; None means not gated.

    height (m), velocity (m/s, vector), drag (relative to max |D_ref|),
    angular_rate (rad/s, vector), attitude (rad, angle between symmetry axes).
    """

    height: float | None = key(None, "m", "max |x1 - x1_ref|", above=0)
    velocity: float | None = key(None, "m/s", "max |v - v_ref|", above=0)
    drag: float | None = key(None, "-", "max |D - D_ref| / max |D_ref|", above=0)
    angular_rate: float | None = key(None, "rad/s", "max |omega - omega_ref|", above=0)
    attitude: float | None = key(None, "rad", "max angle between the symmetry axes d1", above=0)

    fields: tuple[tuple[str, float], ...] = key(
        (),
        "-",
        "a model of one's own: a gate per field of its state, by the field's name, max |y_f - y_f_ref| in "
        "the field's unit (theta = 1e-10)",
        schema={"type": "number", "exclusiveMinimum": 0},
        open=True,  # the table's other keys are its entries: the docs name them <field>, the schema takes any
    )  # fmt: skip

    def items(self) -> list[tuple[str, float]]:
        return [(k, getattr(self, k)) for k in GATE_KEYS if getattr(self, k) is not None] + list(self.fields)


@dataclass(frozen=True)
class Scenario:
    """One validated scenario. Build with :func:`load_scenario` or :func:`scenario_from_dict`."""

    name: str = key(unit="-", meaning="1-64 of A-Z a-z 0-9 . _ -, starting with a letter or digit (output folders)",
                    schema={"type": "string", "pattern": f"^{NAME_PATTERN}$"})  # fmt: skip
    duration: float = key(unit="s", meaning="the flight is simulated over [0, duration]", above=0)
    craft: Craft | None = key(None, meaning="the rigid body (a rigid-body model's: required by it, read by no other)")
    initial: Initial | None = key(None, meaning="the rigid body's state at t = 0 (a rigid-body model's)")
    description: str = key("", "-", "where the scenario's numbers come from")
    tags: tuple[str, ...] = key((), "-", "suite selection, e.g. --tag ci")
    model: str = key(
        DEFAULT_MODEL,
        "-",
        "the system the sections describe (statetime.models): 'rigid_body', or "
        "'rigid_body_sympy' (the same body, its equations by Kane's method in sympy)",
        choices=model_names,
    )
    parameters: tuple[tuple[str, Any], ...] = key(
        (),
        "-",
        "a model of one's own: its parameters (statetime.models.Model.parameters), each a number or a list of "
        "numbers; the model's defaults where not given",
        schema={"type": "object", "additionalProperties": {"anyOf": [{"type": "number"},
                                                                     {"type": "array", "items": {"type": "number"}}]}},
    )  # fmt: skip
    environment: Environment = field(default_factory=Environment)
    aero: Aero = field(default_factory=Aero)
    pulses: Pulses = field(default_factory=Pulses)
    statetime: StatetimeSettings = field(default_factory=StatetimeSettings)
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    output: OutputSettings = field(default_factory=OutputSettings)
    gates: Gates = field(default_factory=Gates)
    limits: Limits = field(default_factory=Limits)
    source: str = field(default="<dict>", compare=False)

    def to_dict(self) -> dict:
        """Normalised content (no source path): what the content hash covers."""
        content = dataclasses.asdict(self)
        content.pop("source")
        if content["model"] == DEFAULT_MODEL:  # the hashes of scenarios that name no model stay as before the key
            del content["model"]
        # the keys of a model of one's own: absent from a rigid body's, whose hashes stay as before them
        for section in ("craft", "initial"):
            if content[section] is None:
                del content[section]
        if content["parameters"]:
            content["parameters"] = {name: value for name, value in content["parameters"]}
        else:
            del content["parameters"]
        content["gates"].update({name: value for name, value in content["gates"].pop("fields")})
        if not content["aero"]["table"]:  # only the table model has one (and hashes stay as before it existed)
            del content["aero"]["table"]
        return content

    def to_document(self) -> dict:
        """The normalised content as a TOML-like document (lists, no None) that
        :func:`scenario_from_dict` reads back into an equal scenario."""
        content = json.loads(json.dumps(self.to_dict()))
        content["gates"] = {k: v for k, v in content["gates"].items() if v is not None}
        if content["aero"]["model"] == "table":  # its coefficients are the table's rows
            for key in ("lift", "drag", "moment"):
                del content["aero"][key]
        if not content["pulses"]["times"]:
            del content["pulses"]
        for section in ("environment", "aero"):  # a section the model does not read is no part of its file
            if section not in model_class(self.model).sections:
                del content[section]
        return content

    @functools.cached_property
    def content_hash(self) -> str:
        """SHA-256 (first 16 hex digits) of the normalised scenario content, less ``[limits]``
        (a work budget decides whether a run finishes, not what it computes)."""
        content = self.to_dict()
        content.pop("limits")
        text = json.dumps(content, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def replace(self, settings: dict | None = None, /, **sections) -> Scenario:
        """Copy with some keys changed, validated as a file is: a bad value raises ScenarioError
        naming the key.

        ``settings``: key paths as ``load_scenario`` and ``sweep`` take them
        (``{"craft.mass": 0.06}``); keyword arguments: a top-level key (``duration=2.0``), a section's
        keys as a dict (``craft={"mass": 0.06}``: the others keep their values) or a whole section
        (``statetime=StatetimeSettings(...)``).
        """
        paths = dict(settings or {})
        whole = {}
        for name, value in sections.items():
            if isinstance(value, dict):
                paths.update({f"{name}.{key}": v for key, v in value.items()})
            else:
                whole[name] = value
        changed = validated(_replaced(self, "", whole)) if whole else self
        return SETTERS[0](changed, paths) if paths else changed

    def with_statetime(self, **settings) -> Scenario:
        """Copy with some ``[statetime]`` settings changed (for refinement studies), validated."""
        return self.replace(statetime=_replaced(self.statetime, "statetime.", settings, self.source))


def _replaced(record, prefix: str, changes: dict, source: str | None = None):
    """``dataclasses.replace``, with an unknown name a ScenarioError naming the key (did you mean)."""
    known = [f.name for f in dataclasses.fields(record) if f.name != "source"]
    for name in changes:
        if name not in known:
            where = source if source is not None else getattr(record, "source", "<dict>")
            raise ScenarioError(where, prefix + name, f"unknown key{did_you_mean(name, known)}")
    return dataclasses.replace(record, **changes)


# The parser that validates every changed copy of a scenario (statetime.scenario.load registers
# scenario_from_dict here when it is imported: the model does not import its parser).
VALIDATORS: list = []
SETTERS: list = []  # statetime.scenario.load.with_settings: key paths into a validated copy


def validated(scenario: Scenario) -> Scenario:
    """``scenario`` read back through the parser (every check of a file), or unchanged before
    the parser is registered."""
    return VALIDATORS[0](scenario) if VALIDATORS else scenario
