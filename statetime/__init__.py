"""statetime: state-time (finite elements in time) simulation of impulse-driven spinning
rigid bodies, with the scenario model, the physics that every solver shares and the solver
interface (:mod:`statetime.solvers`)."""

from __future__ import annotations

import os

from statetime.running.kernels import use_numba_cache_of_this_code

use_numba_cache_of_this_code()  # before any kernel is compiled or loaded

from statetime.errors import ConvergenceError, RunDataError, ScenarioError, SolverError, StatetimeError  # noqa: E402
from statetime.models.rigid_body import events  # noqa: E402
from statetime.results.trajectory import Trajectory  # noqa: E402
from statetime.scenario.load import Scenario, load_scenario, scenario_from_dict  # noqa: E402

__version__ = "0.2.0"  # the one version source (pyproject.toml reads it)

__all__ = [
    "ConvergenceError", "RunDataError", "Scenario", "ScenarioError", "SolverError", "StatetimeError",
    "Trajectory", "__version__", "events", "load_scenario", "scenario_from_dict", "solve", "sweep",
]  # fmt: skip


def solve(scenario: Scenario | str | os.PathLike, solver: str = "statetime", *, throw: bool = False,
          **options) -> Trajectory:  # fmt: skip
    """Solve a scenario with a registered solver, as SciPy's ``solve_ivp`` solves a problem.

    Parameters
    ----------
    scenario : Scenario, or the path of a scenario file, or the name of a bundled one ("type200-3s").
    solver : a registered solver's name (``statetime solvers`` lists them and their options).
    throw : raise ConvergenceError / SolverError instead of returning a failed Trajectory.
    **options : the solver's options (``statetime.solvers.solver_class(name).options``), each
        validated like the scenario key it overrides; and every solver's ``t_eval`` (report these
        times, s, increasing: one row each, as solve_ivp's; at a pulse time the state after the pulse,
        both limits where the time is given twice), ``events`` (functions g(t, y) or names:
        :mod:`statetime.results.events`) and
        ``dense_output`` (keep a time-marching solver's own interpolants for :meth:`Trajectory.at`),
        as :meth:`statetime.solvers.Solver.solve` takes them.

    Returns
    -------
    Trajectory : converged (``ok``), or failed with ``status`` and ``message`` saying why.
    """
    from statetime.solvers import run_solver

    if isinstance(scenario, (str, os.PathLike)):
        scenario = load_scenario(scenario)
    elif not isinstance(scenario, Scenario):
        hint = " (statetime.scenario_from_dict makes one of a parsed document)" if isinstance(scenario, dict) else ""
        raise TypeError(f"statetime.solve takes a Scenario, the path of a scenario file or the name of a bundled "
                        f"one, got {type(scenario).__name__}{hint}")  # fmt: skip
    return run_solver(solver, scenario, throw=throw, **options)


def sweep(scenario: Scenario | str | os.PathLike, grid: dict, **options):
    """Solve ``scenario`` at every combination of ``grid``'s values (``{"statetime.order": [2, 3],
    "craft.mass": [0.05, 0.06]}``) with some solvers; a DataFrame of results and errors, one row per
    point and solver. ``solvers``, ``jobs``, ``executor`` and the solves' ``options``: see
    :func:`statetime.reports.runner.sweep.sweep`."""
    from statetime.reports.runner.sweep import sweep as run_sweep

    return run_sweep(scenario, grid, **options)
