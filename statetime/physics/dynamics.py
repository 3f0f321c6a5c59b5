"""The despun equations of motion (docs/formulation.md, section 2), shared physics.

    m v' = C F_D + m g_N
    I w' = M_D - w x (I w + I1 spin_rate d1)
    C'   = C [w x]

:func:`despun_derivative` is their one statement for the time-marching references, compiled:
integrators call the right-hand side hundreds of thousands of times with a single 18-vector, and
NumPy's per-call overhead on 3-vectors would cost far more than the arithmetic. The loads come
from :func:`statetime.physics.aero.loads_at`, the same point form that the state-time kernels integrate.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.physics.aero import DQ_ROWS, LAW_SIZE, LOAD_F, LOAD_M, LOADS_SIZE, AeroModel, loads_at
from statetime.state import Y_SIZE

# The craft's constants packed for despun_derivative: mass (kg), I1, I2, I3 (kg m^2), spin rate
# (rad/s), gravity magnitude (m/s^2, along -n1).
CRAFT_MASS, CRAFT_INERTIA, CRAFT_SPIN, CRAFT_GRAVITY, CRAFT_SIZE = 0, 1, 4, 5, 6


def gravity_vector(gravity: float) -> NDArray:
    """g_N = (-g, 0, 0), m/s^2, for the magnitude ``gravity`` (m/s^2) along -n1."""
    return np.array([-gravity, 0.0, 0.0])


@numba.njit(cache=True)
def despun_derivative(y, craft, law, point, k, active, sliding, loads, out):  # pragma: no cover
    """d/dt of y = (x, v, C row-major, w) (the marching state, :mod:`statetime.state`) into
    ``out`` (18,). ``craft`` (CRAFT_SIZE) the packed constants; ``law``, ``point``, ``k``,
    ``sliding`` as :func:`statetime.physics.aero.loads_at` takes them (``active`` False: no loads);
    ``loads`` (LOADS_SIZE) workspace."""
    v0, v1, v2 = y[3], y[4], y[5]
    c11, c12, c13, c21, c22, c23, c31, c32, c33 = y[6], y[7], y[8], y[9], y[10], y[11], y[12], y[13], y[14]
    w1, w2, w3 = y[15], y[16], y[17]
    if active:
        loads_at(v0, v1, v2, c11, law, point, k, sliding, False, np.empty((DQ_ROWS, 3)), np.empty(LAW_SIZE), loads)
        f1, f2, f3 = loads[LOAD_F], loads[LOAD_F + 1], loads[LOAD_F + 2]
        m1, m2, m3 = loads[LOAD_M], loads[LOAD_M + 1], loads[LOAD_M + 2]
    else:
        f1 = f2 = f3 = m1 = m2 = m3 = 0.0
    mass, i1, i2, i3 = craft[CRAFT_MASS], craft[CRAFT_INERTIA], craft[CRAFT_INERTIA + 1], craft[CRAFT_INERTIA + 2]
    h1, h2, h3 = i1 * (w1 + craft[CRAFT_SPIN]), i2 * w2, i3 * w3
    out[0], out[1], out[2] = v0, v1, v2
    out[3] = (c11 * f1 + c12 * f2 + c13 * f3) / mass - craft[CRAFT_GRAVITY]
    out[4] = (c21 * f1 + c22 * f2 + c23 * f3) / mass
    out[5] = (c31 * f1 + c32 * f2 + c33 * f3) / mass
    out[6], out[7], out[8] = c12 * w3 - c13 * w2, c13 * w1 - c11 * w3, c11 * w2 - c12 * w1
    out[9], out[10], out[11] = c22 * w3 - c23 * w2, c23 * w1 - c21 * w3, c21 * w2 - c22 * w1
    out[12], out[13], out[14] = c32 * w3 - c33 * w2, c33 * w1 - c31 * w3, c31 * w2 - c32 * w1
    out[15] = (m1 - (w2 * h3 - w3 * h2)) / i1
    out[16] = (m2 - (w3 * h1 - w1 * h3)) / i2
    out[17] = (m3 - (w1 * h2 - w2 * h1)) / i3


class DespunRHS:
    """The right-hand side f(t, y) of the despun equations for SciPy's integrators.

    While the model slides, set each interval's expansion point with :meth:`set_expansion`.
    """

    def __init__(self, scenario, model: AeroModel) -> None:
        craft = scenario.craft
        self.craft = np.array([craft.mass, *craft.inertia, craft.spin_rate, scenario.environment.gravity], dtype=float)
        self.aero = model.point_loads()  # its law, K and expansion point are what despun_derivative reads
        self.loads = np.zeros(LOADS_SIZE)

    def set_expansion(self, v_h: NDArray, c_h: float) -> None:
        """The sliding expansion point (v_h (3) in N, C11) of the current interval."""
        self.aero.set_expansion(v_h, c_h)

    def __call__(self, t: float, y: NDArray) -> NDArray:
        out = np.empty(Y_SIZE)
        a = self.aero
        despun_derivative(y, self.craft, a.law, a.point, a.k, a.active, a.sliding, self.loads, out)
        return out
