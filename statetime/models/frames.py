"""Rotations, as the models, the references and the comparisons read them (geometry, not a model of its
own): the direction cosine matrices, their exponential, their orthogonality defect, and the frames of a
spinning body, N (inertial, n1 up), D (despun), B (body).

C = ^N C^D maps D components to N components. The body B turns about d1 relative to D by
the angle spin_rate * t, so with R1(theta) the rotation about the first axis,
^D C^B = R1(spin_rate t) and the body's absolute rate is Omega = omega + spin_rate d1.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def cross_matrix(w: NDArray) -> NDArray:
    """[w x], shape (..., 3, 3), for w of shape (..., 3): [w x] u = w x u."""
    w = np.asarray(w, dtype=float)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def rotation_about_axis1(theta: NDArray | float) -> NDArray:
    """R1(theta), shape (..., 3, 3): rotation by theta (rad) about the first axis."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    out = np.zeros(theta.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 1, 1], out[..., 1, 2] = c, -s
    out[..., 2, 1], out[..., 2, 2] = s, c
    return out


def dcm_from_tilt(tilt_deg: float) -> NDArray:
    """C0 for d1 tilted from n1 towards n2 by tilt_deg degrees (a rotation about n3)."""
    a = np.radians(tilt_deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_exp(phi: NDArray) -> NDArray:
    """exp([phi x]) by Rodrigues' formula, shape (..., 3, 3), for phi of shape (..., 3)."""
    phi = np.asarray(phi, dtype=float)
    angle = np.linalg.norm(phi, axis=-1)[..., None, None]
    k = cross_matrix(phi)
    small = angle < 1e-6
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    return np.eye(3) + a * k + b * (k @ k)


def orthogonality_defect(dcm: NDArray) -> NDArray:
    """Frobenius norm of C^T C - I, shape (...,) for dcm of shape (..., 3, 3)."""
    dcm = np.asarray(dcm)
    gram = np.swapaxes(dcm, -1, -2) @ dcm
    return np.linalg.norm(gram - np.eye(3), axis=(-2, -1))


def symmetry_axis_angle(dcm_a: NDArray, dcm_b: NDArray) -> NDArray:
    """Angle (rad) between the symmetry axes d1 of two attitudes, shape (...,)."""
    a = np.asarray(dcm_a)[..., :, 0]
    b = np.asarray(dcm_b)[..., :, 0]
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    return np.arctan2(cross, dot)
