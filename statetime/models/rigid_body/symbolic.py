"""The rigid body written with ``sympy.physics.mechanics`` (Kane's method) instead of by hand: the same
despun equations (formulation.md, section 2), derived from bodies, frames, points and loads, compiled by
:mod:`statetime.models.symbolic`, and a model (:class:`SymbolicRigidBody`) the marching references fly.

The body B spins at the constant rate s about d1 relative to the despun frame D, whose angular velocity
in N is w (D components, the generalised speeds w1..w3 with v1..v3, the velocity of the mass centre in N).
The coordinates are the position x (N) and the nine entries of C = ^N C^D, with the kinematic
differential equations x' = v and C' = C [w x]. The loads: gravity -m g n1 at the mass centre, the
aerodynamic force -D d1 - L d2 (in N: -D C[:, 0] - L C[:, 1]) and the pitching moment M d3 on B, with
(L, D, M) = K V^2 (cL, cD, cM)(C11) and each coefficient the paper's quadratic a0 + a1 c + a2 c^2
(``[aero] model = "paper"``, exact loads) or none (``"none"``).
"""

from __future__ import annotations

import functools

import numba
import numpy as np

from statetime.errors import ScenarioError
from statetime.models.base import GENERIC_FORMULATIONS, PointLaw
from statetime.models.rigid_body.model import RigidBody
from statetime.models.rigid_body.state import Y_C, Y_SIZE, Y_V, Y_W
from statetime.models.symbolic import SymbolicLaw, first_order_law, sympy_modules

PARAMETERS = ("m", "I1", "I2", "I3", "s", "g", "KL", "KD", "KM", *(f"{law}{i}" for law in "LDM" for i in range(3)))
CONTINUED = (6, 7, 8)  # K_L, K_D, K_M: continuation scales the aerodynamic loads
V0, C0, W0 = Y_V.start, Y_C.start, Y_W.start


@numba.njit(cache=True)
def pulse_increment(y, g, p):  # pragma: no cover - compiled
    """y+ - y- of a pulse with impulses g = (G (3), H (3)) in D components: C G / m in v, I^-1 H in w
    (:func:`statetime.models.rigid_body.pulses.velocity_jump` and ``rate_jump``, the definitions)."""
    out = np.zeros(Y_SIZE)
    for i in range(3):
        acc = 0.0
        for j in range(3):
            acc += y[C0 + 3 * i + j] * g[j]
        out[V0 + i] = acc / p[0]
        out[W0 + i] = g[3 + i] / p[1 + i]
    return out


@numba.njit(cache=True)
def pulse_increment_jacobian(y, g, p):  # pragma: no cover - compiled
    """d(y+ - y-)/dy- of :func:`pulse_increment`: G / m on v's rows and C's columns."""
    out = np.zeros((Y_SIZE, Y_SIZE))
    for i in range(3):
        for j in range(3):
            out[V0 + i, C0 + 3 * i + j] = g[j] / p[0]
    return out


@functools.cache
def rigid_body_law() -> SymbolicLaw:
    """The despun rigid body by Kane's method, compiled; the state (x, v, C, w) as the hand-written
    model's (:data:`statetime.models.rigid_body.state.MARCHING`), the parameters :data:`PARAMETERS`."""
    sympy, me = sympy_modules()
    m, i1, i2, i3, s, g, kl, kd, km, *coefficients = sympy.symbols(PARAMETERS)
    x = me.dynamicsymbols("x1:4")
    v = me.dynamicsymbols("v1:4")
    c = sympy.Matrix(3, 3, me.dynamicsymbols("C11 C12 C13 C21 C22 C23 C31 C32 C33"))
    w = me.dynamicsymbols("w1:4")
    t = me.dynamicsymbols._t

    frame_n = me.ReferenceFrame("N")
    frame_d = me.ReferenceFrame("D")
    frame_d.set_ang_vel(frame_n, w[0] * frame_d.x + w[1] * frame_d.y + w[2] * frame_d.z)
    frame_b = frame_d.orientnew("B", "Axis", (s * t, frame_d.x))  # the body: spin s about d1 relative to D
    origin, centre = me.Point("O"), me.Point("P")
    origin.set_vel(frame_n, 0)
    centre.set_pos(origin, x[0] * frame_n.x + x[1] * frame_n.y + x[2] * frame_n.z)
    centre.set_vel(frame_n, v[0] * frame_n.x + v[1] * frame_n.y + v[2] * frame_n.z)
    body = me.RigidBody("B", centre, frame_b, m, (me.inertia(frame_d, i1, i2, i3), centre))

    speed2 = v[0] ** 2 + v[1] ** 2 + v[2] ** 2
    cos_alpha = c[0, 0]
    lift, drag, moment = (k * speed2 * (a0 + a1 * cos_alpha + a2 * cos_alpha**2)
                          for k, (a0, a1, a2) in zip((kl, kd, km), (coefficients[0:3], coefficients[3:6],
                                                                    coefficients[6:9]), strict=True))  # fmt: skip
    force = sum(((-drag * c[i, 0] - lift * c[i, 1]) * axis for i, axis in enumerate(frame_n)), me.Vector(0))
    loads = [(centre, -m * g * frame_n.x + force), (frame_b, moment * frame_d.z)]

    cw = c * sympy.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    kinematics = [x[i].diff(t) - v[i] for i in range(3)] + [c[i, j].diff(t) - cw[i, j] for i in range(3)
                                                            for j in range(3)]  # fmt: skip
    kane = me.KanesMethod(frame_n, q_ind=[*x, *c], u_ind=[*v, *w], kd_eqs=kinematics)
    kane.kanes_equations([body], loads)
    return first_order_law(kane, [*x, *v, *c, *w], [m, i1, i2, i3, s, g, kl, kd, km, *coefficients])


class SymbolicRigidBody(RigidBody):
    """The rigid body whose right-hand side is :func:`rigid_body_law`'s, for the scenarios it can state:
    the paper's quadratic aerodynamics with exact loads, or none. Everything else (the pulses' map, the
    range, the derived columns) is the hand-written model's."""

    name = "rigid_body_sympy"
    title = "spinning rigid body, its equations by Kane's method (sympy)"
    formulations = GENERIC_FORMULATIONS  # the state-time solver closes the generic kernels over its law

    @classmethod
    def validate(cls, scenario) -> None:
        aero = scenario.aero
        if aero.model not in ("paper", "none"):
            raise ScenarioError(scenario.source, "aero.model", f"model = {cls.name!r} states the paper's law or none, "
                                f"not {aero.model!r}")  # fmt: skip
        if aero.model == "paper" and aero.linearization != "exact":
            raise ScenarioError(scenario.source, "aero.linearization", f"model = {cls.name!r} states exact loads")

    def __init__(self, scenario) -> None:
        super().__init__(scenario)
        aero = scenario.aero
        craft, env = scenario.craft, scenario.environment
        k = np.asarray(self.aero.k, dtype=float) if self.aero.active else np.zeros(3)
        laws = np.array([aero.lift, aero.drag, aero.moment], dtype=float).ravel()
        self.law_parameters = np.array(
            [craft.mass, *craft.inertia, craft.spin_rate, env.gravity, *k, *laws], dtype=float
        )

    def point_law(self) -> PointLaw:
        law = rigid_body_law()
        _, linear, angular = self.scenario.pulses.arrays()
        return PointLaw(f=law.f, jacobian=law.jacobian, jump=pulse_increment, jump_jacobian=pulse_increment_jacobian,
                        parameters=self.law_parameters, impulses=np.column_stack((linear, angular)).reshape(-1, 6),
                        continued=CONTINUED)  # fmt: skip

    def rhs(self):
        law, p = rigid_body_law(), self.law_parameters

        def f(t, y):
            return law.f(float(t), np.asarray(y, dtype=float), p)

        return f
