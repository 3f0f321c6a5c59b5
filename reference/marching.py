"""The marching references' one loop: the despun equations interval by interval, the pulses between.

Every time-marching reference (SciPy's integrators, the compiled Runge-Kutta pairs, Parareal's
propagators) is this loop with a different *stepper*, the object that integrates one inter-pulse
segment: :class:`IntervalIntegrator` applies each pulse's jumps, sets the sliding expansion point,
hands the segment to the stepper with its sample rows, keeps each interval's dense output and
counts the evaluations; the stepper spends the budget and stops a flight that leaves the
aerodynamic model's range (where the step size would otherwise shrink without end).

A stepper has ``segment(rhs, t0, t1, y0, t_eval, rtol, atol, budget, body, dense)`` (``body``: the
scenario's :class:`statetime.models.Model`, whose range of validity it watches) returning
(the states at ``t_eval`` inside (t0, t1) (n, n_y), y(t1), (nfev, njev, nlu), the segment's dense
output or None): :class:`ScipyStepper` (SciPy's ``OdeSolver`` classes, stepped as ``solve_ivp``
steps them) and ``statetime.reference.compiled_rk.CompiledStepper``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK45, OdeSolution, Radau

from statetime.errors import ResultError, SolverError
from statetime.models import model_of
from statetime.models.rigid_body.aero import model_for
from statetime.results.checks import OUT_OF_MODEL
from statetime.results.continuous import DENSE_OUTPUT
from statetime.running.budget import Budget
from statetime.sampling import breakpoints, interval_index
from statetime.scenario.studies import order_study
from statetime.solvers import Run, Solver, States

ATOL_PER_RTOL = 1e-3  # atol = rtol * 1e-3: states are O(1) or larger in SI, never atol == rtol
METHODS = {"DOP853": DOP853, "RK45": RK45, "Radau": Radau, "LSODA": LSODA, "BDF": BDF}


def states_from_rows(scenario, y: np.ndarray, expansions: np.ndarray | None) -> States:
    """Sampled marching states y (n, n_y) as :class:`States` (the interval records, a rigid body's
    expansion points, only when its aerodynamic model slides)."""
    sliding = expansions is not None and model_for(scenario).sliding_active
    return States(y=y, expansions=expansions if sliding else None)


def check_range(body, t: float, y: np.ndarray) -> None:
    """The model's range of validity on one state (it runs once per step): out_of_model outside it."""
    reason = body.outside(t, y)
    if reason is not None:
        raise ResultError(OUT_OF_MODEL, reason)


class ScipyStepper:
    """A segment by one of SciPy's ``OdeSolver`` classes (:data:`METHODS`), step by step as
    ``solve_ivp`` steps it, so that each step can be watched."""

    def __init__(self, method: str) -> None:
        self.method = method

    def segment(self, rhs, t0: float, t1: float, y0: np.ndarray, t_eval: np.ndarray, rtol: float, atol: float,
                budget, body, dense: bool):  # fmt: skip
        check_range(body, t0, y0)
        solver = METHODS[self.method](rhs, t0, y0, t1, rtol=rtol, atol=atol)
        # the explicit methods keep the first derivative (f); BDF and LSODA keep none that is public
        first = solver.f if isinstance(getattr(solver, "f", None), np.ndarray) else rhs(t0, y0)
        if not np.all(np.isfinite(first)):  # an integrator's step would shrink for ever on a NaN
            raise SolverError(f"the equations give non-finite derivatives at t = {t0:.9g} s (the aerodynamic law, "
                              "or a plugin's, returns NaN or inf there)")  # fmt: skip
        out = np.empty((len(t_eval), len(y0)))
        steps: list | None = [] if dense else None
        done = 0
        while solver.status == "running":
            message = solver.step()
            if solver.status == "failed":
                raise SolverError(f"SciPy {self.method} failed on [{t0}, {t1}] s at t = {solver.t:.9g} s: {message}")
            budget.spend(t=solver.t)
            check_range(body, solver.t, solver.y)
            if steps is not None:
                steps.append(solver.dense_output())
            upto = np.searchsorted(t_eval, solver.t, side="right")
            if upto > done:
                out[done:upto] = solver.dense_output()(t_eval[done:upto]).T
                done = upto
        piece = OdeSolution(np.array([t0, *(step.t for step in steps)]), steps) if steps is not None else None
        return out, solver.y, (solver.nfev, solver.njev, solver.nlu), piece


def step_ends(piece) -> np.ndarray:
    """The step boundaries of a segment's dense output (SciPy's OdeSolution or a CompiledPiece)."""
    return np.asarray(piece.ts if isinstance(piece, OdeSolution) else piece.ends)


class IntervalIntegrator:
    """The despun equations of one scenario, integrated interval by interval (the pulse
    jumps between intervals) by ``stepper`` at tolerance ``rtol`` (atol = rtol x ATOL_PER_RTOL).
    Shared by every marching reference and by the Parareal peer, whose propagators are two of these.

    ``t``, ``side`` (n,): the sample rows, or None for a propagator that samples nothing.
    ``dense``: keep every interval's dense output (:meth:`evaluate`, the run's continuous solution).
    """

    def __init__(self, scenario, stepper, rtol: float, budget, t=None, side=None, dense: bool = False) -> None:
        self.scenario, self.stepper, self.rtol, self.budget = scenario, stepper, rtol, budget
        self.body = model_of(scenario)
        self.rhs = self.body.rhs()
        self.pulse_times = self.body.pulse_times()
        self.bounds = breakpoints(scenario)
        self.t, self.side = t, side
        self.segment = interval_index(t, side, self.pulse_times) if t is not None else None
        # the sample rows are sorted by time, so each interval's are one run of them: rows[s]:rows[s + 1]
        self.rows = np.searchsorted(self.segment, np.arange(len(self.bounds))) if t is not None else None
        self.nfev = self.njev = self.nlu = 0
        self.pieces: dict = {}  # interval -> its steps' dense output
        self.steps: list[np.ndarray] | None = [] if dense else None  # the step ends of each interval

    def evaluate(self, t: np.ndarray, side: np.ndarray) -> np.ndarray:
        """The states (n, n_y) at rows (t, side) from the kept interpolants (``dense=True``)."""
        y = np.empty((len(t), self.body.state.size))
        piece = interval_index(t, side, self.pulse_times)
        for s in np.unique(piece):  # one interpolant per inter-pulse interval: a loop over pulses
            y[piece == s] = self.pieces[int(s)](t[piece == s]).T
        return y

    def run(self, y: np.ndarray, first: int, stop: int, out: np.ndarray | None = None,
            expansions: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
        """Integrate intervals first .. stop - 1 from ``y``, the state at the start of interval
        ``first`` before its pulse (pulse first - 1 is applied first); return the state at the
        end of interval stop - 1 (pre-pulse). Sample rows of those intervals go into ``out``
        (n, n_y), the interval records into ``expansions`` (P + 1, record size)."""
        bounds, t, body = self.bounds, self.t, self.body
        rtol, atol, dense = self.rtol, self.rtol * ATOL_PER_RTOL, self.steps is not None
        for s in range(first, stop):
            if s > 0:  # pulse s-1 at bounds[s]
                y = body.jump(y[None, :], np.array([s - 1]))[0]
            record = body.begin_interval(self.rhs, y)
            if expansions is not None and record is not None:
                expansions[s] = record
            if out is None:
                _, y_end, evaluations, piece = self.stepper.segment(
                    self.rhs, bounds[s], bounds[s + 1], y, np.zeros(0), rtol, atol, self.budget, body, dense
                )
            else:
                lo, hi = self.rows[s], self.rows[s + 1]
                times = t[lo:hi]
                inner = (times > bounds[s]) & (times < bounds[s + 1])
                rows = out[lo:hi]
                rows[inner], y_end, evaluations, piece = self.stepper.segment(
                    self.rhs, bounds[s], bounds[s + 1], y, times[inner], rtol, atol, self.budget, body, dense
                )
                rows[times == bounds[s]] = y
                rows[times == bounds[s + 1]] = y_end
            if piece is not None:
                self.pieces[s] = piece
                self.steps.append(step_ends(piece))
            self.nfev, self.njev, self.nlu = (a + b for a, b in zip((self.nfev, self.njev, self.nlu), evaluations,
                                                                     strict=True))  # fmt: skip
            y = y_end
        return y


def integrate(run, stepper, rtol: float):
    """The marching solve of ``run`` (:class:`statetime.solvers.Run`) by ``stepper``: the sampled states
    (n, n_y), the interval records (a rigid body's expansion points, (P + 1, 4); None for a model
    without them) and the integrator (its counts and dense output)."""
    scenario = run.scenario
    fine = IntervalIntegrator(scenario, stepper, rtol, run.budget, run.t, run.side, run.dense)
    out = np.empty((len(run.t), fine.body.state.size))
    records = fine.body.record_size
    expansions = np.empty((len(fine.bounds) - 1, records)) if records else None
    fine.run(fine.body.initial_state(), 0, len(fine.bounds) - 1, out, expansions)
    return out, expansions, fine


class MarchingSolver(Solver):
    """A time-marching reference: :func:`integrate` with the stepper and tolerance it names."""

    role = "reference"

    def stepper(self, run: Run):
        raise NotImplementedError

    def rtol(self, run: Run) -> float:
        return run.scenario.reference.scipy_rtol

    def warm_up(self) -> None:
        """The compiled right-hand side (and the stepper's own kernels), once, on the study problem."""
        tiny = order_study(elements_per_interval=1)
        run = Run(scenario=tiny, t=np.array([0.0, tiny.duration]), side=np.zeros(2, dtype=int),
                  budget=Budget(tiny.limits, self.name, tiny.duration))  # fmt: skip
        integrate(run, self.stepper(run), 1e-3)

    def _solve(self, run: Run, info: dict) -> States:
        y, expansions, fine = integrate(run, self.stepper(run), self.rtol(run))
        info["function_evaluations"] = fine.nfev
        info["counts"] = {"nfev": fine.nfev, "njev": fine.njev, "nlu": fine.nlu}
        states = states_from_rows(run.scenario, y, expansions)
        if fine.steps is None:
            return states
        return dataclasses.replace(states, dense=(fine.evaluate, np.concatenate(fine.steps), DENSE_OUTPUT))
