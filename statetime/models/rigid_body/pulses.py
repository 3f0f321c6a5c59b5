"""The jumps a laser pulse causes (formulation.md, section 2).

A pulse h at t_h carries a linear impulse G_h and an angular impulse H_h, both in D
components. Across it x and C are continuous and

    v+ = v- + C G_h / m,        omega+ = omega- + I^-1 H_h

The ``[pulses]`` table is read by :mod:`statetime.scenario.pulse_train`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def velocity_jump(dcm: NDArray, linear_impulse: NDArray, mass: float) -> NDArray:
    """Jump of the mass-centre velocity across a pulse, C G / m (m/s, N components), of one pulse
    or of a batch.

    Parameters
    ----------
    dcm : ndarray, shape (3, 3) or (n, 3, 3) - C = ^N C^D at the pulse time(s).
    linear_impulse : ndarray, shape (3,) or (n, 3) - G in D components, N s.
    mass : float - kg.
    """
    # one product for a pulse and a batch: a stacked matmul gives each row the single product's bits
    return (np.asarray(dcm) @ np.asarray(linear_impulse)[..., None])[..., 0] / mass


def rate_jump(angular_impulse: NDArray, inertia: NDArray) -> NDArray:
    """Jump of the despun angular velocity across a pulse, I^-1 H (rad/s, D components), of one
    pulse (3,) or of a batch (n, 3); ``inertia`` the principal moments (3,), kg m^2."""
    return np.asarray(angular_impulse) / np.asarray(inertia)
