"""The compiled marchers (statetime.reference.compiled: SciPy's DOP853 and RK45 as compiled loops)
are SciPy's algorithms step for step: the same evaluations and the same final state to round-off on
every bundled scenario, their dense output, budgets and the model's range kept."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS, scenario

import statetime
from statetime.solvers import run_solver

BUNDLED = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
PAIRS = [("dop853", "DOP853"), ("dopri5", "RK45")]


def final_state(run) -> np.ndarray:
    return run.y[-1]  # the model's whole state (the rigid body's x, v, C, w)


@pytest.mark.parametrize("name", BUNDLED)
@pytest.mark.parametrize(("compiled", "method", "rtol"), [("dop853", "DOP853", 1e-6), ("dop853", "DOP853", 1e-10),
                                                          ("dopri5", "RK45", 1e-7)])  # fmt: skip
def test_the_compiled_pair_is_scipys_step_for_step(name, compiled, method, rtol):
    case = scenario(name)
    ours = run_solver(compiled, case, rtol=rtol)
    theirs = run_solver("scipy", case, rtol=rtol, method=method)
    assert ours.ok and theirs.ok, (ours.message, theirs.message)
    # the same steps (a step decided within round-off of the tolerance may go the other way on another
    # CPU: one step either side); the evaluations as many, give or take a step's and a few dense outputs'
    assert abs(ours.info["steps"] - theirs.info["steps"]) <= 1
    assert abs(ours.info["counts"]["nfev"] - theirs.info["counts"]["nfev"]) <= 0.02 * theirs.info["counts"]["nfev"] + 16
    a, b = final_state(ours), final_state(theirs)
    assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b))
    first = ours.layout.fields[0].name  # x for the rigid body: every sample row, from dense output
    assert np.max(np.abs(ours.field(first) - theirs.field(first))) <= 1e-9 * np.max(np.abs(theirs.field(first)))


@pytest.mark.parametrize(("compiled", "method"), PAIRS)
def test_the_dense_output_is_scipys_between_the_samples(compiled, method):
    ours = statetime.solve("type200-reduced-spin", compiled, rtol=1e-8, dense_output=True)
    theirs = statetime.solve("type200-reduced-spin", "scipy", rtol=1e-8, method=method, dense_output=True)
    times = np.linspace(0.0, ours.t[-1], 997)[1:-1]
    a, b = ours.at(times), theirs.at(times)
    assert np.max(np.abs(a.y - b.y)) <= 1e-9 * np.max(np.abs(b.y))
    assert ours.sol.kind == theirs.sol.kind


def test_events_are_located_on_the_compiled_solution():
    ours = statetime.solve("torque-free-top", "dop853", events=["apogee"])
    theirs = statetime.solve("torque-free-top", "scipy", events=["apogee"])
    assert len(ours.t_events[0]) == len(theirs.t_events[0])
    assert np.allclose(ours.t_events[0], theirs.t_events[0], rtol=0, atol=1e-9)


def test_the_budget_and_the_models_range_are_kept():
    from statetime.scenario.load import with_settings

    spent = run_solver("dop853", with_settings(scenario("type200-reduced-spin"), {"limits.max_steps": 50}))
    assert spent.status == "failed" and "max_steps" in spent.message, spent.message
    fast = with_settings(scenario("type200-3s-cubic"), {"initial.velocity": [400.0, 0.0, 0.0]})
    ours, theirs = run_solver("dop853", fast), run_solver("scipy", fast)
    assert ours.status == theirs.status == "out_of_model", (ours.message, theirs.message)
