"""Newton-Raphson with continuation (paper eq. 22-23) on the whole state-time system.

Convergence is judged on the scaled residual: Newton rows divided by m V_ref, Euler rows
by I_max W_ref, Poisson rows by h_e W_ref, so that every entry is a dimensionless
relative imbalance. The step is reported scaled the same way (x by V_ref T, q by W_ref T).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from math import isfinite

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.fem import assembly
from statetime.fem.system import DiscreteSystem

MAX_BACKTRACKS = 6  # step halvings when a full Newton step increases the residual
# The final stage takes one more step after the residual test ("polish"): residual errors of
# newton_tol per row accumulate over the flight's nodes (1e-10 x 270,000 nodes left 1e-4 m at
# 15 s), and quadratic convergence makes the extra step reach round-off. A last correction
# already this small (scaled) is round-off itself, and the extra step is skipped.
POLISH_SKIP = 1e-14
# With modified Newton (``reuse``) the polish is up to this many steps on the kept factorisation
# instead of one full Newton step: each contracts by the chord rate (1e-6 on a window's own
# Jacobian, 1e-3 .. 2e-2 on one kept from earlier windows), for the price of a sweep each, not a
# new Jacobian. A further polish step is skipped when the contraction of the last two steps
# predicts a correction below CHORD_POLISH_SKIP (the rate test of SciPy's implicit Runge-Kutta
# Newton). That is the unknowns' own rounding (x is about 0.05 in its scale, so 1e-17), not
# POLISH_SKIP: a chord step leaves its error in the direction its Jacobian gets wrong, the same
# in every window, so errors of 1e-14 (scaled) added up over a march's windows (type200-3s-cubic:
# 2.3e-10 of the height relative, 2.2e-11 with 1e-16).
CHORD_POLISH_STEPS = 3
CHORD_POLISH_SKIP = 1e-16
REFACTOR_RATIO = 0.1  # modified Newton: refactor when a step reduces the residual less than this
ADAPT_RATIO = 0.1  # adaptive continuation: a stage contracting by less than this per step is too far
# A stage whose residual grows past this multiple of its first one (or turns non-finite) has
# diverged: with adaptive continuation it is abandoned at once for a shorter step.
DIVERGED_RATIO = 1e3
# A stage within FLOOR_ACCEPT x the estimated round-off floor whose residual fell by less than
# 1 / STALL_RATIO over two iterations has reached the floor (measured: a 96,000-element 0.3 s
# flight stalled at 2.7e-10 .. 3.2e-10 with the floor estimated at 4.8e-10; the 15 s flight, floor
# estimate 2.9e-10, reaches 1e-10 and never stalls)
FLOOR_ACCEPT = 4.0
STALL_RATIO = 0.5


@dataclass
class StageRecord:
    scale: float
    iterations: int = 0
    residuals: list[float] = field(default_factory=list)
    steps: list[float] = field(default_factory=list)
    converged: bool = False
    polished: bool = False  # one step taken after the residual test
    abandoned: bool = False  # given up for a smaller continuation step (adaptive continuation)
    at_floor: bool = False  # stopped on the residual's round-off floor, above tol (see newton_solve)
    wall_s: float = 0.0  # the stage's wall time, and the parts of it in residuals and linear steps
    residual_s: float = 0.0
    step_s: float = 0.0
    residual_evaluations: int = 0  # the residual's evaluations, backtracking included

    def as_dict(self) -> dict:
        return {"aero_scale": self.scale, "iterations": self.iterations, "residuals": self.residuals,
                "steps": self.steps, "converged": self.converged, "polished": self.polished,
                "abandoned": self.abandoned, "at_floor": self.at_floor, "wall_s": self.wall_s,
                "residual_s": self.residual_s, "step_s": self.step_s,
                "residual_evaluations": self.residual_evaluations}  # fmt: skip


def newton_stage(problem, u: NDArray, scale: float, linear, *, tol: float, max_iter: int,
                 record: StageRecord, reuse: bool = False, polish: bool = False, adapt_after: int | None = None,
                 threads: int | None = None, budget=None, floor=None) -> NDArray:  # fmt: skip
    """Newton on the whole flight at one continuation stage from ``u``; return the last
    iterate (see :func:`newton_solve` for the options, ``floor`` among them).

    ``linear`` is a backend of :mod:`statetime.fem.linear`: it builds J(u) from the discrete
    system itself (so the Jacobian's storage is its business) and solves. ``budget``
    (statetime.running.budget.Budget) counts each iteration.
    """
    system = DiscreteSystem(problem, problem.aero(scale), assembly.nodal_values(problem, u), threads=threads)
    spend = None
    if budget is not None:

        def spend():
            budget.spend(where=f"continuation stage at aero scale {scale:g}, Newton iteration {record.iterations}, "
                               f"scaled residual {record.residuals[-1]:.2e}")  # fmt: skip

    def step(x, r, refactor):
        dx = linear.step(system, x, r, refactor=refactor)
        if not reuse:
            linear.release()  # the factorisation is not reused: free it before the next Jacobian
        return dx

    try:
        return newton_solve(system.residual, step, u, row_scale=system.row_scale, col_scale=system.col_scale, tol=tol,
                            max_iter=max_iter, record=record, reuse=reuse, polish=polish,
                            adapt_after=adapt_after, spend=spend, floor=floor)  # fmt: skip
    finally:
        linear.release()


def newton_solve(residual, step, u: NDArray, *, row_scale: NDArray, col_scale: NDArray, tol: float, max_iter: int,
                 record: StageRecord, reuse: bool = False, polish: bool = False,
                 adapt_after: int | None = None, spend=None, reduce=None, floor=None,
                 refactor_first: bool = True, chord=None) -> NDArray:  # fmt: skip
    """Newton-Raphson with backtracking on the scaled residual; returns the last iterate.

    ``residual(u) -> r`` and ``step(u, r, refactor) -> x`` with J(u) x = r. ``record``
    receives the scaled residual before each step and the scaled step sizes. With ``reuse``
    (modified Newton) ``refactor`` is False while the residual contracts by REFACTOR_RATIO
    per step; ``refactor_first=False``: the first step too may use the factorisation that
    ``step`` kept from an earlier solve (the march's last window). A step on a kept
    factorisation that does not decrease the residual is not taken (its scaled size is
    recorded as 0): the next step rebuilds the Jacobian. With ``polish`` one more step (up to
    CHORD_POLISH_STEPS on a kept factorisation) follows the residual test (see POLISH_SKIP).
    With ``adapt_after`` the solve is abandoned (``record.abandoned``) once that many
    iterations have not reached ``tol`` and the last step contracted the residual by less
    than ADAPT_RATIO, or at once when it diverges (DIVERGED_RATIO); without, a diverged
    solve stops unconverged. ``reduce(local maxima (n,)) -> global maxima (n,)`` makes the norms global when
    ``u`` is one time slab of a distributed solve, so that every rank decides alike (the
    residual's and the step's in one collective per iteration).
    ``spend()``, if given, is called after every iteration (the work budget: it raises to
    stop). ``floor()``: the scaled residual's round-off floor (``DiscreteSystem.roundoff_floor``,
    asked for only once the residual stagnates above ``tol``): a residual within FLOOR_ACCEPT x
    the floor that has stopped falling is as small as double precision allows for this mesh; the
    stage then counts as converged (``record.at_floor``) instead of spending its iterations on
    round-off.

    ``chord``: the same chord steps compiled (:func:`statetime.fem.chord.chord_steps` with the residual and
    the kept factorisation bound, as :meth:`statetime.fem.chord.CompiledWindow.chord` binds them), taken
    for every step on a kept factorisation with ``reuse`` (neither ``adapt_after`` nor ``reduce``): a run
    of them is one call, back here for a fresh step, the floor's test or the end; ``spend`` is then called
    once per step it took, so a budget raises at the same step (after at most one run's few extra steps of
    work). A run's time is recorded as linear steps' (its residuals are not timed apart).
    """
    if chord is not None and not (reuse and adapt_after is None and reduce is None):
        raise ValueError("compiled chord steps are the modified Newton of one process without continuation")

    def largest(*pairs) -> list[float]:  # the largest |x s| of each (x, s); global in one reduce
        local = [scaled_max(x, s) for x, s in pairs]
        if reduce is None:
            return local
        ordered = np.array([v if np.isfinite(v) else np.inf for v in local])  # NaN has no order across ranks
        return [float(v) for v in reduce(ordered)]

    def scaled(r):
        return largest((r, row_scale))[0]

    def scaled_and_step(r, du):  # the residual's scaled norm and the step's, in one reduce
        return largest((r, row_scale), (du, col_scale))

    start = time.perf_counter()
    residual, step = _timed(residual, record, "residual_s", "residual_evaluations"), _timed(step, record, "step_s")
    r = residual(u)
    res = scaled(r)
    record.residuals.append(res)
    refactor = refactor_first
    polish_steps = 0

    def stalled_at_floor() -> bool:
        r = record.residuals
        if floor is None or len(r) < 3 or r[-1] < STALL_RATIO * r[-3]:
            return False
        return res <= FLOOR_ACCEPT * floor()

    def wanted():
        if res > tol and stalled_at_floor():
            record.at_floor = True
            return False
        if res > tol:
            slow = len(record.residuals) > 1 and record.residuals[-1] > ADAPT_RATIO * record.residuals[-2]
            if adapt_after is not None and record.iterations >= adapt_after and slow:
                record.abandoned = True
                return False
            return record.iterations < max_iter
        last = record.steps[-1] if record.steps else np.inf
        if polish_steps and len(record.steps) >= 2:
            rate = last / record.steps[-2] if record.steps[-2] > 0 else 0.0
            if rate < 1.0 and rate * last <= CHORD_POLISH_SKIP:  # the next correction would be round-off
                return False
        return polish and polish_steps < (CHORD_POLISH_STEPS if reuse else 1) and last > POLISH_SKIP

    while wanted():
        polishing = res <= tol
        fresh = refactor or (polishing and not reuse)  # a full Newton step polishes quadratically
        if chord is not None and not fresh:
            u, r, res, refactor, polish_steps, diverged = _chord_run(chord, u, r, res, refactor, polish_steps, record,
                                                                     (tol, max_iter, polish, floor is not None),
                                                                     spend)  # fmt: skip
            if diverged:
                break
            continue
        du = -step(u, r, fresh)
        record.iterations += 1
        trial = u + du  # the full step's point: the next iterate unless the step is cut
        r_new = residual(trial)
        res_new, full_step = scaled_and_step(r_new, du)
        if not (polishing or fresh or (isfinite(res_new) and res_new < res)):
            # a kept factorisation that no longer fits: rebuild it rather than backtrack on its step
            refactor = True
            record.steps.append(0.0)  # the step is not taken
            record.residuals.append(res)
            if spend is not None:
                spend()
            continue
        if polishing:  # taken whole: at the round-off floor the residual may rise a little
            record.polished = True
            polish_steps += 1
            record.steps.append(full_step)
            if isfinite(res_new) and res_new <= tol:
                u, r, res = trial, r_new, res_new
            record.residuals.append(res)
            if spend is not None:
                spend()
            continue
        alpha = 1.0
        if not (isfinite(res_new) and res_new < res):  # backtrack on the residual alone
            for _ in range(MAX_BACKTRACKS):
                alpha *= 0.5
                r_try = residual(u + alpha * du)
                res_try = scaled(r_try)
                if isfinite(res_try) and res_try < res:
                    r_new, res_new = r_try, res_try
                    break
            else:
                alpha = 1.0  # no decrease found: keep the full step and let the count decide
        refactor = not reuse or not res_new <= REFACTOR_RATIO * res
        record.steps.append(alpha * full_step)  # alpha a power of two: exactly the largest |alpha du| scaled
        u, r, res = trial if alpha == 1.0 else u + alpha * du, r_new, res_new
        record.residuals.append(res)
        if spend is not None:
            spend()
        if not (isfinite(res) and res <= DIVERGED_RATIO * record.residuals[0]):
            record.abandoned = adapt_after is not None  # diverged: a shorter continuation step may not
            break
    record.converged = bool(res <= tol or record.at_floor)
    record.wall_s += time.perf_counter() - start
    return u


def _chord_run(chord, u, r, res, refactor, polish_steps, record: StageRecord, tests: tuple, spend):
    """One run of compiled chord steps (:func:`newton_solve`'s ``chord``), its norms and counts added to
    ``record`` and each step spent; returns (u, r, res, refactor, polish_steps, diverged)."""
    tol, max_iter, polish, watch_floor = tests
    # a solve takes at most max_iter steps above tol and CHORD_POLISH_STEPS below: room for every norm
    size = len(record.residuals) + max_iter + CHORD_POLISH_STEPS + 2
    residuals, steps = np.empty(size), np.empty(size)
    n_res, n_steps = len(record.residuals), len(record.steps)
    residuals[:n_res], steps[:n_steps] = record.residuals, record.steps
    limits = chord_tests(tol, max_iter, polish, watch_floor)
    before = record.iterations
    started = time.perf_counter()
    (u, r, res, refactor, polish_steps, record.iterations, n_res_after, n_steps_after, polished, evaluations,
     _, outcome) = chord((u, r, res, refactor, polish_steps, record.iterations), (residuals, n_res, steps, n_steps),
                         limits)  # fmt: skip
    record.step_s += time.perf_counter() - started
    record.residual_evaluations += evaluations
    record.residuals.extend(residuals[n_res:n_res_after].tolist())
    record.steps.extend(steps[n_steps:n_steps_after].tolist())
    record.polished = record.polished or polished
    if spend is not None:
        for _ in range(record.iterations - before):
            spend()
    return u, r, res, refactor, polish_steps, outcome != 0


def chord_tests(tol: float, max_iter: int, polish: bool, watch_floor: bool) -> tuple:
    """The tests of :func:`statetime.fem.chord.chord_steps` (its ``tests``): the solve's ``tol``, ``max_iter``,
    ``polish`` and whether a floor is watched, then this module's ratios and polish limits."""
    return (tol, max_iter, polish, watch_floor, REFACTOR_RATIO, DIVERGED_RATIO, STALL_RATIO, CHORD_POLISH_STEPS,
            CHORD_POLISH_SKIP, POLISH_SKIP)  # fmt: skip


@numba.njit(cache=True, nogil=True)
def scaled_max(x, scale) -> float:  # pragma: no cover
    """max_i |x_i scale_i| (0 for none), NaN if any entry is NaN: ``np.max(np.abs(x * scale),
    initial=0.0)`` in one pass (a march window's Newton takes two per iteration, on a few thousand
    values, where NumPy's three calls and two temporaries cost more than the arithmetic)."""
    best = 0.0
    for i in range(x.shape[0]):
        v = abs(x[i] * scale[i])
        if v > best:
            best = v
        elif v != v:
            return v
    return best


def _timed(function, record: StageRecord, name: str, count: str | None = None):
    """``function`` that adds its wall time to ``record.<name>`` (and 1 to ``record.<count>``)."""

    def wrapped(*args):
        if count is not None:
            setattr(record, count, getattr(record, count) + 1)
        start = time.perf_counter()
        try:
            return function(*args)
        finally:
            setattr(record, name, getattr(record, name) + time.perf_counter() - start)

    return wrapped
