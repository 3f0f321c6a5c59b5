"""Property-based bad-input tests: mutated scenario files are either valid
or a ScenarioError naming the file and a key path; the command line answers the invalid ones
with exit 2 and one line, never a traceback.

Hypothesis runs derandomised (a fixed seed per test): the same 1,000+ mutations every run.
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import tomli_w
from conftest import SCENARIOS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from statetime import load_scenario, scenario_from_dict
from statetime.errors import ScenarioError
from statetime.reports.cli import main
from statetime.solvers import get_solver, solver_names

FILES = sorted(SCENARIOS.glob("*.toml")) + sorted((SCENARIOS / "scale").glob("*.toml"))
DOCUMENTS = {path: tomllib.loads(path.read_text()) for path in FILES}
SECTIONS = ("name", "duration", "description", "tags", "model", "parameters", "craft", "environment", "aero", "initial",
            "pulses", "statetime", "reference", "output", "gates", "limits")  # fmt: skip

NUMBERS = st.one_of(
    st.integers(min_value=-(10**30), max_value=10**30),
    st.sampled_from([0, 1, -1, 2**63, 10**400, 0.0, -0.0, 1e-300, 1e308, -1e308, 1e9, 1e-9, 3e-16]),
    st.floats(allow_nan=True, allow_infinity=True),
)
SCALARS = st.one_of(NUMBERS, st.booleans(), st.text(max_size=12), st.sampled_from(["nodes", "paper", "", "..", "a\tb"]))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(st.text(max_size=6), inner, max_size=3)),
                      max_leaves=8)  # fmt: skip


def _mutate(data, doc: dict) -> tuple[dict, list[str]]:
    """1-3 random edits of ``doc`` (delete, replace, add an unknown key); returns the mutated
    copy and the key paths touched."""
    doc = copy.deepcopy(doc)
    touched = []
    for _ in range(data.draw(st.integers(1, 3), label="edits")):
        node, path = doc, []
        while True:  # walk down into tables and lists
            keys = list(node) if isinstance(node, dict) else list(range(len(node)))
            if not keys:
                break
            key = data.draw(st.sampled_from(keys), label="key")
            child = node[key]
            if isinstance(child, (dict, list)) and child and data.draw(st.booleans(), label="deeper"):
                node, path = child, [*path, key]
                continue
            break
        action = data.draw(st.sampled_from(["replace", "replace", "delete", "add"]), label="action")
        if action == "add" or not (node if isinstance(node, (dict, list)) else None):
            if isinstance(node, dict):
                name = data.draw(st.text(min_size=1, max_size=8), label="new key")
                node[name] = data.draw(VALUES, label="value")
                touched.append(".".join(map(str, [*path, name])))
            continue
        if action == "delete":
            del node[key]
        else:
            node[key] = data.draw(VALUES, label="value")
        touched.append(".".join(map(str, [*path, key])))
    return doc, touched


def _check(doc: dict, source: str, base_dir: Path) -> str | None:
    """Validate like a file would be; returns the error or None. Fails the test on anything
    that is not a ScenarioError with a key path."""
    try:
        sc = scenario_from_dict(doc, source=source, base_dir=base_dir)
        for solver in solver_names():  # a valid scenario's demands are checked, not allocated
            get_solver(solver).check_resources(sc)
    except ScenarioError as exc:
        assert str(exc).startswith(source + ": ")
        root = exc.key.split(".")[0].split("[")[0]
        assert exc.key and (root in SECTIONS or exc.detail.startswith(("unknown key", "unknown section"))), str(exc)
        return str(exc)
    assert scenario_from_dict(sc.to_document(), source=source, base_dir=base_dir) == sc  # a normal form
    return None


@settings(max_examples=1200, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_mutated_scenarios_are_valid_or_name_the_key(data):
    path = data.draw(st.sampled_from(FILES), label="file")
    doc, _ = _mutate(data, DOCUMENTS[path])
    _check(doc, str(path), path.parent)


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_byte_damaged_files_are_valid_or_a_scenario_error(data, tmp_path_factory):
    path = data.draw(st.sampled_from(FILES), label="file")
    raw = bytearray(path.read_bytes())
    for _ in range(data.draw(st.integers(1, 4), label="flips")):
        raw[data.draw(st.integers(0, len(raw) - 1), label="at")] = data.draw(st.integers(0, 255), label="byte")
    damaged = tmp_path_factory.mktemp("bytes") / path.name
    damaged.write_bytes(bytes(raw))
    (damaged.parent / "type200-15s-pulses.csv").symlink_to(SCENARIOS / "scale" / "type200-15s-pulses.csv")
    try:
        load_scenario(damaged)
    except ScenarioError as exc:
        assert str(exc).startswith(str(damaged) + ": ")


def _toml(doc) -> str | None:
    try:
        return tomli_w.dumps(doc)
    except (TypeError, ValueError):  # e.g. a list mixing tables and numbers: not expressible in TOML
        return None


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_the_command_line_answers_bad_files_with_one_line(data, tmp_path_factory, capsys):
    path = data.draw(st.sampled_from(FILES), label="file")
    doc, _ = _mutate(data, DOCUMENTS[path])
    text = _toml(doc)
    if text is None or _check(doc, str(path), path.parent) is None:
        return  # valid (not solved here) or not expressible as TOML
    folder = tmp_path_factory.mktemp("cli")
    bad = folder / "bad.toml"
    bad.write_text(text)
    (folder / "type200-15s-pulses.csv").symlink_to(SCENARIOS / "scale" / "type200-15s-pulses.csv")
    code = main(["run", str(bad), "--solver", "scipy", "--out", str(folder / "out")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and err.startswith(f"statetime: error: {bad}: "), err
    assert not (folder / "out").exists()


# -- file-system conditions: missing, not a regular file, a file in the way, a full disk ------------
CONDITIONS = ("scenario missing", "scenario is a folder", "scenario is a FIFO", "scenario is a device",
              "pulse table missing", "pulse table is a FIFO", "out is a file", "out inside a file", "disk full",
              "out name too long", "none")  # fmt: skip


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])  # fmt: skip
@given(condition=st.sampled_from(CONDITIONS), solver=st.sampled_from(["statetime", "scipy"]))
def test_file_system_conditions_end_in_one_line_never_a_traceback(tmp_path_factory, capsys, monkeypatch,
                                                                  condition, solver):  # fmt: skip
    import errno
    import os

    root = tmp_path_factory.mktemp("fs")
    scenario = root / "case.toml"
    text = (SCENARIOS / "ballistic-pulses.toml").read_text()
    if condition.startswith("pulse table"):
        text = text.replace("[pulses]", '[pulses]\ntable = "pulses.csv"').replace("start = ", "# start = ")
        text = "\n".join(line for line in text.splitlines() if not line.startswith(("rate", "count", "linear_imp",
                                                                                    "angular_imp")))  # fmt: skip
        if condition.endswith("FIFO"):
            os.mkfifo(root / "pulses.csv")
    if condition == "scenario is a folder":
        scenario.mkdir()
    elif condition == "scenario is a FIFO":
        os.mkfifo(scenario)
    elif condition == "scenario is a device":
        scenario = Path("/dev/null")
    elif condition != "scenario missing":
        scenario.write_text(text)
    out = root / "out"
    if condition == "out is a file":
        out.write_text("in the way")
    elif condition == "out inside a file":
        (root / "blocker").write_text("x")
        out = root / "blocker" / "out"
    elif condition == "out name too long":
        out = root / ("o" * 300)
    elif condition == "disk full":

        def full(path, write):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))

        monkeypatch.setattr("statetime.results.trajectory.write_atomic", full)
    capsys.readouterr()
    code = main(["run", str(scenario), "--solver", solver, "--out", str(out)])
    err = capsys.readouterr().err
    monkeypatch.undo()
    lines = [line for line in err.strip().splitlines() if not line.startswith("statetime: preparing")]
    assert "Traceback" not in err
    if condition == "none":
        assert code == 0
        return
    assert code in (1, 2) and len(lines) == 1, (condition, err)
    assert lines[0].startswith("statetime: ")
