"""The rigid body's own a-posteriori checks of a state-time solution (:meth:`RigidBody.resolution`, read by
:func:`statetime.results.checks.assess`): the mesh must carry the rotation (the accumulated phase error the
formulation's ``phase_error`` predicts for it, at most MAX_PHASE_ERROR), the Galerkin attitude must stay a
rotation (its orthogonality defect at most MAX_ORTH_DEFECT), and the mesh's indicators are warned of."""

from __future__ import annotations

import numpy as np

from statetime.models.base import NEGLIGIBLE_RATE, NEGLIGIBLE_SPEED, WARN_JUMP
from statetime.models.rigid_body.analytic import closed_form, transverse_rate
from statetime.sampling import element_boundaries, with_pulse_sides

# Orthogonality defect |C^T C - I|: the bundled flights stay below 1e-8 (tumbling-brick, h = 0.1 s),
# the paper's own test functions reach 3.7e-3 on the coarsest level of the order study (the defect
# is a result to report: docs/formulation.md, section 5). 1e-2, a 1 % distortion, is no rotation any
# more (an unresolved coarse mesh reaches 2.4e4).
MAX_ORTH_DEFECT = 1e-2
# Per element a formulation advances a rotation of z = Omega h rad with an error of
# error_constants[k] z^error_power(k) (its Pade approximant of exp: statetime.fem.cg.PADE_ERROR,
# statetime.fem.dg.DG_PADE_ERROR). Summed over the elements this estimates the accumulated phase
# error (cG) or loss of amplitude (dG): cG(2) on type200-3s 0.085 rad on its mesh (rates within 4 %),
# 1.35 rad at 96 elements per interval (60 % off), 22 rad at 48 (100 %); above this bound the rates,
# and with them the attitude, are not resolved.
MAX_PHASE_ERROR = 1.0  # rad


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


def rotation_unresolved(scenario, omega: np.ndarray, mesh: dict, form) -> str | None:
    """Why a mesh (``order``, ``formulation``, ``elements``, ``element_length`` s, and for an adapted
    mesh ``phase_length`` s: :func:`statetime.fem.solver.phase_length`) of the formulation ``form`` (its
    capabilities ``phase_error``, ``error_power``, ``error_kind``) cannot carry the rotation of the rates
    ``omega`` (n, 3), rad/s: its accumulated phase error above MAX_PHASE_ERROR, with the elements per
    interval that would; None if it can."""
    order = mesh["order"]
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


def predicted_unresolved(scenario, form) -> str | None:
    """:func:`rotation_unresolved` before any solve (``statetime check``): the rates of the unforced
    closed form (pulses, no aerodynamics; :mod:`statetime.models.rigid_body.analytic`) on the scenario's
    own mesh of ``form``, which is what the state-time run's check will judge to within its aerodynamic
    torques."""
    boundaries = element_boundaries(scenario)
    t, side = with_pulse_sides(boundaries, np.asarray(scenario.pulses.times, dtype=float))
    omega = closed_form(scenario, t, side).omega
    st = scenario.statetime
    mesh = {"order": st.order, "formulation": st.formulation, "elements": len(boundaries) - 1,
            "element_length": float(np.max(np.diff(boundaries)))}  # fmt: skip
    return rotation_unresolved(scenario, omega, mesh, form)


def resolution(scenario, trajectory, mesh: dict, form) -> tuple[str | None, list[str]]:
    """Why a state-time ``mesh`` of ``form`` does not resolve the rigid body's ``trajectory`` (the rotation,
    :func:`rotation_unresolved`; the Galerkin attitude drifted from a rotation, an orthogonality defect
    above MAX_ORTH_DEFECT), or None, and the warnings of its indicators (``velocity_jump``, ``rate_jump``
    above WARN_JUMP of the largest speed and rate: cG the jump between the recovered and the interpolated
    nodal velocities and rates, dG between an element's start value and its upwind value)."""
    problem = rotation_unresolved(scenario, trajectory.omega, mesh, form)
    if problem:
        return problem, []
    defect = float(np.max(trajectory.orth_defect))
    if defect > MAX_ORTH_DEFECT:
        return (f"the attitude is not a rotation: orthogonality defect {defect:.3g} > {MAX_ORTH_DEFECT:g}; use more "
                "elements per interval or a higher order"), []  # fmt: skip
    warnings = []
    for key, values, unit, floor in (("velocity_jump", trajectory.speed, "m/s", NEGLIGIBLE_SPEED),
                                     ("rate_jump", np.linalg.norm(trajectory.omega, axis=1), "rad/s",
                                      NEGLIGIBLE_RATE)):  # fmt: skip
        jump, scale = mesh.get(key, 0.0), float(np.max(values, initial=0.0))
        if scale > floor and jump > WARN_JUMP * scale:
            warnings.append(f"the mesh looks coarse: {form.indicator}{key.split('_')[0]}s "
                            f"differ by {jump:.3g} {unit} ({jump / scale:.1%} of the largest)")  # fmt: skip
    return None, warnings
