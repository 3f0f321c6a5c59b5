"""The solvers a user can name on the command line, behind one signature:
``solve(scenario, throw=False) -> Trajectory``."""

from __future__ import annotations


def _statetime(scenario, **options):
    from statetime.fem.solver import solve

    return solve(scenario, **options)


def _scipy(scenario, **options):
    from reference.scipy_ref import solve

    return solve(scenario, **options)


def _exudyn(scenario, **options):
    from reference.exudyn_ref import solve

    return solve(scenario, **options)


SOLVERS = {"statetime": _statetime, "exudyn": _exudyn, "scipy": _scipy}
SOLVER_ORDER = ("statetime", "scipy", "exudyn")  # run and report order
REFERENCE = "scipy"  # the gates compare the state-time solution against this one


def run_solver(name: str, scenario, **options):
    """Solve ``scenario`` with the named solver; a failure comes back as a failed Trajectory."""
    return SOLVERS[name](scenario, **options)
