"""Time-marching references for the state-time solver.

Every solver here meets the same contract:

1. ``solve(scenario, **options) -> Trajectory``; the scenario is positional, options
   keyword-only.
2. It integrates the model of ``shared/design/formulation.md`` between pulses and applies
   the pulse jumps between segments.
3. It reports on :func:`statetime.sampling.sample_grid`, both limits at pulse times.
4. It never returns a failed integration as a result: it returns
   ``Trajectory.failed(...)`` (status "failed", message), or raises with ``throw=True``.

This package imports the scenario model and the shared physics from ``statetime``,
never the state-time solver.
"""

from reference.scipy_ref import solve as solve_scipy

__all__ = ["solve_scipy", "solve_exudyn"]


def solve_exudyn(scenario, **options):
    """Exudyn reference (imported lazily: Exudyn loads system graphics libraries)."""
    from reference.exudyn_ref import solve

    return solve(scenario, **options)
