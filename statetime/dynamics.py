"""Right-hand sides of the despun equations (formulation.md, section 2), shared physics.

m v' = C F_D + m g_N
I w' = M_D - w x (I w + I1 spin_rate d1)
C'   = C [w x]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime.aero import AeroModel
from statetime.frames import cross_matrix
from statetime.state import Y_C, Y_SIZE, Y_V, Y_W, Y_X


def gravity_vector(gravity: float) -> NDArray:
    """g_N = (-g, 0, 0), m/s^2, for the magnitude ``gravity`` (m/s^2) along -n1."""
    return np.array([-gravity, 0.0, 0.0])


def despun_momentum(omega: NDArray, inertia: NDArray, spin_rate: float) -> NDArray:
    """h = I w + I1 spin_rate d1, shape (..., 3), kg m^2/s (D components)."""
    h = np.asarray(inertia) * omega
    h[..., 0] += inertia[0] * spin_rate
    return h


def rates_derivative(omega: NDArray, moment: NDArray, inertia: NDArray, spin_rate: float) -> NDArray:
    """w' = I^-1 (M_D - w x h), rad/s^2, shape (..., 3)."""
    return (moment - np.cross(omega, despun_momentum(omega, inertia, spin_rate))) / inertia


def state_derivative(y: NDArray, scenario, model: AeroModel, expansion) -> NDArray:
    """d/dt of y = (x, v, C row-major, w), shape (18,): the vectorised statement of the
    model that :class:`statetime.pointwise.DespunRHS` is tested against.

    ``expansion`` is the current interval's sliding expansion point (v_h, c_h) or None.
    """
    craft = scenario.craft
    inertia = np.asarray(craft.inertia)
    v, dcm, omega = y[Y_V], y[Y_C].reshape(3, 3), y[Y_W]
    q = model.quantities(v, dcm[0, 0], expansion)
    force, moment = model.force_and_moment(q)
    out = np.empty(Y_SIZE)
    out[Y_X] = v
    out[Y_V] = dcm @ force / craft.mass + gravity_vector(scenario.environment.gravity)
    out[Y_C] = (dcm @ cross_matrix(omega)).ravel()
    out[Y_W] = rates_derivative(omega, moment, inertia, craft.spin_rate)
    return out
