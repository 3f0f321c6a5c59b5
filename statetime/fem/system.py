"""The discrete state-time system over a range of elements: the one object that the
whole-flight Newton, the march's windows and the MPI time slabs all solve.

The system is causal (element e's equations involve only element e and the nodes of element
e - 1: docs/performance.md, section 2), so the equations of elements lo .. hi - 1 with the
earlier nodes held fixed are a system of their own:

- unknowns: the nodes lo k + 1 .. hi k (the unknown groups lo .. hi - 1, 15 k (hi - lo) values);
- equations: the test rows of the nodes lo k .. hi k - 1 (element lo - 1 contributes its last
  test row to the first), with the natural terms at node 0 and the impulse terms at the pulse
  nodes inside;
- Newton's row and column scales of those rows and unknowns;
- the element Jacobians of the range, streamed chunk by chunk to a linear backend
  (:mod:`statetime.fem.linear`), and the sliding coupling's rows.

The whole flight is the range 0 .. n_e. The nodal array is shared and updated in place, so that
a window or a slab reads the fixed nodes before it from the same array it writes its own to.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime.fem import assembly

# A range with fewer elements than this is assembled on one thread: a thread pool per Newton
# step of a window of one pulse interval (360 elements at the paper's size) costs more than it saves.
MIN_THREADED_ELEMENTS = 2 * assembly.CHUNK_ELEMENTS


def reference_rates(problem) -> tuple[float, float]:
    """v_ref (m/s) and w_ref (rad/s): the speeds that gravity and the pulses can reach (Newton's scales)."""
    g_total = np.abs(problem.linear_impulse).sum() / problem.mass
    v_ref = max(np.linalg.norm(problem.v0) + np.linalg.norm(problem.gravity) * problem.duration + g_total, 1.0)
    w_ref = max(np.linalg.norm(problem.w0) + np.abs(problem.angular_impulse / problem.inertia).sum(), 1.0)
    return float(v_ref), float(w_ref)


def single_threaded(threads: int | None, n_elements: int) -> bool:
    """Whether a range of ``n_elements`` elements is assembled on one thread with ``threads`` asked for (a short
    range always is)."""
    return threads == 1 or n_elements < MIN_THREADED_ELEMENTS


class DiscreteSystem:
    """The equations and unknowns of elements ``elements`` (default all) of ``problem`` with
    aerodynamic model ``model`` (at its continuation scale), on the shared nodal array
    ``nodal`` (N + 1, 15). ``scaling``: Newton's global (row, column) scales (15 N,) each, to
    slice instead of recomputing (:func:`statetime.fem.newton.scales`). ``threads``: assembly
    threads (None: $STATETIME_THREADS, else every core; one for a short range)."""

    def __init__(self, problem, model, nodal: NDArray, elements: slice | None = None, *,
                 scaling: tuple[NDArray, NDArray] | None = None, threads: int | None = None) -> None:  # fmt: skip
        mesh = problem.mesh
        self.problem, self.model, self.nodal = problem, model, nodal
        self.elements = elements or slice(0, mesh.n_elements)
        self.lo, self.hi = self.elements.start, self.elements.stop
        self.threads = 1 if single_threaded(threads, self.hi - self.lo) else threads
        k, ns = mesh.stride, mesh.node_size
        self.nodes = slice(self.lo * k + 1, self.hi * k + 1)
        rows = slice(ns * self.lo * k, ns * self.hi * k)
        row_scale, col_scale = scaling if scaling is not None else problem.formulation.scales(problem)
        self.row_scale, self.col_scale = row_scale[rows], col_scale[rows]

    @property
    def whole_flight(self) -> bool:
        return self.lo == 0 and self.hi == self.problem.mesh.n_elements

    # -- unknowns
    def set(self, u: NDArray) -> None:
        """Write unknowns (n_s s (hi - lo),) into the shared nodal array."""
        self.nodal[self.nodes] = np.reshape(u, (-1, self.problem.mesh.node_size))

    def get(self) -> NDArray:
        """A copy of the range's unknowns (a view would move with every trial point)."""
        return self.nodal[self.nodes].ravel().copy()

    # -- equations
    def residual(self, u: NDArray | None = None) -> NDArray:
        """The range's equations (15 k (hi - lo),) at unknowns ``u`` (default: as they are)."""
        if u is not None:
            self.set(u)
        k = self.problem.mesh.stride
        first, rows = assembly.residual_rows(self.problem, self.model, self.nodal, self.elements, threads=self.threads)
        offset = (self.lo - first) * k
        return rows[offset : offset + (self.hi - self.lo) * k].ravel()

    def end_state(self) -> tuple[NDArray, ...]:
        """x, v-, q, omega-, C at the range's last node, pre-pulse (the formulation's reading)."""
        return self.problem.formulation.end_state(self)

    # -- what the linear backends take
    def jacobian_chunks(self, *, then=None, elements: slice | None = None, chunk: int | None = None):
        """The element Jacobians of the range (or of ``elements``) in time order, in chunks
        that keep every assembly thread busy (see :func:`statetime.fem.assembly.element_jacobians`)."""
        elements = elements or self.elements
        if chunk is None:
            workers = assembly.resolve_threads(self.threads)
            chunk = max(1, min(assembly.CHUNK_ELEMENTS, -(-(elements.stop - elements.start) // workers)))
        return assembly.element_jacobians(self.problem, self.model, self.nodal, elements=elements, chunk=chunk,
                                          threads=self.threads, then=then)  # fmt: skip

    def sliding_rows(self):
        """The sliding coupling's rows per interval (:func:`statetime.fem.assembly.sliding_rows`), or None."""
        return self.problem.formulation.sliding_rows(self.problem, self.model, self.nodal)

    def assembled_jacobian(self, workspace: dict | None = None):
        """The whole flight's assembled Jacobian (band storage and the sliding coupling), for the
        backends that factor an assembled matrix."""
        if not self.whole_flight:
            raise ValueError("an assembled Jacobian is built for the whole flight only")
        problem, model, nodal = self.problem, self.model, self.nodal
        return assembly.evaluate_model(problem, model, nodal, workspace=workspace, threads=self.threads)[1]

    def roundoff_floor(self, u: NDArray, seed: int = 0) -> float:
        """The scaled residual's round-off floor near ``u``: how much the residual moves when every
        unknown moves by one rounding (u (1 +- eps)). Newton cannot get below it; it grows as 1/h
        (velocities are differences of positions over h) and with |x|, |q| (measured: 4e-13 at
        h = 1.7e-3 s, 5e-10 at h = 1.7e-6 s on a 0.3 s flight)."""
        rng = np.random.default_rng(seed)
        r0 = self.residual(u)
        jiggled = u * (1.0 + np.finfo(float).eps * rng.choice((-1.0, 1.0), u.shape))
        floor = float(np.max(np.abs((self.residual(jiggled) - r0) * self.row_scale), initial=0.0))
        self.set(u)
        return floor
