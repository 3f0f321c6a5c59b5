"""Time-marching references for the state-time solver.

Each module fills in the solver interface of :mod:`statetime.solvers` (its numbered
contract) and has one line in its registry: ``scipy_ref.ScipySolver`` (tight-tolerance
SciPy of the despun equations, the gates' reference) and ``exudyn_ref.ExudynSolver`` (the
really spinning body in Exudyn). This package imports the scenario model and the shared
physics from ``statetime``, never the state-time solver (``statetime.fem``).
"""
