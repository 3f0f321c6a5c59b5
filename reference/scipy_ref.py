"""Tight-tolerance SciPy reference: the despun equations, segment by segment.

Each inter-pulse segment is integrated by SciPy's ``OdeSolver`` of ``scipy_method`` (DOP853 by
default, rtol ``scipy_rtol``), stepped as ``solve_ivp`` steps it, in the marching references' one
loop (:mod:`statetime.reference.marching`): each step spends the run's budget and stops a flight
that leaves the aerodynamic model's range; the pulse jumps are applied between segments; the
sample rows inside a step are read from that step's dense output (memory grows with the samples,
never with the steps).
"""

from __future__ import annotations

from statetime.reference.marching import ATOL_PER_RTOL, METHODS, MarchingSolver, ScipyStepper
from statetime.solvers import Run

__all__ = ["ATOL_PER_RTOL", "METHODS", "ScipySolver"]


class ScipySolver(MarchingSolver):
    """SciPy ``solve_ivp`` (DOP853 at rtol 1e-11 by default) of the despun equations."""

    name = "scipy"
    models = None  # its right-hand side, pulses and range are the scenario's model's
    label = "SciPy"
    style = {"color": "k", "lw": 1.0, "ls": "--"}
    gate_reference = True
    options = {"rtol": "reference.scipy_rtol", "method": "reference.scipy_method"}

    def stepper(self, run: Run) -> ScipyStepper:
        return ScipyStepper(run.scenario.reference.scipy_method)

    def settings(self, run: Run) -> dict:
        ref = run.scenario.reference
        return {"method": ref.scipy_method, "rtol": ref.scipy_rtol, "atol": ref.scipy_rtol * ATOL_PER_RTOL}
