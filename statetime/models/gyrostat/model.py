"""The dual-spin spacecraft (a gyrostat) as a :class:`statetime.models.base.Model`: a rigid platform
carrying a rotor that spins about an axis fixed in the platform, its attitude changed by thruster
firings, torque impulses on the platform at listed times (docs/formulation.md, section 8).

State y = (C, w, phi, s): C = ^N C^B (9, row-major; the platform's axes b_i in N are its columns),
w the platform's angular velocity (B components, rad/s), phi the rotor's angle relative to the platform
(rad) and s = phi' its rate relative to the platform (rad/s). With I the inertia of the whole (platform
and rotor, about the mass centre; principal in B), J the rotor's axial inertia about its unit axis a
(B components) and h = I w + J s a the angular momentum (B components), between pulses

    C' = C [w]x,    h' + w x h = 0,    J (a . w' + s') = g_m,    phi' = s

(g_m: the motor's torque on the rotor, reacting on the platform), solved for the rates with the
platform's inertia less the rotor's axial part, M = I - J a a^T:

    w' = M^-1 (-(w x h) - g_m a),    s' = g_m / J - a . w'.

A thruster impulse dH (B components, N m s) acts on the platform alone: the whole's momentum jumps by
dH and the rotor's axial momentum J (a . w + s) does not (a frictionless bearing carries no axial
torque), so dw = M^-1 dH and ds = -a . dw; C and phi do not jump. The total angular momentum in N,
H = C h, is conserved between pulses and, with a free rotor (g_m = 0), so is the kinetic energy
T = (w . I w) / 2 + J s (a . w) + J s^2 / 2.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.errors import ScenarioError
from statetime.models.base import Field, Model, Parameter, PointLaw, StateLayout

STATE = StateLayout((
    Field("C", 9, "1", "attitude", "^N C^B, row-major: the platform's axes in N as its columns",
          components=tuple(f"C{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))),
    Field("w", 3, "rad/s", "rate", "the platform's angular velocity, B components"),
    Field("phi", 1, "rad", "angle", "the rotor's angle relative to the platform"),
    Field("s", 1, "rad/s", "rate", "the rotor's rate relative to the platform"),
))  # fmt: skip
SIZE = STATE.size
C_, W_, PHI, S = STATE["C"], STATE["w"], STATE["phi"].start, STATE["s"].start
# the law's parameters p: I (3), J, a (3), g_m, M^-1 (9, row-major)
P_I, P_J, P_A, P_G, P_MINV = slice(0, 3), 3, slice(4, 7), 7, slice(8, 17)


@numba.njit(cache=True)
def _skew(v):  # pragma: no cover
    out = np.zeros((3, 3))
    out[0, 1], out[0, 2], out[1, 0] = -v[2], v[1], v[2]
    out[1, 2], out[2, 0], out[2, 1] = -v[0], -v[1], v[0]
    return out


@numba.njit(cache=True)
def gyrostat_law(t, y, p):  # pragma: no cover
    """y' (14,) of the gyrostat (the module docstring) at state y (14,), parameters p (17,)."""
    inertia, jr, a, gm = p[0:3], p[3], p[4:7], p[7]
    minv = p[8:17].reshape(3, 3)
    c, w, s = y[0:9].reshape(3, 3), y[9:12], y[13]
    h = inertia * w + jr * s * a
    out = np.empty(14)
    out[0:9] = (c @ _skew(w)).ravel()
    torque = -np.cross(w, h) - gm * a
    dw = minv @ torque
    out[9:12] = dw
    out[12] = s
    out[13] = gm / jr - (a[0] * dw[0] + a[1] * dw[1] + a[2] * dw[2])
    return out


@numba.njit(cache=True)
def gyrostat_jacobian(t, y, p):  # pragma: no cover
    """df/dy (14, 14) of :func:`gyrostat_law`."""
    inertia, jr, a = p[0:3], p[3], p[4:7]
    minv = p[8:17].reshape(3, 3)
    c, w, s = y[0:9].reshape(3, 3), y[9:12], y[13]
    h = inertia * w + jr * s * a
    out = np.zeros((14, 14))
    skew_w = _skew(w)
    for i in range(3):  # C' = C [w]x: row i of C' is row i of C times [w]x
        for j in range(3):
            for k in range(3):
                out[3 * i + j, 3 * i + k] = skew_w[k, j]
    for m in range(3):  # d[w]x / dw_m
        unit = np.zeros(3)
        unit[m] = 1.0
        dc = c @ _skew(unit)
        for i in range(3):
            for j in range(3):
                out[3 * i + j, 9 + m] = dc[i, j]
    # d(w x h)/dw = [w]x I - [h]x ; d(w x h)/ds = J w x a
    dcross = skew_w @ np.diag(inertia) - _skew(h)
    dw_dw = -(minv @ dcross)
    dw_ds = -(minv @ (jr * np.cross(w, a)))
    out[9:12, 9:12] = dw_dw
    out[9:12, 13] = dw_ds
    out[12, 13] = 1.0
    out[13, 9:12] = -(a @ dw_dw)
    out[13, 13] = -(a[0] * dw_ds[0] + a[1] * dw_ds[1] + a[2] * dw_ds[2])
    return out


@numba.njit(cache=True)
def thruster_increment(y, impulse, p):  # pragma: no cover
    """y+ - y- (14,) of a torque impulse ``impulse`` (3,) on the platform (B components, N m s)."""
    a, minv = p[4:7], p[8:17].reshape(3, 3)
    dw = minv @ impulse
    out = np.zeros(14)
    out[9:12] = dw
    out[13] = -(a[0] * dw[0] + a[1] * dw[1] + a[2] * dw[2])
    return out


@numba.njit(cache=True)
def thruster_increment_jacobian(y, impulse, p):  # pragma: no cover
    """d(y+ - y-)/dy- (14, 14): zero (the jump does not depend on the state)."""
    return np.zeros((14, 14))


def momentum(y: NDArray, p: NDArray) -> NDArray:
    """The total angular momentum in N, H = C (I w + J s a), at states y (n, 14): (n, 3), N m s."""
    inertia, jr, a = p[P_I], p[P_J], p[P_A]
    h = inertia * y[:, W_] + jr * y[:, S, None] * a
    return np.einsum("nij,nj->ni", y[:, C_].reshape(-1, 3, 3), h)


def energy(y: NDArray, p: NDArray) -> NDArray:
    """The kinetic energy T = (w . I w) / 2 + J s (a . w) + J s^2 / 2 (n,), J, at states y (n, 14)."""
    inertia, jr, a = p[P_I], p[P_J], p[P_A]
    w, s = y[:, W_], y[:, S]
    return 0.5 * np.einsum("ni,i,ni->n", w, inertia, w) + jr * s * (w @ a) + 0.5 * jr * s**2


class Gyrostat(Model):
    """A dual-spin spacecraft: a platform and a rotor about the platform's fixed axis ``rotor_axis``,
    torque impulses on the platform at the scenario's pulse times (``[pulses] angular_impulse``, B
    components); no external torque between them."""

    name = "gyrostat"
    title = "dual-spin spacecraft (a gyrostat: platform and rotor)"
    state = STATE
    derived_columns = ("H1", "H2", "H3", "momentum", "energy", "nutation")
    matched_field = "w"  # the platform rates: what a manoeuvre controls and the nutation shows
    parameters = {
        "inertia": Parameter((100.0, 80.0, 60.0), "kg m^2", "principal moments of the whole (platform and rotor) "
                             "about its mass centre, in B"),
        "rotor_inertia": Parameter(2.0, "kg m^2", "the rotor's moment about its axis"),
        "rotor_axis": Parameter((0.0, 0.0, 1.0), "1", "the rotor's axis in B (normalised)"),
        "motor_torque": Parameter(0.0, "N m", "the motor's torque on the rotor (0: a free rotor)"),
        "rates": Parameter((0.0, 0.0, 0.0), "rad/s", "the platform's angular velocity at t = 0, B components"),
        "rotor_rate": Parameter(0.0, "rad/s", "the rotor's rate relative to the platform at t = 0"),
    }  # fmt: skip

    @classmethod
    def validate(cls, scenario) -> None:
        values = dict(scenario.parameters)
        inertia, axis, rotor = np.array(values["inertia"]), np.array(values["rotor_axis"]), values["rotor_inertia"]
        if np.any(inertia <= 0) or 2 * inertia.max() >= inertia.sum():
            raise ScenarioError(scenario.source, "parameters.inertia", "must be positive principal moments that "
                                f"satisfy the triangle inequality, got {list(inertia)}")  # fmt: skip
        if not np.linalg.norm(axis) > 0:
            raise ScenarioError(scenario.source, "parameters.rotor_axis", "must be a non-zero vector")
        axis = axis / np.linalg.norm(axis)
        platform = np.diag(inertia) - rotor * np.outer(axis, axis)
        if not rotor > 0 or np.linalg.eigvalsh(platform).min() <= 0:
            about = float(axis @ np.diag(inertia) @ axis)
            raise ScenarioError(scenario.source, "parameters.rotor_inertia", "must be > 0 and less than the whole's "
                                f"moment about the rotor's axis ({about:g} kg m^2)")  # fmt: skip
        if any(any(g) for g in scenario.pulses.linear_impulse):
            raise ScenarioError(scenario.source, "pulses.linear_impulse", "a gyrostat's thrusters give torque "
                                "impulses only: pulses.angular_impulse (B components, N m s)")  # fmt: skip

    def law_parameters(self) -> NDArray:
        """p (17,): I, J, a, g_m, M^-1 (the module docstring)."""
        inertia = np.array(self.parameter("inertia"), dtype=float)
        jr = float(self.parameter("rotor_inertia"))
        axis = np.array(self.parameter("rotor_axis"), dtype=float)
        axis /= np.linalg.norm(axis)
        minv = np.linalg.inv(np.diag(inertia) - jr * np.outer(axis, axis))
        return np.concatenate((inertia, [jr], axis, [float(self.parameter("motor_torque"))], minv.ravel()))

    def initial_state(self) -> NDArray:
        y = np.zeros(SIZE)
        y[C_] = np.eye(3).ravel()
        y[W_] = self.parameter("rates")
        y[S] = self.parameter("rotor_rate")
        return y

    def pulse_times(self) -> NDArray:
        return np.asarray(self.scenario.pulses.times, dtype=float)

    def point_law(self) -> PointLaw:
        _, _, angular = self.scenario.pulses.arrays()
        return PointLaw(f=gyrostat_law, jacobian=gyrostat_jacobian, jump=thruster_increment,
                        jump_jacobian=thruster_increment_jacobian, parameters=self.law_parameters(),
                        impulses=np.asarray(angular, dtype=float).reshape(-1, 3))  # fmt: skip

    def derived(self, t: NDArray, side: NDArray, y: NDArray, records: NDArray | None = None) -> NDArray:
        p = self.law_parameters()
        momentum_n = momentum(y, p)
        size = np.linalg.norm(momentum_n, axis=1)
        axis_n = np.einsum("nij,j->ni", y[:, C_].reshape(-1, 3, 3), p[P_A])
        cosine = np.einsum("ni,ni->n", axis_n, momentum_n) / np.where(size > 0, size, 1.0)
        nutation = np.arccos(np.clip(cosine, -1.0, 1.0))  # the rotor's axis from the momentum, rad
        return np.column_stack((momentum_n, size, energy(y, p), nutation))
