"""A converged solve is not yet a result: the a-posteriori checks of statetime.results.checks, run by
the solver template on every solver's result."""

from __future__ import annotations

import json
import re

import pytest
from conftest import SCENARIOS, scenario, solved

from statetime import scenario_from_dict
from statetime.errors import ResultError
from statetime.reports.cli import main
from statetime.results.checks import assess
from statetime.solvers import get_solver

BUNDLED = ("ballistic-pulses", "torque-free-top", "tumbling-brick", "type200-reduced-spin", "type200-3s")


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_results_pass_every_check_without_warnings(name):
    traj = solved(name, "statetime")  # the fixture asserts status "converged"
    assert assess(scenario(name), traj, mesh=traj.info["mesh"]).status is None
    assert "warnings" not in traj.info


def test_a_coarse_mesh_is_unresolved_not_converged():
    sc = scenario("type200-reduced-spin")  # 2 elements per interval: 3.1 rad per element
    traj = get_solver("statetime").solve(sc, elements_per_interval=2)
    assert traj.status == "unresolved" and not traj.ok and len(traj.t) == 0
    assert "elements per interval" in traj.message and traj.info["newton_iterations"]  # Newton did converge
    factor = int(re.search(r"use at least (\d+)x", traj.message).group(1))
    assert f"statetime.elements_per_interval = {2 * factor} instead of 2" in traj.message  # today's count and the fix
    assert get_solver("statetime").solve(sc, elements_per_interval=2 * factor).ok  # and the advice works
    with pytest.raises(ResultError) as info:
        get_solver("statetime").solve(sc, elements_per_interval=2, throw=True)
    assert info.value.status == "unresolved"


def test_a_mesh_near_its_limit_warns():
    traj = get_solver("statetime").solve(scenario("type200-reduced-spin"), elements_per_interval=6, throw=True)
    assert traj.ok and any("looks coarse" in w for w in traj.info["warnings"])  # measured: rates 8.3 % apart
    coarser = get_solver("statetime").solve(scenario("type200-3s"), elements_per_interval=96)
    assert coarser.status == "unresolved" and "1.34 rad of accumulated phase error" in coarser.message


@pytest.mark.parametrize("solver", ["statetime", "scipy", "exudyn"])
def test_a_flight_outside_the_model_is_out_of_model_for_every_solver(solver):
    doc = scenario("type200-reduced-spin").to_document()
    doc["initial"]["dcm"] = [
        [0.34202014332566866, -0.9396926207859084, 0.0],
        [0.9396926207859084, 0.34202014332566866, 0.0],
        [0.0, 0.0, 1.0],
    ]  # tilted 70 degrees: C11 = 0.34
    traj = get_solver(solver).solve(scenario_from_dict(doc, source="<tilted>"))
    assert traj.status == "out_of_model" and "t = 0 s" in traj.message and "C11 = 0.342" in traj.message


def test_the_issue_reproducer_is_not_reported_converged():
    """Paper aerodynamics, 6 elements per interval, 100 rad/s, rate jumps of ~600 rad/s per
    pulse: once a 'converged' solution 14 m/s from SciPy's."""
    doc = scenario("type200-reduced-spin").to_document()
    doc["statetime"]["elements_per_interval"] = 6
    doc["pulses"]["angular_impulse"] = [[0.0, 0.05, 0.05]] * len(doc["pulses"]["times"])
    sc = scenario_from_dict(doc, source="<reproducer>")
    assert get_solver("statetime").solve(sc).status != "converged"
    assert get_solver("scipy").solve(sc).status == "out_of_model"  # the flight itself leaves the model


def test_cli_exit_1_names_the_status(tmp_path, capsys):
    out = tmp_path / "coarse"
    text = (SCENARIOS / "type200-reduced-spin.toml").read_text().replace("elements_per_interval = 38",
                                                                         "elements_per_interval = 2")  # fmt: skip
    path = tmp_path / "coarse.toml"
    path.write_text(text)
    assert main(["run", str(path), "--solver", "statetime", "--out", str(out)]) == 1
    assert "unresolved" in capsys.readouterr().err
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "unresolved" and not (out / "trajectory.csv").exists()
