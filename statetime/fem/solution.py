"""The converged nodal solution of a state-time solve."""

from __future__ import annotations

import functools
from dataclasses import dataclass

from numpy.typing import NDArray

from statetime.fem.newton import StageRecord


@dataclass(frozen=True)
class StateTimeSolution:
    """Converged nodal solution: ``nodal`` (N + 1, n_s) in the formulation's layout (cG: x, q, C;
    dG: the marching state y)."""

    problem: object  # the formulation's discretisation record (statetime.fem.problem.problem_for)
    nodal: NDArray
    stages: list[StageRecord]
    linear_stats: dict
    # the elements whose boundary rates are recovered (a time slab's under MPI: each rank samples
    # its own rows); None: every element
    elements: slice | None = None

    @functools.cached_property
    def derived(self):
        """What the formulation derives once from this solution for its reading (cG: the recovered
        boundary rates of ``elements``; :meth:`statetime.fem.formulation.Formulation.derive`)."""
        return self.problem.formulation.derive(self)
