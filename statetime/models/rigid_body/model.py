"""The lightcraft's rigid body as a :class:`statetime.models.base.Model`: the despun equations
(:mod:`.dynamics`), the pulses' jumps (:mod:`.pulses`), the aerodynamic laws and their range
(:mod:`.aero`), in the marching state y = (x, v, C, w) of :mod:`.state`."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from statetime.errors import ScenarioError
from statetime.models.base import Model
from statetime.models.frames import orthogonality_defect
from statetime.models.rigid_body import checks
from statetime.models.rigid_body.aero import MAX_SPEED, MIN_TABLE_ROWS, expansion_point, model_for, models
from statetime.models.rigid_body.dynamics import DespunRHS
from statetime.models.rigid_body.events import NAMED as NAMED_EVENTS
from statetime.models.rigid_body.pulses import rate_jump, velocity_jump
from statetime.models.rigid_body.state import MARCHING, Y_C, Y_V, Y_W
from statetime.sampling import interval_index


def out_of_model_message(t: float, c11: float, speed: float) -> str:
    """What to tell the user when the flight leaves the aerodynamic model's range at time ``t`` (s)."""
    where = f"t = {t:.6g} s (C11 = {c11:.4g}, speed = {speed:.4g} m/s"
    return (f"the flight leaves the aerodynamic model's range at {where}; the model holds for near-axial "
            "ascent): shorten the flight or re-centre it with its side and pitching impulses")  # fmt: skip


class RigidBody(Model):
    """A spinning axisymmetric rigid body under gravity, aerodynamic loads and impulsive pulses, in
    the despun frame D (formulation.md, section 2). ``records`` of an interval: the sliding expansion
    point (v (3), C11) of the state that opens it (:func:`.aero.expansion_point`)."""

    name = "rigid_body"
    title = "spinning rigid body (the lightcraft)"
    state = MARCHING
    derived_columns = ("speed", "lift", "drag", "moment", "orth_defect")
    record_size = 4  # the expansion point (v, C11)
    sections = ("craft", "initial", "environment", "aero")
    quantities = ("height", "velocity", "drag", "rates")
    events = NAMED_EVENTS  # apogee, touchdown
    # its own kernels are the registry's formulations (statetime.scenario.model.FORMULATIONS: the despun
    # frame, cG's second-order kinematics, the sliding loads)
    formulations = None

    def __init__(self, scenario) -> None:
        super().__init__(scenario)
        self.aero = model_for(scenario)
        self.mass = float(scenario.craft.mass)
        self.inertia = np.asarray(scenario.craft.inertia, dtype=float)
        self._times, self.linear_impulse, self.angular_impulse = scenario.pulses.arrays()

    @classmethod
    def validate(cls, scenario) -> None:
        """Refuse an ``[aero] table`` too short for the law's cubic spline."""
        rows = scenario.aero.table
        if scenario.aero.model == "table" and len(rows) < MIN_TABLE_ROWS:
            raise ScenarioError(scenario.source, "aero.table", f"needs at least {MIN_TABLE_ROWS} rows (a cubic "
                                f"spline), got {len(rows)}")  # fmt: skip

    @classmethod
    def aero_laws(cls) -> tuple[str, ...]:
        """The coefficient laws its ``[aero] model`` may name: the built-ins, then the installed plugins'."""
        return tuple(models())

    def initial_state(self) -> NDArray:
        init = self.scenario.initial
        return np.concatenate((init.position, init.velocity, np.ravel(init.dcm), init.angular_velocity)).astype(float)

    def rhs(self) -> DespunRHS:
        return DespunRHS(self.scenario, self.aero)

    def pulse_times(self) -> NDArray:
        return np.asarray(self._times, dtype=float)

    def jump(self, y: NDArray, pulses: NDArray) -> NDArray:
        y = np.array(y, dtype=float)
        pulses = np.asarray(pulses, dtype=int)
        y[:, Y_V] += velocity_jump(y[:, Y_C].reshape(-1, 3, 3), self.linear_impulse[pulses], self.mass)
        y[:, Y_W] += rate_jump(self.angular_impulse[pulses], self.inertia)
        return y

    def spin_rate(self) -> float:
        return float(self.scenario.craft.spin_rate)

    def begin_interval(self, rhs, y: NDArray) -> NDArray:
        point = expansion_point(y[Y_V], y[Y_C].reshape(3, 3))
        if self.aero.sliding_active:
            rhs.set_expansion(point[:3], point[3])
        return point

    def outside(self, t: float, y: NDArray) -> str | None:
        if not self.aero.enabled:  # every step of a marcher asks: no law, no range, nothing to compute
            return None
        speed, c11 = math.hypot(y[3], y[4], y[5]), float(y[Y_C.start])
        if self.aero.in_range(speed, c11):
            return None
        return out_of_model_message(t, c11, speed)

    def first_outside(self, t: NDArray, y: NDArray) -> str | None:
        """The first row whose speed or C11 leaves the aerodynamic law's range, at once over the rows."""
        y = np.asarray(y, dtype=float)
        speed, c11 = np.linalg.norm(y[:, Y_V], axis=1), y[:, Y_C.start]
        outside = self.aero.out_of_range(speed, c11)
        if not outside.any():
            return None
        i = int(np.argmax(outside))
        return out_of_model_message(float(t[i]), float(c11[i]), float(speed[i]))

    def initial_outside(self) -> str | None:
        y0 = self.initial_state()
        if self.outside(0.0, y0) is None:
            return None
        speed, c11 = float(np.linalg.norm(y0[Y_V])), float(y0[Y_C.start])
        return (f"the initial state is outside the aerodynamic model's range (C11 = {c11:.4g}, speed = {speed:.4g} "
                f"m/s; {self.range_words()}): change initial.tilt_deg or initial.dcm, or initial.velocity")  # fmt: skip

    def resolution(self, trajectory, mesh: dict, form) -> tuple[str | None, list[str]]:
        """The rotation, the attitude's orthogonality and the mesh's indicators (:func:`.checks.resolution`)."""
        return checks.resolution(self.scenario, trajectory, mesh, form)

    def predicted_resolution(self, form) -> str | None:
        """The rotation of the unforced closed form's rates on the scenario's mesh
        (:func:`.checks.predicted_unresolved`)."""
        return checks.predicted_unresolved(self.scenario, form)

    def range_words(self) -> str:
        """Where the aerodynamic law holds, in words."""
        lo, hi = self.aero.law.valid
        return f"the law holds for C11 in [{lo:g}, {hi:g}] and speeds up to {MAX_SPEED:g} m/s"

    def derived(self, t: NDArray, side: NDArray, y: NDArray, records: NDArray | None = None) -> NDArray:
        v, dcm = y[:, Y_V], y[:, Y_C].reshape(-1, 3, 3)
        expansion = None
        if self.aero.sliding_active:
            idx = interval_index(t, side, self.pulse_times())
            expansion = (records[idx, :3], records[idx, 3])  # each row's own interval
        aero = self.aero.quantities(v, dcm[:, 0, 0], expansion)
        return np.column_stack((np.linalg.norm(v, axis=1), aero, orthogonality_defect(dcm)))
