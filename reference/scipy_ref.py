"""Tight-tolerance SciPy reference: the despun equations, segment by segment.

Each inter-pulse segment is integrated by ``solve_ivp`` (DOP853 by default, rtol
``scipy_rtol``); the pulse jumps are applied between segments, and the dense output is
read at the sample grid's times.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from statetime.aero import expansion_point, model_for
from statetime.errors import SolverError
from statetime.pointwise import DespunRHS
from statetime.pulses import rate_jump, velocity_jump
from statetime.sampling import breakpoints, interval_index
from statetime.solvers import Run, Solver, States
from statetime.state import Y_C, Y_SIZE, Y_V, Y_W, Y_X

ATOL_PER_RTOL = 1e-3  # atol = rtol * 1e-3: states are O(1) or larger in SI, never atol == rtol


class ScipySolver(Solver):
    """SciPy ``solve_ivp`` (DOP853 at rtol 1e-11 by default) of the despun equations."""

    name = "scipy"
    label = "SciPy"
    style = {"color": "k", "lw": 1.0, "ls": "--"}
    role = "reference"
    gate_reference = True
    options = {"rtol": "reference.scipy_rtol", "method": "reference.scipy_method"}

    def settings(self, run: Run) -> dict:
        ref = run.scenario.reference
        return {"method": ref.scipy_method, "rtol": ref.scipy_rtol, "atol": ref.scipy_rtol * ATOL_PER_RTOL}

    def _solve(self, run: Run, info: dict) -> States:
        y, expansions, nfev = _integrate(run)
        info["function_evaluations"] = nfev
        model = model_for(run.scenario)
        return States(x=y[:, Y_X], v=y[:, Y_V], omega=y[:, Y_W], dcm=y[:, Y_C].reshape(-1, 3, 3),
                      expansions=expansions if model.sliding_active else None)  # fmt: skip


def initial_state(scenario) -> np.ndarray:
    """y0 = (x0, v0, C0 row-major, w0), shape (18,)."""
    init = scenario.initial
    return np.concatenate((init.position, init.velocity, np.ravel(init.dcm), init.angular_velocity)).astype(float)


def _integrate(run: Run):
    scenario = run.scenario
    ref = scenario.reference
    rtol, method = ref.scipy_rtol, ref.scipy_method
    craft = scenario.craft
    inertia = np.asarray(craft.inertia)
    model = model_for(scenario)
    rhs = DespunRHS(scenario, model)
    pulse_times, linear, angular = scenario.pulses.arrays()
    bounds = breakpoints(scenario)
    t, side = run.t, run.side
    segment = interval_index(t, side, pulse_times)
    out = np.empty((len(t), Y_SIZE))
    expansions = np.empty((len(bounds) - 1, 4))
    y = initial_state(scenario)
    nfev = 0
    for s in range(len(bounds) - 1):
        if s > 0:  # pulse s-1 at bounds[s]
            dcm = y[Y_C].reshape(3, 3)
            y = y.copy()
            y[Y_V] += velocity_jump(dcm, linear[s - 1], craft.mass)
            y[Y_W] += rate_jump(angular[s - 1], inertia)
        expansions[s] = expansion_point(y[Y_V], y[Y_C].reshape(3, 3))
        if model.sliding_active:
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
    return out, expansions, nfev
