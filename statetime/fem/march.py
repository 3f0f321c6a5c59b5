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

from statetime.errors import ConvergenceError, SolverError
from statetime.fem.chord import CompiledWindow, node_times_match, renews
from statetime.fem.linear import BlockSweepSolver
from statetime.fem.newton import StageRecord, chord_tests, newton_solve
from statetime.fem.system import DiscreteSystem, single_threaded

# Two windows' node times (s after each window's start) count as the same to this relative
# difference: the meshes' node times are sums of element lengths, equal up to rounding.
TAU_MATCH = 1e-9
# A window's Jacobian (element kernel, block split, factorisation), counted in the Newton iterations
# (sweep and residual) it costs: measured 3.6 for cG(3) 90, 5 for dG(3) 45 on the 15 s flight.
JACOBIAN_COST = 4.0
# The most windows one compiled run solves before it returns (:class:`WindowRuns`): the budget is spent, and
# can stop the march, between runs.
MAX_RUN_WINDOWS = 64


def march(problem, *, tol: float, max_iter: int, threads: int | None = None, info: dict | None = None,
          budget=None, compiled: bool = True, runs: bool = True) -> NDArray:  # fmt: skip
    """Solve R = 0 window by window (one inter-pulse interval each); returns the unknowns
    (n_s N,). ``info`` receives the windows' Newton iterations; ``budget`` counts every
    window's Newton iterations. Raises ConvergenceError naming the window that fails.
    ``compiled``: where the formulation gives compiled windows (:meth:`Formulation.window_kernel`) and a window
    is assembled on one thread, the windows on a kept Jacobian run in compiled code, many per call
    (:func:`statetime.fem.chord.window_run`), and the other windows' chord steps too where it gives a compiled
    element kernel (:mod:`statetime.fem.chord`): the same steps; False: every window and step from Python.
    ``runs`` False (with ``compiled``): each window's chord steps compiled, the windows from Python."""
    mesh = problem.mesh
    k = mesh.stride
    model = problem.aero(1.0)
    nodal = np.zeros((mesh.n_nodes, mesh.node_size))
    nodal[0] = problem.prescribed_node()
    starts = np.array([*mesh.interval_first_element.tolist(), mesh.n_elements], dtype=np.int64)
    n_windows = len(starts) - 1
    form = problem.formulation
    state = form.march_start(problem)
    scaling = form.scales(problem)
    linear = BlockSweepSolver(keep=True)
    window_runs = WindowRuns.of(problem, model, starts, scaling, nodal, linear) if compiled and runs else None
    iterations, worst, compiled_windows, run_windows = [], 0.0, 0, 0
    aged = True  # the kept Jacobian (none yet) must be rebuilt by the next window
    cycle = [0, 0]  # windows and their Newton iterations since the kept Jacobian was built
    previous = None  # the last window's (tau, deviation of its solution from its closed form)

    def spend_for(j):
        if budget is None:
            return None
        t_window = float(mesh.boundaries[starts[j]])
        return lambda: budget.spend(t=t_window, where=f"marching window {j + 1} of {n_windows}")

    j = 0
    while j < n_windows:
        lo, hi = int(starts[j]), int(starts[j + 1])
        if window_runs is not None and not aged and previous is not None and single_threaded(threads, hi - lo):
            done, cycle, aged, previous, finals = window_runs.run(j, state, previous, cycle, tol, max_iter)
            iterations.extend(done)
            worst = max([worst, *finals])
            for i, count in enumerate(done if budget is not None else ()):  # each step spent, window by window
                spend = spend_for(j + i)
                for _ in range(count):
                    spend()
            j += len(done)
            compiled_windows += len(done)
            run_windows += len(done)
            if len(done) == MAX_RUN_WINDOWS or j == n_windows:
                continue  # the next run; else window j is Python's
            lo, hi = int(starts[j]), int(starts[j + 1])
        window = DiscreteSystem(problem, model, nodal, slice(lo, hi), scaling=scaling, threads=threads)
        tau = mesh.node_times[window.nodes] - mesh.node_times[lo * k]
        closed_form = form.window_guess(problem, state, tau).ravel()
        window.set(predictor(closed_form, tau, previous))
        # the kept Jacobian is the last window's: it fits this one only on the same node times
        keep_jacobian = not aged and same_node_times(tau, previous[0])
        record = StageRecord(scale=1.0)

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
                         reuse=True, polish=True, spend=spend_for(j), floor=floor,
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
        state = form.window_end(window, j if j < n_windows - 1 else None)
        j += 1
    linear.release()
    if info is not None:
        counts = np.bincount(iterations)
        info["sweep"] = {"windows": len(iterations), "newton_iterations_total": int(sum(iterations)),
                         "iterations_histogram": {int(i): int(c) for i, c in enumerate(counts) if c},
                         "jacobians": linear.factorizations, "max_final_residual": worst,
                         "compiled_windows": compiled_windows, "run_windows": run_windows}  # fmt: skip
    return nodal[1:].ravel()


class WindowRuns:
    """Runs of march windows in compiled code (:func:`statetime.fem.chord.window_run`) for :func:`march`, on
    the Jacobian that ``linear`` keeps, with the formulation's :data:`statetime.fem.formulation.WindowKernel`;
    :meth:`of` returns None where it gives none."""

    def __init__(self, kernel, problem, starts: NDArray, scaling, nodal: NDArray, linear) -> None:
        mesh = problem.mesh
        self.kernel, self.nodal, self.linear = kernel, nodal, linear
        self.mesh = (starts, mesh.node_times, np.ascontiguousarray(mesh.element_nodes, dtype=np.int64),
                     int(mesh.stride), int(mesh.shared_rows), kernel.covered, *scaling)  # fmt: skip

    @classmethod
    def of(cls, problem, model, starts: NDArray, scaling, nodal: NDArray, linear) -> WindowRuns | None:
        kernel = problem.formulation.window_kernel(problem, model, starts)
        return None if kernel is None else cls(kernel, problem, starts, scaling, nodal, linear)

    def run(self, j: int, state: NDArray, previous: tuple[NDArray, NDArray], cycle: list[int], tol: float,
            max_iter: int):  # fmt: skip
        """The windows from window ``j`` that run here: the march ``state`` at its start (updated in place to
        the next Python window's), the last window's ``previous`` (tau, deviation) and the kept Jacobian's
        ``cycle`` (windows, iterations). Returns (each window's iterations, the new cycle, whether it aged the
        Jacobian, the last window's (tau, deviation), each window's final scaled residual)."""
        tau, deviation = (np.array(a, dtype=float) for a in previous)
        tests = (*chord_tests(tol, max_iter, True, True), j, MAX_RUN_WINDOWS, JACOBIAN_COST, TAU_MATCH, *cycle)
        iterations, finals = np.empty(MAX_RUN_WINDOWS, dtype=np.int64), np.empty(MAX_RUN_WINDOWS)
        chunks, kept = self.linear.kept_sweep()
        try:
            done, windows, total, aged, _, sweeps = self.kernel.run(self.kernel.data, self.mesh, self.nodal, chunks,
                                                                     kept, (state, deviation, tau), tests,
                                                                     (iterations, finals))  # fmt: skip
        except ZeroDivisionError:
            raise SolverError("block sweep: a diagonal block of the Jacobian is singular; try linear_solver = "
                              "'direct'") from None  # fmt: skip
        self.linear.solves += sweeps
        return iterations[:done].tolist(), [windows, total], bool(aged), (tau, deviation), finals[:done].tolist()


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
    per window. The rule is :func:`statetime.fem.chord.renews`, which the compiled runs take too."""
    return bool(renews(iterations, windows, total, JACOBIAN_COST))


def same_node_times(tau: NDArray, tau_before: NDArray) -> bool:
    """Whether two windows' node times (s after each window's start, increasing) are the same to
    :data:`TAU_MATCH` relative (:func:`statetime.fem.chord.node_times_match`, the compiled runs' test)."""
    return tau_before.shape == tau.shape and bool(node_times_match(tau, tau_before, TAU_MATCH))
