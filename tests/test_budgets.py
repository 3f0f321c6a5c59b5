"""Budgets hold whatever a solver does: a solver that never comes back to its own checks is
stopped from outside at its wall time, kernel compilation is never counted against it, and a
tolerance below what an integrator can resolve is refused."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import scenario

from statetime import ScenarioError
from statetime.running.budget import WATCHDOG_GRACE, compile_seconds
from statetime.solvers import Solver, States


class Forever(Solver):
    """A plugin-like solver that loops without ever spending its budget."""

    name, label, style = "forever", "forever", {}

    def _solve(self, run, info):
        while True:
            time.sleep(0.01)


def fresh_kernel():
    """A new compiled function each call: numba compiles it on its first call, wherever that is."""
    import numba

    @numba.njit(cache=False)
    def fresh(x):
        total = 0.0
        for i in range(x.size):
            total += np.sin(x[i]) * np.cos(x[i])
        return total

    return fresh


BUDGET_S = 0.2  # the wall time of the compiling solve: far above its own work, loaded or not


class CompilesFirst(Solver):
    """A solver whose first solve compiles kernels (as a first dG or distributed run does): fresh ones until
    numba's compile clock has run three budgets, so that compiling outlasts the budget on any machine."""

    name, label, style = "compiles", "compiles", {}

    def _solve(self, run, info):
        before = compile_seconds()
        for _ in range(200):  # bounded: were numba's compile events not counted, the test fails, not hangs
            if compile_seconds() - before >= 3 * BUDGET_S:
                break
            fresh_kernel()(np.ones(3))  # compiled now, inside the solve
        run.budget.spend()  # the solver's own check, right after the compilation
        n = len(run.t)
        return States(x=np.zeros((n, 3)), v=np.zeros((n, 3)), omega=np.zeros((n, 3)), dcm=np.tile(np.eye(3), (n, 1, 1)))


def limited(name="torque-free-top", wall_time=1.0):
    return scenario(name).replace(limits=scenario(name).limits.__class__(wall_time=wall_time))


def test_a_solver_that_never_returns_is_stopped_at_its_wall_time():
    started = time.perf_counter()
    traj = Forever().solve(limited(wall_time=1.0))
    took = time.perf_counter() - started
    assert traj.status == "failed" and "stopped from outside the solver" in traj.message
    assert 1.0 <= took < 1.0 + WATCHDOG_GRACE + 1.0


def test_compilation_is_not_counted_against_the_budget():
    # a budget measured against the machine's own compile time had failed under load (a twin compile slowed
    # by the busy cores set the budget above the solve's own compile): the solve now compiles for three budgets
    traj = CompilesFirst().solve(limited(wall_time=BUDGET_S))
    assert traj.ok, traj.message
    assert traj.info["compile_s"] > BUDGET_S and traj.info["wall_time_s"] < traj.info["compile_s"]


def test_a_nan_law_fails_the_reference_at_once(monkeypatch):
    from statetime.models.rigid_body.dynamics import DespunRHS
    from statetime.reference import scipy_ref

    solver = scipy_ref.ScipySolver()
    solver.prepare()  # its warm-up solves on the true law: run alone, this test had failed in it
    monkeypatch.setattr(DespunRHS, "__call__", lambda self, t, y: np.full(18, np.nan))
    started = time.perf_counter()
    traj = solver.solve(limited("type200-reduced-spin", wall_time=30.0))
    assert traj.status == "failed" and "non-finite derivatives" in traj.message
    assert time.perf_counter() - started < 5.0


@pytest.mark.parametrize("key", ["scipy_rtol", "exudyn_rtol"])
def test_a_tolerance_below_round_off_is_refused(key):
    with pytest.raises(ScenarioError, match=rf"reference\.{key}: must be >= 2.22e-14"):
        scenario("torque-free-top").replace(reference=scenario("torque-free-top").reference.__class__(**{key: 5e-324}))


@pytest.mark.parametrize("content", ["0", "-1", '{"host": "%s", "pid": 0}', "garbage"])
def test_a_lock_that_names_no_process_is_taken_over(tmp_path, content):
    import socket

    from statetime.running.outputs import LOCK, claim

    folder = tmp_path / "out"
    folder.mkdir()
    (folder / LOCK).write_text(content.replace("%s", socket.gethostname()))
    with claim(folder):  # no flock is held and no process is named: not "held by pid 0"
        pass
    assert not (folder / LOCK).exists()
