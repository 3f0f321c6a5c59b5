"""Tight-tolerance SciPy reference: the despun equations, segment by segment.

Each inter-pulse segment is integrated by ``solve_ivp`` (DOP853 by default, rtol
``scipy_rtol``); the pulse jumps are applied between segments, and the dense output is
read at the sample grid's times.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from statetime import aero as aero_model
from statetime.errors import SolverError
from statetime.pointwise import DespunRHS
from statetime.postprocess import initial_expansion, trajectory_from_states
from statetime.pulses import rate_jump, velocity_jump
from statetime.runinfo import measured
from statetime.sampling import breakpoints, interval_index, sample_grid
from statetime.trajectory import Trajectory

ATOL_PER_RTOL = 1e-3  # atol = rtol * 1e-3: states are O(1) or larger in SI, never atol == rtol
SOLVER = "scipy"


def solve(scenario, *, rtol: float | None = None, method: str | None = None, throw: bool = False) -> Trajectory:
    """Integrate ``scenario`` with SciPy and sample it on the scenario's grid.

    Parameters
    ----------
    scenario : Scenario
    rtol, method : override ``[reference] scipy_rtol`` / ``scipy_method``.
    throw : raise :class:`SolverError` instead of returning a failed Trajectory.
    """
    rtol = rtol or scenario.reference.scipy_rtol
    method = method or scenario.reference.scipy_method
    info = {"settings": {"method": method, "rtol": rtol, "atol": rtol * ATOL_PER_RTOL}}
    try:
        with measured(info):
            states, expansions, nfev = _integrate(scenario, rtol, method)
    except SolverError as exc:
        if throw:
            raise
        return Trajectory.failed(SOLVER, str(exc), info)
    info["function_evaluations"] = nfev
    t, side, y = states
    return trajectory_from_states(
        scenario, SOLVER, t, side, y[:, 0:3], y[:, 3:6], y[:, 15:18], y[:, 6:15].reshape(-1, 3, 3),
        expansions=expansions if scenario.aero.linearization == "sliding" else None, info=info,
    )  # fmt: skip


def initial_state(scenario) -> np.ndarray:
    """y0 = (x0, v0, C0 row-major, w0), shape (18,)."""
    init = scenario.initial
    return np.concatenate((init.position, init.velocity, np.ravel(init.dcm), init.angular_velocity)).astype(float)


def _integrate(scenario, rtol: float, method: str):
    craft = scenario.craft
    inertia = np.asarray(craft.inertia)
    ac = aero_model.AeroConstants.from_scenario(scenario)
    rhs = DespunRHS(scenario, ac)
    pulse_times, linear, angular = scenario.pulses.arrays()
    bounds = breakpoints(scenario)
    t, side = sample_grid(scenario)
    segment = interval_index(t, side, pulse_times)
    out = np.empty((len(t), 18))
    expansions = np.empty((len(bounds) - 1, 4))
    expansions[0] = initial_expansion(scenario)
    y = initial_state(scenario)
    nfev = 0
    for s in range(len(bounds) - 1):
        if s > 0:  # pulse s-1 at bounds[s]
            dcm = y[6:15].reshape(3, 3)
            y = y.copy()
            y[3:6] += velocity_jump(dcm, linear[s - 1], craft.mass)
            y[15:18] += rate_jump(angular[s - 1], inertia)
            expansions[s] = [*y[3:6], dcm[0, 0]]
        if ac.sliding and ac.active:
            rhs.aero.set_expansion(expansions[s, :3], expansions[s, 3])
        sol = solve_ivp(
            rhs, (bounds[s], bounds[s + 1]), y, method=method, rtol=rtol, atol=rtol * ATOL_PER_RTOL,
            dense_output=True,
        )  # fmt: skip
        if sol.status != 0:
            raise SolverError(f"SciPy {method} failed on [{bounds[s]}, {bounds[s + 1]}] s: {sol.message}")
        nfev += sol.nfev
        rows = segment == s
        out[rows] = sol.sol(t[rows]).T
        out[rows & (t == bounds[s])] = y
        y = sol.y[:, -1]
        out[rows & (t == bounds[s + 1])] = y
    return (t, side, out), expansions, nfev
