"""Right-hand sides of the despun equations (formulation.md, section 2), shared physics.

m v' = C F_D + m g_N
I w' = M_D - w x (I w + I1 spin_rate d1)
C'   = C [w x]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime import aero as aero_model
from statetime.frames import cross_matrix


def gravity_vector(scenario) -> NDArray:
    """g_N = (-g, 0, 0), m/s^2."""
    return np.array([-scenario.environment.gravity, 0.0, 0.0])


def despun_momentum(omega: NDArray, inertia: NDArray, spin_rate: float) -> NDArray:
    """h = I w + I1 spin_rate d1, shape (..., 3), kg m^2/s (D components)."""
    h = np.asarray(inertia) * omega
    h[..., 0] += inertia[0] * spin_rate
    return h


def rates_derivative(omega: NDArray, moment: NDArray, inertia: NDArray, spin_rate: float) -> NDArray:
    """w' = I^-1 (M_D - w x h), rad/s^2, shape (..., 3)."""
    return (moment - np.cross(omega, despun_momentum(omega, inertia, spin_rate))) / inertia


def state_derivative(y: NDArray, scenario, ac: aero_model.AeroConstants, expansion) -> NDArray:
    """d/dt of y = (x, v, C row-major, w), shape (18,), for a time-marching integrator.

    ``expansion`` is the current interval's sliding expansion point (v_h, c_h) or None.
    """
    craft = scenario.craft
    inertia = np.asarray(craft.inertia)
    v, dcm, omega = y[3:6], y[6:15].reshape(3, 3), y[15:18]
    q = aero_model.evaluate(v, dcm[0, 0], ac, expansion)
    force, moment = aero_model.force_and_moment(q)
    out = np.empty(18)
    out[0:3] = v
    out[3:6] = dcm @ force / craft.mass + gravity_vector(scenario)
    out[6:15] = (dcm @ cross_matrix(omega)).ravel()
    out[15:18] = rates_derivative(omega, moment, inertia, craft.spin_rate)
    return out
