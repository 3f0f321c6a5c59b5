"""Torque-free motion of a triaxial rigid body (no spin: D is the body frame).

The rates have the classical closed form in Jacobi elliptic functions (Landau & Lifshitz,
Mechanics, section 37): order the axes so that axis "3" is the one the polhode circles
(the largest inertia if H^2 > 2 E I_mid, else the smallest), then

    w1 = a1 cn(u), w2 = a2 sn(u), w3 = a3 dn(u),  u = Omega t + u0,
    m = k^2 = (I2 - I1)(2 E I3 - H^2) / ((I3 - I2)(H^2 - 2 E I1)).

The attitude follows from C' = C [w x] with the exact rates: products of rotations over
short sub-steps (midpoint rule, error O(h^2)), multiplied together by a parallel prefix
product (log2(n) vectorised rounds) - no time-marching of an ODE solver.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.special import ellipj, ellipkinc

from statetime.models.frames import rotation_exp

DEGENERATE = 1e-14  # relative size below which a transverse amplitude counts as zero


def elliptic_rates(inertia: NDArray, omega0: NDArray, t: NDArray) -> NDArray:
    """Exact torque-free body rates at times ``t`` (s) from ``omega0`` at t = 0.

    Parameters
    ----------
    inertia : ndarray, shape (3,) - principal moments, kg m^2, not all equal.
    omega0 : ndarray, shape (3,) - rad/s, body components.
    t : ndarray, shape (n,) - s.

    Returns
    -------
    ndarray, shape (n, 3) - rad/s.
    """
    inertia, omega0 = np.asarray(inertia, float), np.asarray(omega0, float)
    t = np.asarray(t, float)
    h2 = float(np.sum((inertia * omega0) ** 2))
    e2 = float(np.sum(inertia * omega0**2))
    order = np.argsort(inertia)
    mid = inertia[order[1]]
    perm = order if h2 >= e2 * mid else order[::-1]  # perm[2]: the axis the polhode circles
    # an odd permutation reverses handedness; flipping the permuted axis 2 restores it
    flip = 1.0 if _is_even(perm) else -1.0
    i1, i2, i3 = inertia[perm]
    w10, w20, w30 = omega0[perm] * np.array([1.0, flip, 1.0])
    a1 = np.sqrt(max((h2 - e2 * i3) / (i1 * (i1 - i3)), 0.0))
    a2 = np.sqrt(max((h2 - e2 * i3) / (i2 * (i2 - i3)), 0.0))
    a3 = np.sqrt(max((h2 - e2 * i1) / (i3 * (i3 - i1)), 0.0)) * (1.0 if w30 >= 0 else -1.0)
    out = np.empty((len(t), 3))
    scale = np.linalg.norm(omega0) + 1e-300
    if a1 < DEGENERATE * scale or a2 < DEGENERATE * scale or i2 == i3:
        out[:] = omega0  # steady rotation about a principal axis
        return out
    m = (i2 - i1) * (e2 * i3 - h2) / ((i3 - i2) * (h2 - e2 * i1))
    rate = (i3 - i1) * a1 * a3 / (i2 * a2)  # Omega from I2 w2' = (I3 - I1) w3 w1, with a2 > 0
    u0 = ellipkinc(np.arctan2(w20 / a2, w10 / a1), m)
    sn, cn, dn, _ = ellipj(rate * t + u0, m)
    body = np.column_stack((a1 * cn, flip * a2 * sn, a3 * dn))
    out[:, perm] = body
    return out


def _is_even(perm: NDArray) -> bool:
    inversions = sum(1 for i in range(3) for j in range(i + 1, 3) if perm[i] > perm[j])
    return inversions % 2 == 0


def prefix_products(mats: NDArray) -> NDArray:
    """Running products M0, M0 M1, M0 M1 M2, ... of (n, 3, 3) matrices, by doubling."""
    out = np.array(mats, dtype=float, copy=True)
    shift = 1
    while shift < len(out):
        out[shift:] = out[:-shift] @ out[shift:]
        shift *= 2
    return out


def attitude_from_rates(c0: NDArray, times: NDArray, rates, substeps: int = 8) -> NDArray:
    """C at ``times`` (n,) from C(times[0]) = c0 and C' = C [w x], w = rates(t) (m, 3).

    Each interval is split into ``substeps`` midpoint rotations exp(dt [w(mid) x]).
    """
    times = np.asarray(times, float)
    edges = (times[:-1, None] + np.diff(times)[:, None] * np.arange(substeps + 1)[None, :] / substeps)[:, :-1]
    dt = np.repeat(np.diff(times) / substeps, substeps)
    mids = edges.ravel() + 0.5 * dt
    steps = rotation_exp(rates(mids) * dt[:, None])
    running = prefix_products(steps)[substeps - 1 :: substeps]
    return np.concatenate((np.asarray(c0, float)[None], c0 @ running))
