"""A-posteriori checks that every solver's result must pass before it is called converged.

A converged Newton iteration (or a finished integration) is not yet a result: a coarse mesh
can converge to a wrong discrete solution, and a flight can leave the range where its
aerodynamic model holds. The solver template (:meth:`statetime.solvers.Solver.solve`) runs
:func:`assess` on every result; what fails is reported with its own status and a message
that says what to change, never as a result.

- ``failed``: non-finite values in the states.
- ``unresolved``: the state-time mesh does not resolve the flight, as its model judges it
  (:meth:`statetime.models.Model.resolution`; the rigid body's, :mod:`statetime.models.rigid_body.checks`:
  the accumulated phase error the formulation's ``phase_error`` predicts for the rotation above
  MAX_PHASE_ERROR, or the Galerkin attitude drifted from a rotation).
- ``out_of_model``: the flight leaves the model's range of validity (:meth:`statetime.models.Model.first_outside`;
  the rigid body's: the aerodynamic law's range).

Warnings (not failures): an error indicator above WARN_JUMP of the largest value of what it measures (the
rigid body's: cG the jump between the recovered and the interpolated nodal velocities and rates, dG the
jump between an element's start value and its upwind value; for a model solved by the generic kernels
the same per field of its state, :func:`coarse_fields`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from statetime.models import model_of
from statetime.models.base import NEGLIGIBLE_RATE, WARN_JUMP
from statetime.results.trajectory import Trajectory
from statetime.scenario.model import formulation

UNRESOLVED, OUT_OF_MODEL, FAILED = "unresolved", "out_of_model", "failed"


@dataclass(frozen=True)
class Assessment:
    """``status`` None when the result passes; otherwise the status and the message."""

    status: str | None = None
    message: str = ""
    warnings: tuple[str, ...] = field(default_factory=tuple)


def predicted_unresolved(scenario) -> str | None:
    """Why the state-time run's mesh will not resolve the flight, said before any solve (``statetime
    check``): the model's own prediction (:meth:`statetime.models.Model.predicted_resolution`), or None."""
    st = scenario.statetime
    return model_of(scenario).predicted_resolution(formulation(st.formulation, scenario.model))


def predicted_out_of_model(scenario) -> str | None:
    """What every solver's check would say at t = 0, before any solve (``statetime check``): the
    initial state outside the model's range of validity (:meth:`statetime.models.Model.initial_outside`),
    or None."""
    return model_of(scenario).initial_outside()


def assess(scenario, trajectory, *, mesh: dict | None = None) -> Assessment:
    """Check one solver's sampled result.

    ``mesh`` (state-time solvers) is the run record's ``{"order": k, "formulation": its name, "elements":
    n_e, "element_length": max h (s)}`` and its error indicators; marching references pass None. Every
    model's states must be finite and inside its range of validity
    (:meth:`statetime.models.Model.first_outside`); a state-time mesh must resolve the flight as the model
    judges it (:meth:`statetime.models.Model.resolution`: a rigid body's mesh must carry its rotation).
    """
    table = trajectory.table()[:, 2:]
    bad = ~np.all(np.isfinite(table), axis=1)
    if bad.any():
        first = int(np.argmax(bad))
        return Assessment(FAILED, f"non-finite states in {int(bad.sum())} of {len(bad)} rows, first at "
                                  f"t = {trajectory.t[first]:.6g} s: the flight diverged")  # fmt: skip
    warnings = list(coarse_fields(trajectory, mesh))
    body = model_of(scenario)
    if mesh is not None:
        problem, more = body.resolution(trajectory, mesh, formulation(mesh["formulation"], scenario.model))
        if problem:
            return Assessment(UNRESOLVED, problem)
        warnings += more
    reason = body.first_outside(trajectory.t, trajectory.y)
    if reason is not None:
        return Assessment(OUT_OF_MODEL, reason)
    return Assessment(warnings=tuple(warnings))


def coarse_fields(trajectory, mesh: dict | None) -> list[str]:
    """The warnings of the generic kernels' indicator (``mesh["field_jumps"]``, field -> its largest
    jump, :func:`statetime.fem.first_order.field_jumps`): a field whose indicator is above WARN_JUMP of
    its largest value (where that is more than round-off)."""
    out = []
    for name, jump in ((mesh or {}).get("field_jumps") or {}).items():
        values = np.abs(trajectory.field(name))
        scale = float(np.max(values, initial=0.0))
        unit = next(f.unit for f in trajectory.layout.fields if f.name == name)
        if scale > NEGLIGIBLE_RATE and jump > WARN_JUMP * scale:
            words = "polynomials' residuals (h |P' - f|) at element ends" if mesh["formulation"] == "cg" else (
                "jumps between an element's start value and its upwind value")  # fmt: skip
            out.append(f"the mesh looks coarse: the element {words} reach {jump:.3g} {unit} in {name} "
                       f"({jump / scale:.1%} of its largest value); use more elements per interval")  # fmt: skip
    return out


def _array_problem(name: str, value, shape: tuple[int, ...]) -> str | None:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return f"its {name} is not an array of numbers ({type(value).__name__})"
    if array.shape != shape:
        return f"its {name} has shape {array.shape}, expected {shape}"
    if not np.all(np.isfinite(array)):
        return f"its {name} holds non-finite values (NaN or inf)"
    return None


def _arrays_problem(owner, rows: int, names: tuple[str, ...]) -> str | None:
    """The first of ``owner``'s arrays ``names`` that is not of its time-first shape for ``rows``
    sample rows (ARRAY_SHAPES) or not finite, said; None if all are."""
    return next((p for name in names if (p := _array_problem(name, getattr(owner, name), (rows, *ARRAY_SHAPES[name])))),
                None)  # fmt: skip


ARRAY_SHAPES = {"t": (), "side": (), "x": (3,), "v": (3,), "omega": (3,), "dcm": (3, 3)}  # per row, a rigid body's


def states_problem(states, rows: int, layout=None) -> str | None:
    """Why what a solver's ``_solve`` returned is no set of states for ``rows`` sample rows of the
    model's state ``layout`` (not :class:`statetime.solvers.States`, an array of the wrong shape, a
    non-finite value), or None. Checked before anything is computed from them."""
    names = ("x", "v", "omega", "dcm")
    if getattr(states, "y", None) is not None and layout is not None:
        return _array_problem("y", states.y, (rows, layout.size))
    if not all(getattr(states, name, None) is not None for name in names):
        return f"{type(states).__name__} instead of States (y, or a rigid body's x, v, omega, dcm)"
    if layout is not None and not all(name in {f.name for f in layout.fields} for name in ("x", "v", "C", "w")):
        return "a rigid body's states (x, v, omega, dcm) for a model of other fields: return States(y=...)"
    return _arrays_problem(states, rows, names)


def result_problem(trajectory, duration: float | None = None, model: str | None = None) -> str | None:
    """Why what a solver's ``solve`` returned cannot be a result, or None: not a Trajectory; or,
    converged, an array whose shape disagrees with its rows (so trajectory.csv would not have its
    columns), a non-finite value, sample times out of order or outside [0, duration]. A failed
    Trajectory is a result (a failure)."""
    if not isinstance(trajectory, Trajectory):
        return f"{type(trajectory).__name__} instead of a Trajectory"
    if not trajectory.ok:
        return None
    if model is not None and trajectory.model != model:
        return f"a run of the model {trajectory.model!r}, not of the scenario's {model!r}"
    rows = int(np.size(trajectory.t))
    if rows == 0:
        return "no sample rows"
    size, derived = trajectory.layout.size, len(trajectory.columns) - 2 - trajectory.layout.size
    problem = (_arrays_problem(trajectory, rows, ("t", "side")) or _array_problem("y", trajectory.y, (rows, size))
               or _array_problem("derived", trajectory.derived, (rows, derived)))  # fmt: skip
    if problem:
        return problem
    t = np.asarray(trajectory.t, dtype=float)
    if np.any(np.diff(t) < 0):
        return "its sample times are not in order"
    if t[0] < 0 or (duration is not None and t[-1] > duration * (1 + 1e-12)):
        return f"its sample times leave [0, {duration}] s"
    return None
