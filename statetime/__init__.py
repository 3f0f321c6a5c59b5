"""statetime: state-time (finite elements in time) simulation of impulse-driven spinning
rigid bodies, with the scenario model, the physics that every solver shares and the solver
interface (:mod:`statetime.solvers`)."""

from statetime.errors import ConvergenceError, RunDataError, ScenarioError, SolverError, StatetimeError
from statetime.scenario import Scenario, load_scenario, scenario_from_dict
from statetime.trajectory import Trajectory

__all__ = [
    "ConvergenceError", "RunDataError", "Scenario", "ScenarioError", "SolverError", "StatetimeError",
    "Trajectory", "load_scenario", "scenario_from_dict", "solve",
]  # fmt: skip


def solve(scenario, solver: str = "statetime", **options) -> Trajectory:
    """Solve ``scenario`` with the registered solver ``solver`` (default the state-time
    method); see :class:`statetime.solvers.Solver` for the options and the result."""
    from statetime.solvers import run_solver

    return run_solver(solver, scenario, **options)
