"""The same discrete equations marched: ``[statetime] strategy = "sweep"``.

The state-time system is causal (element e's equations involve only element e and the
nodes of element e - 1, :mod:`statetime.fem.blocks`), so R = 0 can be solved window by
window in time order: the unknowns of a window of elements from its own equations, the
earlier nodes fixed. That is the same discrete solution as the whole-flight Newton (to the
Newton tolerance; both polish to round-off), and the serial optimum of this
discretisation: the baseline that a parallel whole-flight solve has to beat.

A window is one inter-pulse interval (at most ``CHUNK_ELEMENTS`` elements per block
sweep): solving element by element would pay Python's per-call overhead 135,360 times at
the paper's size, while a window's Newton steps are one block sweep each. Each window
starts from the closed-form motion (gravity and pulses, no aerodynamics) from the state
where the previous window ended, plus the previous window's aerodynamic deviation from its
own closed form when the two windows have the same node times (:func:`predictor`); no
continuation is needed from so close. Its Newton is modified Newton (chord steps on a kept
factorisation), and the factorisation is kept from window to window: consecutive windows of
the same node times have nearly the same Jacobian (the loads and the despun attitude change
little over one pulse interval), so a window's steps only sweep again. A window builds a fresh
Jacobian when the kept one's steps stop contracting (:data:`statetime.fem.newton.REFACTOR_RATIO`)
or when the last window cost more on it than the average window since it was built
(:func:`renew`). The chord steps contract by 1e-3 .. 2e-2, so a window takes about four sweeps
(two steps, two polishing) instead of two and a Jacobian, which costs about four: on the 15 s
flight the march builds 23 Jacobians for 376 windows (cG(3) 90), 51 (dG(3) 45). The polish
reaches the unknowns' rounding (:data:`statetime.fem.newton.CHORD_POLISH_SKIP`), so the march
and the whole-flight Newton stay round-off apart. A window is a
:class:`statetime.fem.system.DiscreteSystem`, the same object the whole-flight Newton and the
MPI slabs solve.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime.errors import ConvergenceError
from statetime.fem.chord import CompiledWindow
from statetime.fem.linear import BlockSweepSolver
from statetime.fem.newton import StageRecord, newton_solve
from statetime.fem.system import DiscreteSystem

# Two windows' node times (s after each window's start) count as the same to this relative
# difference: the meshes' node times are sums of element lengths, equal up to rounding.
TAU_MATCH = 1e-9
# A window's Jacobian (element kernel, block split, factorisation), counted in the Newton iterations
# (sweep and residual) it costs: measured 3.6 for cG(3) 90, 5 for dG(3) 45 on the 15 s flight.
JACOBIAN_COST = 4.0


def march(problem, *, tol: float, max_iter: int, threads: int | None = None, info: dict | None = None,
          budget=None, compiled: bool = True) -> NDArray:  # fmt: skip
    """Solve R = 0 window by window (one inter-pulse interval each); returns the unknowns
    (n_s N,). ``info`` receives the windows' Newton iterations; ``budget`` counts every
    window's Newton iterations. Raises ConvergenceError naming the window that fails.
    ``compiled``: a window's residual and chord steps in compiled code where its formulation gives a
    compiled element kernel and it is assembled on one thread (:mod:`statetime.fem.chord`: the same
    steps); False: every step through the Python path."""
    mesh = problem.mesh
    k = mesh.stride
    model = problem.aero(1.0)
    nodal = np.zeros((mesh.n_nodes, mesh.node_size))
    nodal[0] = problem.prescribed_node()
    starts = [*mesh.interval_first_element.tolist(), mesh.n_elements]
    form = problem.formulation
    state = form.march_start(problem)
    scaling = form.scales(problem)
    linear = BlockSweepSolver(keep=True)
    iterations, worst, compiled_windows = [], 0.0, 0
    aged = True  # the kept Jacobian (none yet) must be rebuilt by the next window
    cycle = [0, 0]  # windows and their Newton iterations since the kept Jacobian was built
    previous = None  # the last window's (tau, deviation of its solution from its closed form)
    for j in range(len(starts) - 1):
        lo, hi = starts[j], starts[j + 1]
        window = DiscreteSystem(problem, model, nodal, slice(lo, hi), scaling=scaling, threads=threads)
        tau = mesh.node_times[window.nodes] - mesh.node_times[lo * k]
        closed_form = form.window_guess(problem, state, tau).ravel()
        window.set(predictor(closed_form, tau, previous))
        # the kept Jacobian is the last window's: it fits this one only on the same node times
        keep_jacobian = not aged and same_node_times(tau, previous[0])
        record = StageRecord(scale=1.0)
        spend = None
        if budget is not None:
            t_window = float(mesh.boundaries[lo])

            def spend(j=j, t_window=t_window):
                budget.spend(t=t_window, where=f"marching window {j + 1} of {len(starts) - 1}")

        def step(u, rhs, refactor, window=window):
            return linear.step(window, u, rhs, refactor=refactor)

        fast = CompiledWindow.of(window) if compiled and window.threads == 1 else None
        residual, chord = window.residual, None
        if fast is not None:
            residual, chord = fast.residual, fast.chord(linear, window.row_scale, window.col_scale)
            compiled_windows += 1

        start = window.get()

        def floor(window=window, start=start):  # asked for only if the window's Newton stagnates
            now = window.get()
            estimate = window.roundoff_floor(start)
            window.set(now)
            return estimate

        built = linear.factorizations
        u = newton_solve(residual, step, start, row_scale=window.row_scale,
                         col_scale=window.col_scale, tol=tol, max_iter=max_iter, record=record,
                         reuse=True, polish=True, spend=spend, floor=floor,
                         refactor_first=not keep_jacobian, chord=chord)  # fmt: skip
        if linear.factorizations > built:  # a Jacobian built in this window: a new cycle
            cycle = [0, 0]
        cycle = [cycle[0] + 1, cycle[1] + record.iterations]
        aged = renew(record.iterations, *cycle)
        window.set(u)
        previous = (tau, u - closed_form)
        iterations.append(record.iterations)
        worst = max(worst, record.residuals[-1])
        if not record.converged:
            t0, t1 = mesh.boundaries[lo], mesh.boundaries[hi]
            raise ConvergenceError(
                f"the sweep did not converge on window {j} ([{t0:g}, {t1:g}] s): scaled residual "
                f"{record.residuals[-1]:.3g} > newton_tol {tol:g} after {record.iterations} iterations. "
                "Try more elements per interval or a larger max_newton."
            )
        state = form.window_end(window, j if j < len(starts) - 2 else None)
    linear.release()
    if info is not None:
        counts = np.bincount(iterations)
        info["sweep"] = {"windows": len(iterations), "newton_iterations_total": int(sum(iterations)),
                         "iterations_histogram": {int(i): int(c) for i, c in enumerate(counts) if c},
                         "jacobians": linear.factorizations, "max_final_residual": worst,
                         "compiled_windows": compiled_windows}  # fmt: skip
    return nodal[1:].ravel()


def predictor(closed_form: NDArray, tau: NDArray, previous: tuple[NDArray, NDArray] | None) -> NDArray:
    """A window's initial guess: its closed-form motion ``closed_form`` (n_s s (hi - lo),) at the
    node times ``tau`` (s after the window's start), plus the previous window's deviation from its
    own closed form (``previous`` = (its tau, its deviation)) where the two windows have the same
    node times. The aerodynamic loads change little over one pulse interval, so the deviation that
    they caused in the last window is most of this one's; anywhere else (the first window, one of
    another length) the closed form alone."""
    if previous is None or not same_node_times(tau, previous[0]):
        return closed_form
    return closed_form + previous[1]


def renew(iterations: int, windows: int, total: int) -> bool:
    """Whether the next window should build a fresh Jacobian: when the last window's ``iterations``
    on the kept one cost more than the average window since it was built (``windows`` windows,
    ``total`` iterations, and the Jacobian's :data:`JACOBIAN_COST`). The kept Jacobian ages (its
    chord steps contract less and a window takes more of them), so this is the classic replacement
    rule: renew when the running cost exceeds the cycle's average, which minimises the average cost
    per window."""
    return iterations > (JACOBIAN_COST + total) / windows


def same_node_times(tau: NDArray, tau_before: NDArray) -> bool:
    """Whether two windows' node times (s after each window's start, increasing) are the same to
    :data:`TAU_MATCH` relative."""
    # tau increases from its first node on: its last entry is its largest
    return tau_before.shape == tau.shape and np.max(np.abs(tau_before - tau)) <= TAU_MATCH * tau[-1]
