"""statetime: state-time (finite elements in time) simulation of impulse-driven spinning
rigid bodies, with the scenario model and the physics that every solver shares."""

from statetime.errors import ConvergenceError, RunDataError, ScenarioError, SolverError, StatetimeError
from statetime.scenario import Scenario, load_scenario, scenario_from_dict
from statetime.trajectory import Trajectory

__all__ = [
    "ConvergenceError", "RunDataError", "Scenario", "ScenarioError", "SolverError", "StatetimeError",
    "Trajectory", "load_scenario", "scenario_from_dict", "solve",
]  # fmt: skip


def solve(scenario, **options):
    """Solve ``scenario`` with the state-time method (see :func:`statetime.fem.solver.solve`)."""
    from statetime.fem.solver import solve as _solve

    return _solve(scenario, **options)
