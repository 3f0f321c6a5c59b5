"""A-posteriori checks that every solver's result must pass before it is called converged.

A converged Newton iteration (or a finished integration) is not yet a result: a coarse mesh
can converge to a wrong discrete solution, and a flight can leave the range where its
aerodynamic model holds. The solver template (:meth:`statetime.solvers.Solver.solve`) runs
:func:`assess` on every result; what fails is reported with its own status and a message
that says what to change, never as a result.

- ``failed``: non-finite values in the states.
- ``unresolved``: the mesh cannot carry the motion (the accumulated phase error it predicts
  for the rotation, the formulation's ``phase_error``, above MAX_PHASE_ERROR) or the Galerkin attitude has
  drifted from a rotation (orthogonality defect above MAX_ORTH_DEFECT).
- ``out_of_model``: the flight leaves the aerodynamic model's range (``AeroModel.out_of_range``).

Warnings (not failures): an error indicator above WARN_JUMP of the largest speed (rate): cG the
jump between the recovered and the interpolated nodal velocities and rates, dG the jump between an
element's start value and its upwind value; for a model solved by the generic kernels the same per
field of its state (:func:`coarse_fields`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from statetime.models import Model, model_of
from statetime.models.rigid_body.aero import model_for
from statetime.models.rigid_body.analytic import transverse_rate
from statetime.models.rigid_body.model import out_of_model_message
from statetime.models.rigid_body.state import Y_C, Y_V
from statetime.results.trajectory import Trajectory
from statetime.scenario.model import formulation

UNRESOLVED, OUT_OF_MODEL, FAILED = "unresolved", "out_of_model", "failed"
# Orthogonality defect |C^T C - I|: the bundled flights stay below 1e-8 (tumbling-brick, h = 0.1 s),
# the paper's own test functions reach 3.7e-3 on the coarsest level of the order study (the defect
# is a result to report: docs/formulation.md, section 5). 1e-2, a 1 % distortion, is no rotation any
# more (an unresolved coarse mesh reaches 2.4e4).
MAX_ORTH_DEFECT = 1e-2
# Rates (rad/s) and speeds (m/s) below these are round-off, not motion to resolve or to judge.
NEGLIGIBLE_RATE = 1e-6
NEGLIGIBLE_SPEED = 1e-6
# The interpolant's x' and q' at element ends are O(h^k) accurate, the recovered velocity and
# rates O(h^2k): their jump estimates the interpolant's error. Above this fraction of the largest
# speed (rate), warn.
# Calibrated on the bundled flights: at most 9.2e-3 on their meshes (type200-3s, whose rates are
# within 4 %); type200-3s at 96 elements per interval gives 3.7e-2 with rates 60 % off (the
# indicator underestimates: it is a warning, not an error bound).
WARN_JUMP = 2e-2
# Per element a formulation advances a rotation of z = Omega h rad with an error of
# error_constants[k] z^error_power(k) (its Pade approximant of exp: statetime.fem.cg.PADE_ERROR,
# statetime.fem.dg.DG_PADE_ERROR). Summed over the elements this estimates the accumulated phase
# error (cG) or loss of amplitude (dG): cG(2) on type200-3s 0.085 rad on its mesh (rates within 4 %),
# 1.35 rad at 96 elements per interval (60 % off), 22 rad at 48 (100 %); above this bound the rates,
# and with them the attitude, are not resolved.
MAX_PHASE_ERROR = 1.0  # rad


@dataclass(frozen=True)
class Assessment:
    """``status`` None when the result passes; otherwise the status and the message."""

    status: str | None = None
    message: str = ""
    warnings: tuple[str, ...] = field(default_factory=tuple)


def phase_per_element(scenario, omega: np.ndarray, element_length: float) -> float:
    """Largest rotation per element (rad) that the mesh has to carry: the rotation of D,
    |omega| h, plus the precession of the transverse rates in D, |lambda| h (formulation.md,
    section 4), where there are transverse rates to precess."""
    craft = scenario.craft
    inertia = np.asarray(craft.inertia, dtype=float)
    rate = float(np.max(np.linalg.norm(omega, axis=1), initial=0.0))
    transverse = float(np.max(np.linalg.norm(omega[:, 1:], axis=1), initial=0.0))
    if inertia[1] == inertia[2] and transverse > NEGLIGIBLE_RATE:
        rate += abs(transverse_rate(float(np.max(np.abs(omega[:, 0]), initial=0.0)), inertia, craft.spin_rate))
    return rate * element_length


def rotation_unresolved(scenario, omega: np.ndarray, mesh: dict) -> str | None:
    """Why a mesh (``order``, ``formulation``, ``elements``, ``element_length`` s, and for an adapted
    mesh ``phase_length`` s: :func:`statetime.fem.solver.phase_length`) cannot carry the
    rotation of the rates ``omega`` (n, 3), rad/s: its accumulated phase error above
    MAX_PHASE_ERROR, with the elements per interval that would; None if it can."""
    order, form = mesh["order"], formulation(mesh["formulation"])
    # an adapted mesh's elements differ: its error is that of n_e elements of its phase_length
    phase = phase_per_element(scenario, omega, mesh.get("phase_length", mesh["element_length"]))
    error = form.phase_error(phase, order, mesh["elements"])
    if error <= MAX_PHASE_ERROR:
        return None
    power = form.error_power(order) - 1  # error ~ n_e h^(power + 1) ~ n_e^-power
    factor = int(np.ceil((error / MAX_PHASE_ERROR) ** (1.0 / power))) if power else 10**9
    now = scenario.statetime.elements_per_interval
    return (f"the mesh does not resolve the rotation: {phase:.3g} rad per element, an estimated {error:.3g} rad of "
            f"accumulated {form.error_kind} (order {order}, {form.name}); use at least {factor}x the elements per "
            f"interval (statetime.elements_per_interval = {factor * now} instead of {now}) or a higher "
            "order")  # fmt: skip


def predicted_unresolved(scenario) -> str | None:
    """:func:`rotation_unresolved` before any solve (``statetime check``): the rates of the unforced
    closed form (pulses, no aerodynamics; ``statetime.models.rigid_body.analytic``) on the scenario's own mesh,
    which is what the state-time run's check will judge to within its aerodynamic torques."""
    from statetime.models.rigid_body.analytic import closed_form
    from statetime.sampling import element_boundaries, with_pulse_sides

    if scenario.craft is None:  # a model of its own has no rotation to predict
        return None
    boundaries = element_boundaries(scenario)
    t, side = with_pulse_sides(boundaries, np.asarray(scenario.pulses.times, dtype=float))
    omega = closed_form(scenario, t, side).omega
    st = scenario.statetime
    mesh = {"order": st.order, "formulation": st.formulation, "elements": len(boundaries) - 1,
            "element_length": float(np.max(np.diff(boundaries)))}  # fmt: skip
    return rotation_unresolved(scenario, omega, mesh)


def predicted_out_of_model(scenario) -> str | None:
    """What every solver's check would say at t = 0, before any solve (``statetime check``): the
    initial state outside the model's range of validity, or None."""
    body = model_of(scenario)
    y0 = body.initial_state()
    reason = body.outside(0.0, y0)
    if reason is None:
        return None
    if scenario.craft is None:  # a model of its own says why itself
        return f"the initial state is outside the model's range of validity: {reason}"
    speed, c11 = float(np.linalg.norm(y0[Y_V])), float(y0[Y_C.start])
    return (f"the initial state is outside the aerodynamic model's range (C11 = {c11:.4g}, speed = {speed:.4g} "
            f"m/s; {body.range_words()}): change initial.tilt_deg or initial.dcm, or initial.velocity")  # fmt: skip


def assess(scenario, trajectory, *, mesh: dict | None = None) -> Assessment:
    """Check one solver's sampled result.

    ``mesh`` (state-time solvers) is ``{"order": k, "formulation": its name, "elements": n_e,
    "element_length": max h (s), "velocity_jump": (m/s), "rate_jump": (rad/s)}`` (the error
    indicators); marching references pass None. Every model's states must be finite and inside its
    range of validity (:meth:`statetime.models.Model.outside`); a rigid body's mesh must carry its rotation.
    """
    table = trajectory.table()[:, 2:]
    bad = ~np.all(np.isfinite(table), axis=1)
    if bad.any():
        first = int(np.argmax(bad))
        return Assessment(FAILED, f"non-finite states in {int(bad.sum())} of {len(bad)} rows, first at "
                                  f"t = {trajectory.t[first]:.6g} s: the flight diverged")  # fmt: skip
    warnings = list(coarse_fields(trajectory, mesh))
    if not trajectory.rigid:
        verdict = _outside(scenario, trajectory)
        return verdict if verdict.status else Assessment(warnings=tuple(warnings))
    if mesh is not None:
        form = formulation(mesh["formulation"])
        problem = rotation_unresolved(scenario, trajectory.omega, mesh)
        if problem:
            return Assessment(UNRESOLVED, problem)
        defect = float(np.max(trajectory.orth_defect))
        if defect > MAX_ORTH_DEFECT:
            return Assessment(
                UNRESOLVED,
                f"the attitude is not a rotation: orthogonality defect {defect:.3g} > "
                f"{MAX_ORTH_DEFECT:g}; use more elements per interval or a higher order",
            )
        for key, values, unit, floor in (("velocity_jump", trajectory.speed, "m/s", NEGLIGIBLE_SPEED),
                                         ("rate_jump", np.linalg.norm(trajectory.omega, axis=1), "rad/s",
                                          NEGLIGIBLE_RATE)):  # fmt: skip
            jump, scale = mesh.get(key, 0.0), float(np.max(values, initial=0.0))
            if scale > floor and jump > WARN_JUMP * scale:
                warnings.append(f"the mesh looks coarse: {form.indicator}{key.split('_')[0]}s "
                                f"differ by {jump:.3g} {unit} ({jump / scale:.1%} of the largest)")  # fmt: skip
    model = model_for(scenario)
    outside = model.out_of_range(trajectory.speed, trajectory.dcm[:, 0, 0])
    if outside.any():
        i = int(np.argmax(outside))
        return Assessment(OUT_OF_MODEL, out_of_model_message(trajectory.t[i], trajectory.dcm[i, 0, 0],
                                                             trajectory.speed[i]))  # fmt: skip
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


def _outside(scenario, trajectory) -> Assessment:
    """A model's range of validity on every row, where the model has one (:meth:`Model.outside`)."""
    body = model_of(scenario)
    if type(body).outside is Model.outside:  # valid everywhere: nothing to ask row by row
        return Assessment()
    for t, y in zip(trajectory.t, trajectory.y, strict=True):  # a model's own check of one state at a time
        reason = body.outside(float(t), y)
        if reason is not None:
            return Assessment(OUT_OF_MODEL, reason)
    return Assessment()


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
