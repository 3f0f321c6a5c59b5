"""The converged nodal solution of a state-time solve, and its recovered boundary rates."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from statetime.fem.newton import StageRecord
from statetime.fem.problem import Problem
from statetime.fem.recovery import boundary_rates
from statetime.state import C, X


@dataclass(frozen=True)
class StateTimeSolution:
    """Converged nodal solution: ``nodal`` (N + 1, n_s) in the formulation's layout (cG: x, q, C;
    dG: the marching state y)."""

    problem: Problem
    nodal: NDArray
    stages: list[StageRecord]
    linear_stats: dict
    # the elements whose boundary rates are recovered (a time slab's under MPI: each rank samples
    # its own rows); None: every element
    elements: slice | None = None

    @functools.cached_property
    def recovered(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """cG: the recovered one-sided rates at element boundaries (one residual pass over every
        element of ``elements``, shared by sampling and the error indicator): v_start, w_start,
        v_end, w_end (NaN outside ``elements``)."""
        return boundary_rates(self.problem, self.nodal, elements=self.elements)

    def boundary_states(self):
        """Element-boundary states: x (n_e+1, 3), C (n_e+1, 3, 3), and v, omega as (pre, post)
        pairs of shape (n_e+1, 3) each, as the formulation reads them."""
        return self.problem.formulation.boundary_states(self)

    def cg_boundary_states(self):
        """:meth:`boundary_states` of a cG solution: the nodes and the recovered rates."""
        mesh = self.problem.mesh
        bnodes = np.arange(0, mesh.n_nodes, mesh.order)
        v_start, w_start, v_end, w_end = self.recovered
        v_pre = np.vstack((self.problem.v0[None], v_end))
        w_pre = np.vstack((self.problem.w0[None], w_end))
        v_post = np.vstack((self.problem.v0[None], v_start[1:], v_end[-1:]))
        w_post = np.vstack((self.problem.w0[None], w_start[1:], w_end[-1:]))
        return self.nodal[bnodes, X], self.nodal[bnodes, C].reshape(-1, 3, 3), (v_pre, v_post), (w_pre, w_post)
