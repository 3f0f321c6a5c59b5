"""``--set`` reaches every documented key (an override replaces the keys it conflicts with), is one
value, and ``check`` refuses whatever ``run`` would refuse before solving (one function, preflight)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SCENARIOS

from statetime import ScenarioError, load_scenario
from statetime.reports.cli import main
from statetime.scenario.load import parse_assignment

BASE = SCENARIOS / "type200-reduced-spin.toml"  # tilt_deg, a regular train from 0.02 s at 25 Hz, the paper's law


def settings(*texts):
    return dict(parse_assignment(t) for t in texts)


def test_an_override_replaces_the_keys_it_conflicts_with(tmp_path, monkeypatch):
    plain = load_scenario(BASE)
    tilted = load_scenario(BASE, settings("initial.tilt_deg=5"))
    assert math.degrees(math.acos(tilted.initial.dcm[0][0])) == pytest.approx(5.0)  # the file's own tilt replaced
    assert load_scenario(BASE, settings("pulses.rate=50")).pulses.count == 2 * plain.pulses.count  # 0.02 .. 0.48 s
    assert load_scenario(BASE, settings("pulses.start=0.05")).pulses.times[0] == 0.05
    listed = load_scenario(BASE, settings("pulses.times=[0.1, 0.2]"))  # a list instead of the train
    assert listed.pulses.times == (0.1, 0.2)
    rows = "\n".join(f"{c},0.1,{0.3 + 0.1 * c},0.01" for c in np.linspace(0.5, 1.0, 6))
    monkeypatch.chdir(tmp_path)  # a file named on the command line is relative to the current folder
    (tmp_path / "law.csv").write_text("c11,lift,drag,moment\n" + rows)
    table = load_scenario(BASE, settings("aero.model=table", "aero.table=law.csv"))
    assert table.aero.model == "table" and len(table.aero.table) == 6 and table.aero.lift == (0.0, 0.0, 0.0)
    back = load_scenario(BASE, settings("aero.model=none"))
    assert back.aero.model == "none"


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ("duration=0.5\n[craft]\nmass=5", "duration", "one value on one line"),
        ("duration=0.5 extra", None, None),  # not TOML: a bare string, which the key then refuses
        ("output.sample=1e-12", "output.sample", "sample rows; at most 1e+07"),
        (f"statetime.mesh_sequence=[{', '.join(str(m) for m in range(1, 600))}]", "statetime.mesh_sequence",
         "at most 8"),
        ("aero.model=table", "aero.table", "is required"),
    ],
)  # fmt: skip
def test_a_bad_override_names_its_key(text, key, words):
    with pytest.raises(ScenarioError) as info:
        load_scenario(BASE, settings(text))
    if key:
        assert info.value.key == key and words in str(info.value)


CASES = {
    "modified Newton without a kept factorisation": ({"statetime.newton": "modified",
                                                      "statetime.linear_solver": "block"}, ["statetime"]),
    "a law whose loads overflow": ({"aero.lift": [1e300, 0.0, 0.0]}, ["statetime", "scipy", "exudyn"]),
    "a table whose loads overflow": ({"aero.model": '"table"', "aero.table": "[[0.5, 1e300, 0, 0], [0.6, 0, 0, 0], "
                                      "[0.8, 0, 0, 0], [1.0, 0, 0, 0]]"}, ["statetime", "scipy"]),
    "more unknowns than memory": ({"statetime.elements_per_interval": 1_000_000}, ["statetime"]),
    "more Exudyn steps than the budget": ({"reference.exudyn_step": 1e-10}, ["exudyn"]),
    "a plugin-free unknown option": ({"statetime.no_such_key": 1}, ["statetime", "scipy"]),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(CASES))
def test_check_refuses_what_run_refuses_before_solving(tmp_path, capsys, case):
    overrides, solvers = CASES[case]
    sets = [f"--set={k}={v}" for k, v in overrides.items()]
    for solver in solvers:
        run = main(["run", str(BASE), "--solver", solver, "--out", str(tmp_path / solver), *sets])
        run_err = capsys.readouterr().err.strip()
        check = main(["check", str(BASE), "--solver", solver, *sets])
        check_err = capsys.readouterr().err.strip()
        assert run == check == 2, (solver, run_err, check_err)
        assert run_err == check_err and "\n" not in run_err, (run_err, check_err)
        assert not (tmp_path / solver / "run.json").exists()  # refused before the solve


@pytest.mark.parametrize("bad", [123, None, b"type200-3s", {"name": "x"}, ["type200-3s"]])
def test_solve_names_what_it_takes(bad):
    import statetime

    with pytest.raises(TypeError, match="statetime.solve takes a Scenario, the path of a scenario file"):
        statetime.solve(bad)


def test_a_full_disk_during_a_suite_is_one_line_naming_the_file(tmp_path, capsys, monkeypatch):
    import errno

    from statetime.results.trajectory import Trajectory

    def full(self, directory, scenario):
        raise OSError(errno.ENOSPC, "No space left on device")  # a write names no file of its own

    monkeypatch.setattr(Trajectory, "_write", full)
    code = main(["suite", str(SCENARIOS / "ballistic-pulses.toml"), "--solvers", "scipy", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    last = err.splitlines()[-1]
    assert code == 1 and "Traceback" not in err
    where = tmp_path / "s" / "ballistic-pulses" / "scipy" / "trajectory.csv"
    assert last == f"statetime: failed: {where}: No space left on device"  # on a line of its own
