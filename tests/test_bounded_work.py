"""Bounded work: a run that cannot fit is refused before any work, budgets stop every solver, a
flight that leaves its model stops, and what is round-off is said to be round-off."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import MINIMAL, STATETIME, build, document, scenario

from statetime import scenario_from_dict
from statetime.errors import ScenarioError
from statetime.running import resources
from statetime.running.budget import Budget
from statetime.solvers import get_solver

# -- bounded work ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("solver", "sections", "key", "words"),
    [
        ("statetime", {"statetime__elements_per_interval": 1_000_000}, "statetime.elements_per_interval",
         "statetime needs about 158 GiB (3.9e+08 unknowns)"),
        ("exudyn", {"reference__exudyn_step": 1e-10}, "reference.exudyn_step", "more than limits.max_steps"),
    ],
)  # fmt: skip
def test_a_run_that_cannot_fit_is_rejected_before_any_work(solver, sections, key, words):
    sc = build(document(**sections))
    started = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        get_solver(solver).solve(sc)
    assert time.perf_counter() - started < 1.0  # nothing was allocated or integrated
    assert info.value.key == key and words in str(info.value)


def test_the_memory_estimate_is_checked_against_what_is_available():
    sc = scenario("type200-3s")
    demands = get_solver("statetime").demands(sc)
    need = resources.BASE_BYTES + sum(d.nbytes for d in demands)
    assert 100 * 2**20 < need < 1 * 2**30  # measured: 135 MiB traced, about 0.4 GiB resident
    resources.check(sc, "statetime", demands, memory=need)
    with pytest.raises(ScenarioError, match=r"statetime needs about 0\.\d+ GiB \(4\.38e\+05 unknowns\)"):
        resources.check(sc, "statetime", demands, memory=need / 2)


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ("rate = 1e9\nlinear_impulse = [0.02, 0.0, 0.0]", "pulses.rate", "gives 4e+08 pulses; at most 1000000"),
        ("rate = 10.0\ncount = 10000000", "pulses.count", "must be <= 1000000"),
    ],
)  # fmt: skip
def test_pulse_trains_are_counted_before_they_are_built(write_toml, text, key, words):
    path = write_toml(MINIMAL.replace("rate = 10.0\nlinear_impulse = [0.02, 0.0, 0.0]", text))
    started = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        from statetime import load_scenario

        load_scenario(path)
    assert time.perf_counter() - started < 0.5 and info.value.key == key and words in str(info.value)


@pytest.mark.parametrize("solver", ["statetime", "scipy", "exudyn"])
def test_every_solver_stops_when_its_step_budget_is_spent(solver):
    doc = document(limits__max_steps=3, reference__exudyn_integrator="DOPRI5")
    traj = get_solver(solver).solve(build(doc))
    assert traj.status == "failed" and "spent its step budget (limits.max_steps = 3" in traj.message


def test_the_wall_budget_stops_newton_and_keeps_the_stage_history():
    traj = get_solver("statetime").solve(build(document(limits__wall_time=1e-3)))
    assert traj.status == "failed" and "wall-time budget (limits.wall_time = 0.001 s" in traj.message
    assert traj.info["stages"][0]["iterations"] >= 1  # a stopped run keeps what it did
    march = get_solver("statetime").solve(build(document(limits__wall_time=1e-3)), strategy="sweep")
    assert march.status == "failed" and "marching window 1 of 13" in march.message


@pytest.mark.parametrize("solver", ["statetime", "scipy", "exudyn"])
def test_solvers_stop_where_the_flight_leaves_the_model(solver):
    """Once SciPy shrank its steps for 11 minutes past the model's range; now a watcher stops
    the references at the first step outside it (here a 115 m/s jump at 0.25 s)."""
    doc = document()
    doc["pulses"] = {"times": [0.25], "linear_impulse": [6.0, 0.0, 0.0]}
    traj = get_solver(solver).solve(build(doc))
    assert traj.status == "out_of_model" and "speed = 115.2 m/s" in traj.message
    t = float(traj.message.split("t = ")[1].split(" s")[0])
    assert 0.25 <= t <= 0.2501


def test_progress_lines_on_long_runs(monkeypatch):
    import io

    import statetime.running.budget

    monkeypatch.setattr(statetime.running.budget, "PROGRESS_PERIOD", 0.0)
    stream = io.StringIO()
    traj = get_solver("scipy").solve(scenario("type200-reduced-spin"), progress=stream)
    lines = stream.getvalue().splitlines()
    assert traj.ok and len(lines) > 10 and lines[-1].startswith("statetime: scipy ") and "of 0.5 s" in lines[-1]
    budget = Budget(scenario("ballistic-pulses").limits, "x", 1.0, progress=None)
    budget.spend(5)
    assert budget.steps == 5


def test_a_hundred_thousand_pulses_stop_within_the_wall_time(tmp_path):
    """The closed-form guess is linear in pulses and rows and spends the budget: a 10^5-pulse
    table with wall_time = 5 ends in seconds, saying where, instead of running for hours."""
    n = 100_000
    times = np.linspace(0.3 / (n + 1), 0.3 * n / (n + 1), n)
    (tmp_path / "pulses.csv").write_text("t,G1,G2,G3,H1,H2,H3\n" + "".join(f"{t!r},3e-7,0,0,0,0,0\n" for t in
                                                                         times.tolist()))  # fmt: skip
    text = MINIMAL.replace("start = 0.1\nrate = 10.0\nlinear_impulse = [0.02, 0.0, 0.0]", 'table = "pulses.csv"')
    (tmp_path / "x.toml").write_text(text.replace("duration = 0.5", "duration = 0.3")
                                     + "[statetime]\nelements_per_interval = 6\n[limits]\nwall_time = 5\n")  # fmt: skip
    started = time.perf_counter()
    done = subprocess.run([STATETIME, "run", str(tmp_path / "x.toml"), "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 1 and "spent its wall-time budget (limits.wall_time = 5 s" in done.stderr
    assert time.perf_counter() - started < 60  # load, compile, 5 s of work and the way out
    assert json.loads((tmp_path / "r" / "run.json").read_text())["status"] == "failed"


@pytest.mark.parametrize("case", ["1e-6 s flight", "pulses 1e-7 s from the ends", "12,000 elements per interval"])
def test_a_residual_stalled_at_its_round_off_floor_is_converged_and_said(case):
    """Very short elements put the scaled residual's round-off floor above newton_tol = 1e-10 (it
    grows as 1/h): Newton used to spend 25 iterations there and advise more elements, which only
    raises the floor. Now the stalled stage is accepted at the floor, run.json says so, and the
    result matches SciPy."""
    doc = scenario_from_dict(tomllib.loads(MINIMAL)).to_document()
    doc["statetime"]["elements_per_interval"] = 6
    if case == "1e-6 s flight":
        doc["duration"] = 1e-6
        del doc["pulses"]
    elif case == "pulses 1e-7 s from the ends":
        doc["duration"] = 0.3
        doc["pulses"] = {"times": [1e-7, 0.15, 0.3 - 1e-7], "linear_impulse": [0.03, 0.0015, 0.0]}
    else:
        doc["duration"] = 0.3
        doc["pulses"] = {"start": 0.02, "rate": 25.0, "linear_impulse": [0.03, 0.0015, 0.0]}  # 96,000 elements
        doc["statetime"]["elements_per_interval"] = 12_000
    sc = scenario_from_dict(doc)
    traj = get_solver("statetime").solve(sc, throw=True)
    assert traj.info["residual_floor"] > sc.statetime.newton_tol / 4  # the floor is what stopped it
    assert any(stage["at_floor"] for stage in traj.info["stages"])
    assert any("round-off floor" in w for w in traj.info["warnings"])
    ref = get_solver("scipy").solve(sc, throw=True)
    assert np.abs(traj.x - ref.x).max() < 1e-9 and np.abs(traj.v - ref.v).max() < 1e-7


def test_too_many_ranks_is_the_same_answer_for_parareal_and_the_state_time_solver(tmp_path):
    mpiexec = Path(sys.executable).parent / "mpiexec"
    if not mpiexec.exists():
        pytest.skip("the mpi extra is not installed")
    path = tmp_path / "two-intervals.toml"
    path.write_text(MINIMAL.replace("duration = 0.5", "duration = 0.15"))  # one pulse at 0.1 s: two intervals
    for solver in ("statetime", "parareal"):
        done = subprocess.run([str(mpiexec), "-n", "3", STATETIME, "run", str(path), "--solver", solver, "--out",
                               str(tmp_path / solver)], capture_output=True, text=True, timeout=120)  # fmt: skip
        assert done.returncode == 2, (solver, done.stderr)
        assert done.stderr.count("3 ranks for 2 pulse intervals") == 1 and "Traceback" not in done.stderr


def test_a_tolerance_out_of_reach_fails_before_a_cycle_outgrows_the_memory(monkeypatch):
    """Each cycle's next mesh is checked against the memory before it is built: an unreachable
    tolerance is a failed run saying so, never a MemoryError (or the machine's memory) minutes later."""
    import statetime
    from statetime.running import resources

    monkeypatch.setattr(resources, "available_memory", lambda *a, **k: 420 * 2**20)
    done = statetime.solve("type200-reduced-spin", tolerance=1e-300)
    assert done.status == "failed" and "statetime.tolerance: after" in done.message, done.message
    assert "would need about" in done.message and "loosen the tolerance" in done.message
    cycles = done.info["adaptivity"]["cycles"]
    assert 1 <= len(cycles) < 8 and not done.info["adaptivity"]["reached"]


def test_check_refuses_a_tolerance_it_predicts_unreachable(capsys):
    from statetime.reports.cli import main

    assert main(["check", "type200-reduced-spin", "--set", "statetime.tolerance=1e-300"]) == 1
    out = capsys.readouterr().out
    assert "valid, but a state-time run would fail: statetime.tolerance: 1e-300 m is predicted to need" in out
    assert "more than max_adapt_cycles = 8" in out
