"""A plugin solver and a plugin aerodynamic model, as a user's own distribution would add them:
registered through its entry points (statetime_radau-0.1.dist-info/entry_points.txt), never by
editing statetime. The solver is SciPy's implicit Radau IIA on the same despun equations; the
model is the paper's quadratic law with 10 % more drag."""

from __future__ import annotations

from statetime.models.rigid_body.aero import CoefficientLaw
from statetime.reference.scipy_ref import ScipySolver
from statetime.solvers import Run


class RadauSolver(ScipySolver):
    """SciPy Radau IIA (implicit, order 5) of the despun equations."""

    name = "radau"
    label = "SciPy Radau"
    style = {"color": "C3", "lw": 1.0, "ls": ":"}
    gate_reference = False
    options = {"rtol": "reference.scipy_rtol"}

    def settings(self, run: Run) -> dict:
        return {**super().settings(run), "method": "Radau"}

    def _solve(self, run: Run, info: dict):
        from statetime.scenario.load import with_settings

        run = Run(scenario=with_settings(run.scenario, {"reference.scipy_method": "Radau"}), t=run.t, side=run.side,
                  options=run.options, budget=run.budget)  # fmt: skip
        return super()._solve(run, info)


def draggy_law(aero) -> CoefficientLaw:
    """The paper's quadratic law with every drag coefficient 10 % larger."""
    return CoefficientLaw.quadratic(aero.lift, [1.1 * d for d in aero.drag], aero.moment)
