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
where the previous window ended; no continuation is needed from so close. Its Newton is
modified Newton: one Jacobian, factored once (the window's blocks are kept, a few MB), then
steps that only sweep again: type200-15s, per window 1 factorisation and 3 sweeps (the last
two polish to round-off: corrections 1e-14, then 1e-15), 7.1 s -> 5.1 s for the flight
against 2 factorisations per window with a full Newton polish.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime.analytic import free_motion
from statetime.errors import ConvergenceError
from statetime.fem import assembly, element
from statetime.fem.linear import BlockSweepSolver
from statetime.fem.newton import StageRecord, newton_solve, scales
from statetime.state import NODE_SIZE, C, Q, X

# Windows smaller than this are assembled on one thread: a pool per Newton step of a
# 360-element window costs more than it saves (type200-15s march with the compiled kernel:
# 7.6 s on one thread, 8.5 s on two; with the NumPy kernel, type200-3s: 3.8 s against 4.5 s).
MIN_THREADED_WINDOW = 2 * assembly.CHUNK_ELEMENTS


class Window:
    """The equations and unknowns of elements lo .. hi - 1, the earlier nodes fixed.

    ``nodal`` (N + 1, 15) is shared and updated in place: the window's unknown nodes are
    lo k + 1 .. hi k (unknown groups lo .. hi - 1, 15 k (hi - lo) values).
    """

    def __init__(self, problem, model, nodal: NDArray, lo: int, hi: int, row_scale: NDArray, col_scale: NDArray,
                 threads: int | None = None) -> None:  # fmt: skip
        self.problem, self.model, self.nodal = problem, model, nodal
        self.lo, self.hi, self.threads = lo, hi, threads
        self.linear = BlockSweepSolver()
        k = problem.mesh.order
        self.nodes = slice(lo * k + 1, hi * k + 1)
        rows = slice(NODE_SIZE * lo * k, NODE_SIZE * hi * k)
        self.row_scale, self.col_scale = row_scale[rows], col_scale[rows]

    def set(self, u: NDArray) -> None:
        self.nodal[self.nodes] = u.reshape(-1, NODE_SIZE)

    def get(self) -> NDArray:
        """A copy of the window's unknowns (a view would move with every trial point)."""
        return self.nodal[self.nodes].ravel().copy()

    def _expansions(self, elements: slice) -> NDArray | None:
        if not self.model.sliding_active:
            return None
        _, _, points = assembly.expansion_points(self.problem, self.model, self.nodal)
        return points[self.problem.mesh.element_interval[elements]]

    def element_residuals(self) -> tuple[int, NDArray]:
        """Residuals of elements lo - 1 .. hi - 1 (element lo - 1's last test row is part of
        the window's first equation): (first element, re (n, k+1, 15))."""
        mesh = self.problem.mesh
        first = max(self.lo - 1, 0)
        elements = slice(first, self.hi)
        ye = self.nodal[mesh.element_nodes[elements]]
        re, _, _ = element.element_terms(self.problem, self.model, ye, mesh.lengths[elements],
                                         self._expansions(elements), jacobian=False)  # fmt: skip
        return first, re

    def residual(self, u: NDArray) -> NDArray:
        """The window's equations (15 k (hi - lo),) at window unknowns ``u``."""
        problem, k = self.problem, self.problem.mesh.order
        self.set(u)
        first, re = self.element_residuals()
        local = np.zeros(((self.hi - first) * k + 1, NODE_SIZE))  # nodes first k .. hi k
        local[: k * (self.hi - first)] += re[:, :k].reshape(-1, NODE_SIZE)
        local[k::k] += re[:, k]
        offset = (self.lo - first) * k
        rows = local[offset : offset + (self.hi - self.lo) * k]  # nodes lo k .. hi k - 1
        if self.lo == 0:
            rows[0, X] -= problem.mass * problem.v0
            rows[0, Q] -= problem.inertia * problem.w0
        pulse_nodes = problem.mesh.pulse_nodes
        inside = (pulse_nodes >= self.lo * k) & (pulse_nodes < self.hi * k)
        for h in np.flatnonzero(inside):
            node = pulse_nodes[h]
            rows[node - self.lo * k, X] -= self.nodal[node, C].reshape(3, 3) @ problem.linear_impulse[h]
            rows[node - self.lo * k, Q] -= problem.angular_impulse[h]
        return rows.ravel()

    def step(self, u: NDArray, rhs: NDArray, refactor: bool) -> NDArray:
        """x with J_window(u) x = rhs: the block sweep over the window's elements. Without
        ``refactor`` the window's last factored Jacobian is swept again (modified Newton: a
        window's blocks are a few MB, and a sweep costs a fifth of building them)."""
        if not refactor and getattr(self.linear, "kept", None) is not None:
            return self.linear.resweep(rhs)
        self.set(u)
        threads = self.threads if self.hi - self.lo >= MIN_THREADED_WINDOW else 1
        return self.linear.sweep_range(self.problem, self.model, self.nodal, rhs, elements=slice(self.lo, self.hi),
                                       threads=threads, keep=True)  # fmt: skip

    def end_state(self) -> tuple[NDArray, ...]:
        """x, v-, q, omega-, C at the window's last node (rates recovered, pre-pulse)."""
        _, re = self.element_residuals()
        k, node = self.problem.mesh.order, self.hi * self.problem.mesh.order
        v = -re[-1, k, X] / self.problem.mass
        w = -re[-1, k, Q] / self.problem.inertia
        nodal = self.nodal[node]
        return nodal[X].copy(), v, nodal[Q].copy(), w, nodal[C].reshape(3, 3).copy()


def march(problem, *, tol: float, max_iter: int, threads: int | None = None, info: dict | None = None,
          budget=None) -> NDArray:  # fmt: skip
    """Solve R = 0 window by window (one inter-pulse interval each); returns the unknowns
    (15 N,). ``info`` receives the windows' Newton iterations; ``budget`` counts every
    window's Newton iterations. Raises ConvergenceError naming the window that fails."""
    mesh = problem.mesh
    k = mesh.order
    model = problem.aero(1.0)
    nodal = np.zeros((mesh.n_nodes, NODE_SIZE))
    nodal[0] = problem.prescribed_node()
    starts = [*mesh.interval_first_element.tolist(), mesh.n_elements]
    state = (problem.x0, problem.v0, np.zeros(3), problem.w0, problem.c0)
    row_scale, col_scale = scales(problem)
    iterations, worst = [], 0.0
    for j in range(len(starts) - 1):
        lo, hi = starts[j], starts[j + 1]
        window = Window(problem, model, nodal, lo, hi, row_scale, col_scale, threads)
        tau = mesh.node_times[window.nodes] - mesh.node_times[lo * k]
        x, v, q, w, dcm = free_motion(tau, *state, problem.gravity, problem.inertia, problem.spin_rate)
        window.set(np.hstack((x, q, dcm.reshape(-1, 9))).ravel())
        record = StageRecord(scale=1.0)
        spend = None
        if budget is not None:
            t_window = float(mesh.boundaries[lo])

            def spend(j=j, t_window=t_window):
                budget.spend(t=t_window, where=f"marching window {j + 1} of {len(starts) - 1}")

        u = newton_solve(window.residual, window.step, window.get(), row_scale=window.row_scale,
                         col_scale=window.col_scale, tol=tol, max_iter=max_iter, record=record,
                         reuse=True, polish=True, spend=spend)  # fmt: skip
        window.linear.release()
        window.set(u)
        iterations.append(record.iterations)
        worst = max(worst, record.residuals[-1])
        if not record.converged:
            t0, t1 = mesh.boundaries[lo], mesh.boundaries[hi]
            raise ConvergenceError(
                f"the sweep did not converge on window {j} ([{t0:g}, {t1:g}] s): scaled residual "
                f"{record.residuals[-1]:.3g} > newton_tol {tol:g} after {record.iterations} iterations. "
                "Try more elements per interval or a larger max_newton."
            )
        x_e, v_e, q_e, w_e, c_e = window.end_state()
        if j < len(problem.linear_impulse):  # the window ends at pulse j: apply its jump
            v_e = v_e + c_e @ problem.linear_impulse[j] / problem.mass
            w_e = w_e + problem.angular_impulse[j] / problem.inertia
        state = (x_e, v_e, q_e, w_e, c_e)
    if info is not None:
        counts = np.bincount(iterations)
        info["sweep"] = {"windows": len(iterations), "newton_iterations_total": int(sum(iterations)),
                         "iterations_histogram": {int(i): int(c) for i, c in enumerate(counts) if c},
                         "max_final_residual": worst}  # fmt: skip
    return nodal[1:].ravel()
