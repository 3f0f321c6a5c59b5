"""A run's states at any time of its flight: the continuous solution behind :meth:`Trajectory.at`.

Three kinds, by what the solver has (``Trajectory.sol_kind``):

- ``"element polynomials"``: a state-time run. The finite-element solution *is* a piecewise
  polynomial in time; at an element boundary the state is the boundary's (the recovered or
  superconvergent one-sided values), inside an element the element polynomial's, whose error is
  of order k + 1 in the element length (cG: x and C; its velocities are the interpolant's
  derivatives, order k; dG: every field, order k + 1). ``statetime verify`` measures both.
- ``"dense output"``: a time-marching run asked for ``dense_output=True`` (SciPy's per-step
  interpolants, of the method's own dense order: 7 for DOP853).
- ``"interpolated samples"``: any other run, one read from disk among them: cubic interpolation of
  the sampled rows between pulses (x as a Hermite cubic with v its derivative; the other columns
  as not-a-knot cubic splines), accurate to O(dt^4) in the sample spacing dt, so no better than
  the samples are dense.

Rows follow the sample grid's convention (:mod:`statetime.sampling`): at a pulse time ``side``
-1 is the pre-pulse limit and +1 the post-pulse limit; elsewhere ``side`` is 0.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from statetime.results.interpolate import evaluation_rows
from statetime.results.postprocess import trajectory_from_states
from statetime.results.trajectory import Trajectory

ELEMENT_POLYNOMIALS, DENSE_OUTPUT = "element polynomials", "dense output"


@dataclass(frozen=True)
class ContinuousSolution:
    """The states of one run as functions of time, from the solver's own continuous solution.

    Attributes
    ----------
    scenario : the run's resolved scenario (its pulses, duration and aerodynamic model).
    solver : the solver's name.
    evaluate : ``(t (n,), side (n,)) -> y (n, n_y)``, the model's states at the rows (already
        normalised by :func:`evaluation_rows`).
    breaks : ndarray (m,), s - the times between which the solution is one polynomial (element
        boundaries, steps); events are bracketed on them.
    kind : one of the module docstring's kinds.
    expansions : the sliding expansion points of the intervals (P + 1, 4), or None.
    """

    scenario: Any
    solver: str
    evaluate: Callable
    breaks: NDArray
    kind: str
    expansions: NDArray | None = None

    def __call__(self, t, side=1) -> Trajectory:
        """The states at ``t`` (s, a number or an array) as a Trajectory of those rows."""
        t, side = evaluation_rows(t, side, np.asarray(self.scenario.pulses.times, dtype=float),
                                  self.scenario.duration)  # fmt: skip
        return trajectory_from_states(self.scenario, self.solver, t, side, self.evaluate(t, side),
                                      expansions=self.expansions)  # fmt: skip
