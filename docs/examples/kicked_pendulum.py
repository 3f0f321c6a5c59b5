"""A model of one's own: a damped, driven pendulum kicked at the scenario's pulse times, solved by the
state-time method's generic cG and dG kernels (docs/formulation.md, section 7).

    theta'' = -(g / L) sin theta - c theta' + a cos(w t),    at each pulse: theta'+ = theta'- + k_h (1 + cos(theta) / 2)

A model declares its state once, as fields, and gives its equations as compiled functions of float
arrays (numba ``njit``): f(t, y, p) and df/dy, the pulse's increment g(y, impulse, p) and dg/dy. The
state-time solver closes its kernels over them; the marching form (``rhs``, ``jump``) is derived from
them. Registered by an entry point of one's own distribution (``[statetime.models]``), a scenario names
it, ``model = "kicked_pendulum"``, and gives its parameters in ``[parameters]``.
"""

import numba
import numpy as np

from statetime.errors import ScenarioError
from statetime.models import Field, Model, Parameter, PointLaw, StateLayout


@numba.njit
def law(t, y, p):
    """y' = (theta', theta'') for p = (g / L, c, a, w)."""
    out = np.empty(2)
    out[0] = y[1]
    out[1] = -p[0] * np.sin(y[0]) - p[1] * y[1] + p[2] * np.cos(p[3] * t)
    return out


@numba.njit
def law_jacobian(t, y, p):
    out = np.zeros((2, 2))
    out[0, 1] = 1.0
    out[1, 0] = -p[0] * np.cos(y[0])
    out[1, 1] = -p[1]
    return out


@numba.njit
def kick(y, impulse, p):
    """y+ - y-: a kick of impulse[0] rad/s, larger near the bottom (it depends on the angle)."""
    out = np.zeros(2)
    out[1] = impulse[0] * (1.0 + 0.5 * np.cos(y[0]))
    return out


@numba.njit
def kick_jacobian(y, impulse, p):
    out = np.zeros((2, 2))
    out[1, 0] = -0.5 * impulse[0] * np.sin(y[0])
    return out


class KickedPendulum(Model):
    name = "kicked_pendulum"
    title = "damped driven pendulum with kicks"
    state = StateLayout((Field("theta", 1, "rad", "angle", "angle from the vertical"),
                         Field("omega", 1, "rad/s", "rate", "angular rate")))  # fmt: skip
    # the scenario's [parameters]: these defaults where a file does not give them
    parameters = {
        "stiffness": Parameter(400.0, "1/s^2", "g / L"),
        "damping": Parameter(0.3, "1/s", "c"),
        "drive": Parameter((5.0, 9.0), "rad/s^2, rad/s", "amplitude a and frequency w of the drive a cos(w t)"),
        "kick": Parameter(2.0, "rad/s", "k: the kicks alternate +k, -k, ..., scaled by (1 + cos(theta) / 2)"),
        "initial": Parameter((0.3, 0.0), "rad, rad/s", "theta and theta' at t = 0"),
    }

    @classmethod
    def validate(cls, scenario):
        if any(any(g) for g in scenario.pulses.linear_impulse + scenario.pulses.angular_impulse):
            raise ScenarioError(scenario.source, "pulses", "the pendulum's kicks are its parameter 'kick': give "
                                "the pulses' times only")  # fmt: skip

    def initial_state(self):
        return np.array(self.parameter("initial"), dtype=float)

    def pulse_times(self):
        return np.asarray(self.scenario.pulses.times, dtype=float)

    def point_law(self):
        signs = (-1.0) ** np.arange(self.scenario.pulses.count)[:, None]  # +k, -k, ...
        p = np.array([self.parameter("stiffness"), self.parameter("damping"), *self.parameter("drive")])
        return PointLaw(f=law, jacobian=law_jacobian, jump=kick, jump_jacobian=kick_jacobian, parameters=p,
                        impulses=self.parameter("kick") * signs)  # fmt: skip
