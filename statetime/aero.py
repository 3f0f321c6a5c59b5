"""The seed paper's aerodynamic model, exact and with the sliding linearisation.

With V = |v|, c = C11 and qS = rho V^2 S / 2 (formulation.md, section 2):

    L = qS cL(c),  D = qS cD(c),  M = qS l cM(c),   cX(c) = X0 + X1 c + X2 c^2
    F_D = (-D, -L, 0),  M_D = (0, 0, M)

The three quantities are handled together as Q = (L, D, M) = K V^2 f(c) with
K = (rho S / 2, rho S / 2, rho S l / 2). Functions here are pure and vectorised over any
leading shape; they also return the derivatives that the state-time Jacobian needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

TINY_SPEED = 1e-300  # guards v / |v| at rest (the sliding model's only non-smooth point)


@dataclass(frozen=True)
class AeroConstants:
    """Model constants: ``k`` (3,) = (rho S/2, rho S/2, rho S l/2) and the coefficients
    ``coeffs`` (3, 3), rows lift, drag, moment, columns X0, X1, X2. ``active`` is False
    for the model "none"; ``sliding`` selects the linearisation."""

    k: NDArray
    coeffs: NDArray
    active: bool
    sliding: bool

    @classmethod
    def from_scenario(cls, scenario, scale: float = 1.0) -> AeroConstants:
        """Constants of a scenario, every coefficient scaled by ``scale`` (continuation)."""
        env, aero = scenario.environment, scenario.aero
        half = 0.5 * env.air_density * env.reference_area
        k = np.array([half, half, half * env.reference_length])
        coeffs = scale * np.array([aero.lift, aero.drag, aero.moment], dtype=float)
        return cls(k=k, coeffs=coeffs, active=aero.active and scale != 0.0, sliding=aero.linearization == "sliding")


def _poly(coeffs: NDArray, c: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """f, f', f'' of the three quadratics at c; each shape c.shape + (3,)."""
    c = np.asarray(c)[..., None]
    f = coeffs[:, 0] + coeffs[:, 1] * c + coeffs[:, 2] * c * c
    df = coeffs[:, 1] + 2.0 * coeffs[:, 2] * c
    d2f = np.broadcast_to(2.0 * coeffs[:, 2], f.shape)
    return f, df, d2f


def exact(v: NDArray, c: NDArray, ac: AeroConstants) -> tuple[NDArray, NDArray, NDArray]:
    """Exact (L, D, M) and their derivatives.

    Parameters
    ----------
    v : ndarray, shape (..., 3) - velocity in N, m/s.
    c : ndarray, shape (...,) - C11 = cos(alpha).
    ac : AeroConstants

    Returns
    -------
    q : ndarray, shape (..., 3) - (L, D, M) in N, N, N m.
    dq_dv : ndarray, shape (..., 3, 3) - d q_i / d v_j.
    dq_dc : ndarray, shape (..., 3) - d q_i / d C11.
    """
    v = np.asarray(v, dtype=float)
    speed2 = np.sum(v * v, axis=-1)[..., None]
    f, df, _ = _poly(ac.coeffs, c)
    q = ac.k * speed2 * f
    dq_dv = (2.0 * ac.k * f)[..., :, None] * v[..., None, :]
    dq_dc = ac.k * speed2 * df
    return q, dq_dv, dq_dc


def expansion_values(v_h: NDArray, c_h: NDArray, ac: AeroConstants) -> dict[str, NDArray]:
    """Q and its first and second derivatives in (V, c) at expansion points (V_h, c_h).

    ``v_h`` has shape (..., 3) (a velocity vector), ``c_h`` shape (...,). Keys: V, q, qV,
    qc, qVV, qVc, qcc, each of shape (..., 3) but V (...,).
    """
    speed = np.linalg.norm(np.asarray(v_h, dtype=float), axis=-1)
    s = speed[..., None]
    f, df, d2f = _poly(ac.coeffs, c_h)
    return {
        "V": speed,
        "c": np.asarray(c_h, dtype=float),
        "q": ac.k * s * s * f,
        "qV": 2.0 * ac.k * s * f,
        "qc": ac.k * s * s * df,
        "qVV": 2.0 * ac.k * f,
        "qVc": 2.0 * ac.k * s * df,
        "qcc": ac.k * s * s * d2f,
    }


def sliding(v: NDArray, c: NDArray, point: dict[str, NDArray]) -> tuple[NDArray, ...]:
    """Sliding linearisation: first-order Taylor expansion of Q in (V, c) about ``point``.

    ``point`` comes from :func:`expansion_values` and broadcasts against ``c``.

    Returns
    -------
    q, dq_dv, dq_dc : as in :func:`exact`.
    dq_dVh, dq_dch : ndarray, shape (..., 3) - derivatives with respect to the expansion
        point itself (it is part of the solution: the state just after the pulse).
    """
    v = np.asarray(v, dtype=float)
    speed = np.linalg.norm(v, axis=-1)
    dV = (speed - point["V"])[..., None]
    dc = (np.asarray(c) - point["c"])[..., None]
    q = point["q"] + point["qV"] * dV + point["qc"] * dc
    unit = v / np.maximum(speed, TINY_SPEED)[..., None]
    dq_dv = point["qV"][..., :, None] * unit[..., None, :]
    dq_dc = np.broadcast_to(point["qc"], q.shape)
    dq_dVh = point["qVV"] * dV + point["qVc"] * dc
    dq_dch = point["qVc"] * dV + point["qcc"] * dc
    return q, dq_dv, dq_dc, dq_dVh, dq_dch


def force_and_moment(q: NDArray) -> tuple[NDArray, NDArray]:
    """F_D = (-D, -L, 0) in N and M_D = (0, 0, M) in N m (D components) from q = (L, D, M)."""
    q = np.asarray(q)
    force = np.zeros(q.shape)
    moment = np.zeros(q.shape)
    force[..., 0] = -q[..., 1]
    force[..., 1] = -q[..., 0]
    moment[..., 2] = q[..., 2]
    return force, moment


def evaluate(v: NDArray, c: NDArray, ac: AeroConstants, expansion: tuple[NDArray, float] | None) -> NDArray:
    """(L, D, M), shape (..., 3), for time-marching solvers.

    ``expansion`` is None for the exact model, or (v_h, c_h) of the current interval's
    expansion point for the sliding linearisation. Zero when the model is inactive.
    """
    v = np.asarray(v, dtype=float)
    if not ac.active:
        return np.zeros(v.shape[:-1] + (3,))
    if not ac.sliding:
        return exact(v, c, ac)[0]
    v_h, c_h = expansion
    point = expansion_values(np.asarray(v_h), np.asarray(c_h), ac)
    return sliding(v, c, point)[0]
