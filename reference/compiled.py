"""The compiled marchers: SciPy's DOP853 and RK45 (Dormand-Prince 5(4)) as compiled loops
(:mod:`statetime.reference.compiled_rk`) in the marching references' one loop
(:mod:`statetime.reference.marching`). The same algorithm as the SciPy reference at the same
tolerance, 50x faster: the strongest time-marching reference a user could write, which every
performance finding is priced against as well as against SciPy."""

from __future__ import annotations

from statetime.models import Model
from statetime.reference.compiled_rk import CompiledStepper
from statetime.reference.marching import ATOL_PER_RTOL, MarchingSolver
from statetime.solvers import Run


class CompiledDOP853Solver(MarchingSolver):
    """DOP853 compiled (SciPy's algorithm, tableau and step control; numba) of the despun equations, or of
    any model's compiled point law."""

    name = "dop853"
    label = "DOP853 (compiled)"
    style = {"color": "C4", "lw": 1.0, "ls": "-."}
    method = "DOP853"
    options = {"rtol": "reference.scipy_rtol"}
    models = None  # the rigid body's own right-hand side, or a model's point law

    @classmethod
    def flown(cls) -> str:
        return "'rigid_body' and any model with a compiled point law"

    @classmethod
    def flies_model(cls, model) -> bool:
        return model.name == "rigid_body" or model.point_law is not Model.point_law

    def stepper(self, run: Run) -> CompiledStepper:
        return CompiledStepper(self.method)

    def settings(self, run: Run) -> dict:
        rtol = run.scenario.reference.scipy_rtol
        return {"method": f"{self.method} (compiled)", "rtol": rtol, "atol": rtol * ATOL_PER_RTOL}


class CompiledRK45Solver(CompiledDOP853Solver):
    """Dormand-Prince 5(4) compiled (SciPy's RK45: tableau, step control, quartic dense output; numba)."""

    name = "dopri5"
    label = "Dormand-Prince 5(4) (compiled)"
    style = {"color": "C8", "lw": 1.0, "ls": (0, (3, 1, 1, 1))}
    method = "RK45"
