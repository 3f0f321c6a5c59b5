"""The jumps a laser pulse causes (formulation.md, section 2).

A pulse h at t_h carries a linear impulse G_h and an angular impulse H_h, both in D
components. Across it x and C are continuous and

    v+ = v- + C G_h / m,        omega+ = omega- + I^-1 H_h

The ``[pulses]`` table is read by :mod:`statetime.scenario.pulse_train`.
"""

from __future__ import annotations

import numba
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
    dcm, linear_impulse = np.asarray(dcm, dtype=float), np.asarray(linear_impulse, dtype=float)
    batch = np.ascontiguousarray(dcm.reshape(-1, 3, 3))
    impulses = np.ascontiguousarray(np.broadcast_to(linear_impulse.reshape(-1, 3), (len(batch), 3)))
    out = np.empty((len(batch), 3))
    impulses_in_n(batch, impulses, out)
    out /= mass
    return out[0] if dcm.ndim == 2 else out


@numba.njit(cache=True, nogil=True)
def impulse_in_n(dcm, impulse, out):  # pragma: no cover - compiled
    """out <- C G (3,): an impulse G (3,) in D components in N components, C (3, 3). The one product of
    :func:`velocity_jump` and of the cG impulse rows, and of the march's compiled windows: each gets the
    same bits."""
    for i in range(3):
        out[i] = dcm[i, 0] * impulse[0] + dcm[i, 1] * impulse[1] + dcm[i, 2] * impulse[2]


@numba.njit(cache=True, nogil=True)
def impulses_in_n(dcm, impulses, out):  # pragma: no cover - compiled
    """:func:`impulse_in_n` of a batch: C (n, 3, 3), G (n, 3), out (n, 3)."""
    for h in range(dcm.shape[0]):
        impulse_in_n(dcm[h], impulses[h], out[h])


def rate_jump(angular_impulse: NDArray, inertia: NDArray) -> NDArray:
    """Jump of the despun angular velocity across a pulse, I^-1 H (rad/s, D components), of one
    pulse (3,) or of a batch (n, 3); ``inertia`` the principal moments (3,), kg m^2."""
    return np.asarray(angular_impulse) / np.asarray(inertia)
