"""Element residuals and exact element Jacobians, vectorised over elements.

Per element e and local test slot a (formulation.md, section 3), with tests psi_a for
Newton and Euler and the Poisson tests tau_a (Legendre or psi, see ``basis``):

    Rx[a] = - m INT x' psi_a' - INT (C F_D + m g_N) psi_a
    Rq[a] = - INT I q' psi_a' + INT (q' x (I q' + I1 s d1) - M_D) psi_a
    RC[a] =   INT (C' - C [q' x]) tau_a

The Jacobian is analytic: pointwise derivatives of the integrands with respect to
(x', q', C, C') at the Gauss points, chained to the nodal unknowns by the shape functions.
Arrays are element-first: ``Re[e, a, 15]``, ``Je[e, a, 15, b, 15]``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime import aero as aero_model
from statetime.dynamics import despun_momentum
from statetime.fem.mesh import NODE_SIZE
from statetime.frames import cross_matrix

GENERATORS = cross_matrix(np.eye(3))  # E_k = [e_k x], shape (3, 3, 3)


def _integrate(weights: NDArray, pointwise: NDArray) -> NDArray:
    """sum_g weights[g, a, b] pointwise[e, g, ...] -> (e, a, b, ...), as one batched matmul
    (about 10x faster than the equivalent three-operand einsum)."""
    g, na, nb = weights.shape
    n, rest = pointwise.shape[0], pointwise.shape[2:]
    out = np.matmul(weights.reshape(g, na * nb).T, pointwise.reshape(n, g, -1))
    return out.reshape((n, na, nb) + rest)


def _aero_terms(problem, ac, v, cmat, expansion):
    """Force F_D, moment M_3 and their derivatives at the Gauss points."""
    shape = v.shape[:-1]
    zero3 = np.zeros(shape + (3,))
    if not ac.active:
        return zero3, np.zeros(shape), None
    c11 = cmat[..., 0, 0]
    if problem.sliding:
        point = {key: val[:, None] for key, val in expansion.items()}
        q, dq_dv, dq_dc, dq_dvh, dq_dch = aero_model.sliding(v, c11, point)
        extra = (dq_dvh, dq_dch)
    else:
        q, dq_dv, dq_dc = aero_model.exact(v, c11, ac)
        extra = None
    force, _ = aero_model.force_and_moment(q)
    swap = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # F_D = swap @ (L, D, M)
    derivs = {
        "dF_dv": np.einsum("ij,...jk->...ik", swap, dq_dv),
        "dF_dc": dq_dc @ swap.T,
        "dM_dv": dq_dv[..., 2, :],
        "dM_dc": dq_dc[..., 2],
    }
    if extra is not None:
        derivs["dF_dext"] = np.stack([e @ swap.T for e in extra], axis=-1)  # (..., 3, 2)
        derivs["dM_dext"] = np.stack([e[..., 2] for e in extra], axis=-1)  # (..., 2)
    return force, q[..., 2], derivs


def element_terms(problem, ac, ye: NDArray, lengths: NDArray, expansion: dict | None, *, jacobian: bool):
    """Residual (and Jacobian) contributions of a batch of elements.

    Parameters
    ----------
    problem : Problem
    ac : AeroConstants - at the current continuation scale.
    ye : ndarray, shape (n, k+1, 15) - nodal values of the elements.
    lengths : ndarray, shape (n,) - element lengths, s.
    expansion : dict of (n, ...) arrays or None - sliding expansion point per element.
    jacobian : also return the element Jacobian and the expansion-point columns.

    Returns
    -------
    re : (n, k+1, 15); je : (n, k+1, 15, k+1, 15) or None;
    je_ext : (n, k+1, 15, 2) or None - d re / d (V_h, c_h) for the sliding model.
    """
    tb = problem.tables
    w, psi, dpsi, tests = tb.weights, tb.psi, tb.dpsi, tb.tests
    m, inertia, spin = problem.mass, problem.inertia, problem.spin_rate
    h = lengths[:, None, None]
    v = np.einsum("gb,ebi->egi", dpsi, ye[..., 0:3]) / h
    om = np.einsum("gb,ebi->egi", dpsi, ye[..., 3:6]) / h
    cq = np.einsum("gb,ebi->egi", psi, ye[..., 6:15])
    cd = np.einsum("gb,ebi->egi", dpsi, ye[..., 6:15]) / h
    cmat = cq.reshape(cq.shape[:2] + (3, 3))
    force, moment3, ad = _aero_terms(problem, ac, v, cmat, expansion)

    f = np.einsum("egij,egj->egi", cmat, force) + m * problem.gravity
    hvec = despun_momentum(om, inertia, spin)
    gyro = np.cross(om, hvec)
    gyro[..., 2] -= moment3
    wx = cross_matrix(om)
    poisson = (cd.reshape(cmat.shape) - cmat @ wx).reshape(cq.shape)

    wd, wp, wt = w[:, None] * dpsi, w[:, None] * psi, w[:, None] * tests
    re = np.empty(ye.shape[:1] + (tb.order + 1, NODE_SIZE))
    re[..., 0:3] = -m * (wd.T @ v) - wp.T @ (h * f)
    re[..., 3:6] = -(wd.T @ (inertia * om)) + wp.T @ (h * gyro)
    re[..., 6:15] = wt.T @ (h * poisson)
    if not jacobian:
        return re, None, None

    n, k1 = ye.shape[0], tb.order + 1
    hh = lengths[:, None, None, None, None]
    w_pd = np.einsum("ga,gb->gab", wp, dpsi)  # test psi_a, trial derivative psi_b'
    w_pp = np.einsum("ga,gb->gab", wp, psi)
    w_td = np.einsum("ga,gb->gab", wt, dpsi)
    w_tp = np.einsum("ga,gb->gab", wt, psi)
    stiff = np.einsum("ga,gb->ab", wd, dpsi)  # INT psi_a' psi_b' dxi
    je = np.zeros((n, k1, NODE_SIZE, k1, NODE_SIZE))
    eye3 = np.eye(3)
    # Newton rows
    je[:, :, 0:3, :, 0:3] = -m * stiff[None, :, None, :, None] * eye3[None, None, :, None, :] / hh
    if ad is not None:
        df_dv = np.einsum("egij,egjk->egik", cmat, ad["dF_dv"])
        je[:, :, 0:3, :, 0:3] -= _integrate(w_pd, df_dv).transpose(0, 1, 3, 2, 4)
    df_dc = np.zeros(cq.shape[:2] + (3, 9))
    for i in range(3):
        df_dc[..., i, 3 * i : 3 * i + 3] = force
    if ad is not None:
        df_dc[..., :, 0] += np.einsum("egij,egj->egi", cmat, ad["dF_dc"])
    je[:, :, 0:3, :, 6:15] = -_integrate(w_pp, h[..., None] * df_dc).transpose(0, 1, 3, 2, 4)
    # Euler rows
    dg_dw = wx * inertia[None, None, None, :] - cross_matrix(hvec)
    je[:, :, 3:6, :, 3:6] = -stiff[None, :, None, :, None] * np.diag(inertia)[None, None, :, None, :] / hh
    je[:, :, 3:6, :, 3:6] += _integrate(w_pd, dg_dw).transpose(0, 1, 3, 2, 4)
    if ad is not None:
        je[:, :, 5, :, 0:3] -= _integrate(w_pd, ad["dM_dv"])
        je[:, :, 5, :, 6] -= _integrate(w_pp, lengths[:, None] * ad["dM_dc"])
    # Poisson rows: d/dC' = identity, d/dC = -kron(I3, [w x]^T), d/dw_k = -C E_k
    mass_t = np.einsum("ga,gb->ab", wt, dpsi)
    je[:, :, 6:15, :, 6:15] = mass_t[None, :, None, :, None] * np.eye(9)[None, None, :, None, :]
    dp_dc = np.zeros(cq.shape[:2] + (9, 9))
    wxt = np.swapaxes(wx, -1, -2)
    for i in range(3):
        dp_dc[..., 3 * i : 3 * i + 3, 3 * i : 3 * i + 3] = -wxt
    je[:, :, 6:15, :, 6:15] += _integrate(w_tp, h[..., None] * dp_dc).transpose(0, 1, 3, 2, 4)
    dp_dw = -np.einsum("egij,kjl->egilk", cmat, GENERATORS).reshape(cq.shape[:2] + (9, 3))
    je[:, :, 6:15, :, 3:6] = _integrate(w_td, dp_dw).transpose(0, 1, 3, 2, 4)

    je_ext = None
    if ad is not None and "dF_dext" in ad:
        je_ext = np.zeros((n, k1, NODE_SIZE, 2))
        df_dext = np.einsum("egij,egjk->egik", cmat, ad["dF_dext"])
        je_ext[:, :, 0:3, :] = -np.einsum("ga,egik->eaik", wp, h[..., None] * df_dext)
        je_ext[:, :, 5, :] = -(wp.T @ (h * ad["dM_dext"]))
    return re, je, je_ext
