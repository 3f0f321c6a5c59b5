"""Tight-tolerance SciPy reference: the despun equations, segment by segment.

Each inter-pulse segment is integrated by SciPy's ``OdeSolver`` of ``scipy_method``
(DOP853 by default, rtol ``scipy_rtol``), stepped here as ``solve_ivp`` steps it, so that
each step can be watched: it spends the run's budget and stops a flight that leaves the
aerodynamic model's range (where the step size would otherwise shrink without end). The
pulse jumps are applied between segments; the sample rows inside a step are read from that
step's dense output (memory grows with the samples, never with the steps).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK45, OdeSolution, Radau

from statetime.errors import ResultError, SolverError
from statetime.physics.aero import expansion_point, model_for
from statetime.physics.dynamics import DespunRHS
from statetime.physics.pulses import rate_jump, velocity_jump
from statetime.results.checks import OUT_OF_MODEL, out_of_model_message
from statetime.results.continuous import DENSE_OUTPUT
from statetime.sampling import breakpoints, interval_index
from statetime.scenario.studies import order_study
from statetime.solvers import Run, Solver, States
from statetime.state import Y_C, Y_SIZE, Y_V, Y_W, Y_X

ATOL_PER_RTOL = 1e-3  # atol = rtol * 1e-3: states are O(1) or larger in SI, never atol == rtol
METHODS = {"DOP853": DOP853, "RK45": RK45, "Radau": Radau, "LSODA": LSODA, "BDF": BDF}


class ScipySolver(Solver):
    """SciPy ``solve_ivp`` (DOP853 at rtol 1e-11 by default) of the despun equations."""

    name = "scipy"
    label = "SciPy"
    style = {"color": "k", "lw": 1.0, "ls": "--"}
    role = "reference"
    gate_reference = True
    options = {"rtol": "reference.scipy_rtol", "method": "reference.scipy_method"}

    def warm_up(self) -> None:
        """The compiled right-hand side, once, on the study problem."""
        tiny = order_study(elements_per_interval=1)
        DespunRHS(tiny, model_for(tiny))(0.0, initial_state(tiny))

    def settings(self, run: Run) -> dict:
        ref = run.scenario.reference
        return {"method": ref.scipy_method, "rtol": ref.scipy_rtol, "atol": ref.scipy_rtol * ATOL_PER_RTOL}

    def _solve(self, run: Run, info: dict) -> States:
        y, expansions, fine = _integrate(run)
        info["function_evaluations"] = fine.nfev
        info["counts"] = {"nfev": fine.nfev, "njev": fine.njev, "nlu": fine.nlu}
        states = states_from_rows(run.scenario, y, expansions)
        if fine.steps is None:
            return states
        return dataclasses.replace(states, dense=(fine.evaluate, np.concatenate(fine.steps), DENSE_OUTPUT))


def states_from_rows(scenario, y: np.ndarray, expansions: np.ndarray) -> States:
    """Sampled marching states y (n, 18) as :class:`States` (expansion points only when the
    model slides)."""
    sliding = model_for(scenario).sliding_active
    return States(x=y[:, Y_X], v=y[:, Y_V], omega=y[:, Y_W], dcm=y[:, Y_C].reshape(-1, 3, 3),
                  expansions=expansions if sliding else None)  # fmt: skip


def initial_state(scenario) -> np.ndarray:
    """y0 = (x0, v0, C0 row-major, w0), shape (18,)."""
    init = scenario.initial
    return np.concatenate((init.position, init.velocity, np.ravel(init.dcm), init.angular_velocity)).astype(float)


def _segment(rhs, t0: float, t1: float, y0: np.ndarray, t_eval: np.ndarray, method: str, rtol: float, budget, model,
             dense: list | None = None) -> tuple[np.ndarray, np.ndarray, tuple[int, int, int]]:  # fmt: skip
    """Integrate one segment step by step; return the states at ``t_eval`` (inside (t0, t1)),
    shape (n, 18), the state at t1 and the evaluations (function, Jacobian, LU). Each step spends
    the budget; a state outside the model's range raises ResultError ("out_of_model"). ``dense``: a list
    that receives every step's interpolant (solve_ivp's ``dense_output``)."""
    watched = model.enabled
    if watched:
        assert Y_V == slice(3, 6)
        _check_range(model, t0, y0)
    solver = METHODS[method](rhs, t0, y0, t1, rtol=rtol, atol=rtol * ATOL_PER_RTOL)
    # the explicit methods keep the first derivative (f); BDF and LSODA keep none that is public
    first = solver.f if isinstance(getattr(solver, "f", None), np.ndarray) else rhs(t0, y0)
    if not np.all(np.isfinite(first)):  # an integrator's step would shrink for ever on a NaN
        raise SolverError(f"the equations give non-finite derivatives at t = {t0:.9g} s (the aerodynamic law, or "
                          "a plugin's, returns NaN or inf there)")  # fmt: skip
    out = np.empty((len(t_eval), Y_SIZE))
    done = 0
    while solver.status == "running":
        message = solver.step()
        if solver.status == "failed":
            raise SolverError(f"SciPy {method} failed on [{t0}, {t1}] s at t = {solver.t:.9g} s: {message}")
        budget.spend(t=solver.t)
        if watched:
            _check_range(model, solver.t, solver.y)
        if dense is not None:
            dense.append(solver.dense_output())
        upto = np.searchsorted(t_eval, solver.t, side="right")
        if upto > done:
            out[done:upto] = solver.dense_output()(t_eval[done:upto]).T
            done = upto
    return out, solver.y, (solver.nfev, solver.njev, solver.nlu)


def _check_range(model, t: float, y: np.ndarray) -> None:
    """The model's range on one state, in floats (it runs once per step)."""
    speed, c11 = math.hypot(y[3], y[4], y[5]), y[Y_C.start]
    if not model.in_range(speed, c11):
        raise ResultError(OUT_OF_MODEL, out_of_model_message(t, c11, speed))


class IntervalIntegrator:
    """The despun equations of one scenario, integrated interval by interval (the pulse
    jumps between intervals), with a given SciPy method and tolerance. Shared by this
    reference and the Parareal peer (reference.parareal), whose propagators are two of these.

    ``t``, ``side`` (n,): the sample rows, or None for a propagator that samples nothing.
    ``dense``: keep every step's interpolant (:meth:`evaluate`, the run's continuous solution).
    """

    def __init__(self, scenario, method: str, rtol: float, budget, t=None, side=None, dense: bool = False) -> None:
        self.scenario, self.method, self.rtol, self.budget = scenario, method, rtol, budget
        self.model = model_for(scenario)
        self.rhs = DespunRHS(scenario, self.model)
        self.pulse_times, self.linear, self.angular = scenario.pulses.arrays()
        self.inertia = np.asarray(scenario.craft.inertia)
        self.bounds = breakpoints(scenario)
        self.t, self.side = t, side
        self.segment = interval_index(t, side, self.pulse_times) if t is not None else None
        self.nfev = self.njev = self.nlu = 0
        self.pieces: dict[int, OdeSolution] = {}  # interval -> its steps' interpolants (dense)
        self.steps: list[np.ndarray] | None = [] if dense else None  # the step ends of each interval

    def evaluate(self, t: np.ndarray, side: np.ndarray) -> tuple[np.ndarray, ...]:
        """x, v, omega, dcm at rows (t, side) from the kept interpolants (``dense=True``)."""
        y = np.empty((len(t), Y_SIZE))
        piece = interval_index(t, side, self.pulse_times)
        for s in np.unique(piece):  # one interpolant per inter-pulse interval: a loop over pulses
            y[piece == s] = self.pieces[int(s)](t[piece == s]).T
        return y[:, Y_X], y[:, Y_V], y[:, Y_W], y[:, Y_C].reshape(-1, 3, 3)

    def run(self, y: np.ndarray, first: int, stop: int, out: np.ndarray | None = None,
            expansions: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        """Integrate intervals first .. stop - 1 from ``y``, the state at the start of interval
        ``first`` before its pulse (pulse first - 1 is applied first); return the state at the
        end of interval stop - 1 (pre-pulse). Sample rows of those intervals go into ``out``
        (n, 18), expansion points into ``expansions`` (P + 1, 4)."""
        bounds, craft, t = self.bounds, self.scenario.craft, self.t
        for s in range(first, stop):
            if s > 0:  # pulse s-1 at bounds[s]
                dcm = y[Y_C].reshape(3, 3)
                y = y.copy()
                y[Y_V] += velocity_jump(dcm, self.linear[s - 1], craft.mass)
                y[Y_W] += rate_jump(self.angular[s - 1], self.inertia)
            point = expansion_point(y[Y_V], y[Y_C].reshape(3, 3))
            if expansions is not None:
                expansions[s] = point
            if self.model.sliding_active:
                self.rhs.set_expansion(point[:3], point[3])
            dense = [] if self.steps is not None else None
            if out is None:
                _, y_end, evaluations = _segment(self.rhs, bounds[s], bounds[s + 1], y, np.zeros(0), self.method,
                                                 self.rtol, self.budget, self.model, dense)  # fmt: skip
            else:
                rows = self.segment == s
                inner = rows & (t > bounds[s]) & (t < bounds[s + 1])
                out[inner], y_end, evaluations = _segment(self.rhs, bounds[s], bounds[s + 1], y, t[inner],
                                                          self.method, self.rtol, self.budget, self.model,
                                                          dense)  # fmt: skip
                out[rows & (t == bounds[s])] = y
                out[rows & (t == bounds[s + 1])] = y_end
            if dense is not None:
                ends = np.array([bounds[s], *(step.t for step in dense)])
                self.pieces[s] = OdeSolution(ends, dense)
                self.steps.append(ends)
            self.nfev, self.njev, self.nlu = (a + b for a, b in zip((self.nfev, self.njev, self.nlu), evaluations,
                                                                     strict=True))  # fmt: skip
            y = y_end
        return y


def _integrate(run: Run):
    scenario = run.scenario
    ref = scenario.reference
    fine = IntervalIntegrator(scenario, ref.scipy_method, ref.scipy_rtol, run.budget, run.t, run.side, run.dense)
    out = np.empty((len(run.t), Y_SIZE))
    expansions = np.empty((len(fine.bounds) - 1, 4))
    fine.run(initial_state(scenario), 0, len(fine.bounds) - 1, out, expansions)
    return out, expansions, fine
