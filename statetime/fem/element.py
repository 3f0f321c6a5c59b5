"""Element residuals and exact element Jacobians, vectorised over elements.

Per element e and local test slot a (formulation.md, section 3), with tests psi_a for
Newton and Euler and the Poisson tests tau_a (Legendre or psi, see ``basis``):

    Rx[a] = - m INT x' psi_a' - INT (C F_D + m g_N) psi_a
    Rq[a] = - INT I q' psi_a' + INT (q' x (I q' + I1 s d1) - M_D) psi_a
    RC[a] =   INT (C' - C [q' x]) tau_a

The Jacobian is analytic: pointwise derivatives of the integrands with respect to
(x', q', C, C') at the Gauss points, chained to the nodal unknowns by the shape functions.
Arrays are element-first: ``Re[e, a, 15]``, ``Je[e, a, 15, b, 15]``; the 15 slots are the
named fields of :mod:`statetime.state` (rows: Newton at X, Euler at Q, Poisson at C).
The kernels do not know how their blocks are stored: that is the assembly's business.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from statetime.aero import AeroModel, Loads
from statetime.dynamics import despun_momentum
from statetime.frames import cross_matrix
from statetime.state import C11, NODE_SIZE, C, Q, X

GENERATORS = cross_matrix(np.eye(3))  # E_k = [e_k x], shape (3, 3, 3)


@dataclass(frozen=True)
class GaussFields:
    """The interpolated fields of a batch of elements at the Gauss points, (n, G, ...):
    v = x' (3), om = q' (3), cq = C (9), cd = C' (9), cmat = C (3, 3); h (n, 1, 1) the
    element lengths; loads the aerodynamic loads (None when inactive)."""

    v: NDArray
    om: NDArray
    cq: NDArray
    cd: NDArray
    cmat: NDArray
    h: NDArray
    loads: Loads | None


def _integrate(weights: NDArray, pointwise: NDArray) -> NDArray:
    """sum_g weights[g, a, b] pointwise[e, g, ...] -> (e, a, b, ...), as one batched matmul
    (about 10x faster than the equivalent three-operand einsum)."""
    g, na, nb = weights.shape
    n, rest = pointwise.shape[0], pointwise.shape[2:]
    out = np.matmul(weights.reshape(g, na * nb).T, pointwise.reshape(n, g, -1))
    return out.reshape((n, na, nb) + rest)


def gauss_fields(tables, model: AeroModel, ye: NDArray, lengths: NDArray, expansion: dict | None) -> GaussFields:
    """Fields at the Gauss points of elements with nodal values ``ye`` (n, k+1, 15).

    ``expansion``: the sliding expansion point of each element (dict of (n, ...) arrays
    from :meth:`AeroModel.expansion_values`), or None.
    """
    h = lengths[:, None, None]
    values = tables.psi @ ye  # (n, G, 15): one batched product for every field
    rates = (tables.dpsi @ ye) / h
    v, om, cd = rates[..., X], rates[..., Q], rates[..., C]
    cq = np.ascontiguousarray(values[..., C])
    cmat = cq.reshape(cq.shape[:2] + (3, 3))
    point = None if expansion is None else {key: val[:, None] for key, val in expansion.items()}
    loads = model.loads(v, cmat[..., 0, 0], point)
    return GaussFields(v=v, om=om, cq=cq, cd=cd, cmat=cmat, h=h, loads=loads)


def element_residual(problem, fields: GaussFields) -> NDArray:
    """Element residual contributions, shape (n, k+1, 15)."""
    tb = problem.tables
    w, psi, dpsi, tests = tb.weights, tb.psi, tb.dpsi, tb.tests
    m, inertia = problem.mass, problem.inertia
    v, om, cmat, h = fields.v, fields.om, fields.cmat, fields.h
    if fields.loads is None:
        force, moment = np.zeros(v.shape), np.zeros(v.shape)
    else:
        force, moment = fields.loads.force, fields.loads.moment
    f = (cmat @ force[..., None])[..., 0] + m * problem.gravity
    gyro = np.cross(om, despun_momentum(om, inertia, problem.spin_rate)) - moment
    poisson = (fields.cd.reshape(cmat.shape) - cmat @ cross_matrix(om)).reshape(fields.cq.shape)
    wd, wp, wt = w[:, None] * dpsi, w[:, None] * psi, w[:, None] * tests
    re = np.empty((v.shape[0], tb.order + 1, NODE_SIZE))
    re[..., X] = -m * (wd.T @ v) - wp.T @ (h * f)
    re[..., Q] = -(wd.T @ (inertia * om)) + wp.T @ (h * gyro)
    re[..., C] = wt.T @ (h * poisson)
    return re


@dataclass(frozen=True)
class _Weights:
    """Quadrature weights of test-trial products, (G, k+1, k+1): w_pd = w psi_a psi_b',
    w_pp = w psi_a psi_b, w_td / w_tp with the Poisson tests; stiff (k+1, k+1) =
    INT psi_a' psi_b'; mass_t (k+1, k+1) = INT tau_a psi_b'."""

    w_pd: NDArray
    w_pp: NDArray
    w_td: NDArray
    w_tp: NDArray
    stiff: NDArray
    mass_t: NDArray

    @classmethod
    def of(cls, tb) -> _Weights:
        w = tb.weights
        wd, wp, wt = w[:, None] * tb.dpsi, w[:, None] * tb.psi, w[:, None] * tb.tests
        return cls(
            w_pd=np.einsum("ga,gb->gab", wp, tb.dpsi), w_pp=np.einsum("ga,gb->gab", wp, tb.psi),
            w_td=np.einsum("ga,gb->gab", wt, tb.dpsi), w_tp=np.einsum("ga,gb->gab", wt, tb.psi),
            stiff=np.einsum("ga,gb->ab", wd, tb.dpsi), mass_t=np.einsum("ga,gb->ab", wt, tb.dpsi),
        )  # fmt: skip


def _by_rows(block: NDArray) -> NDArray:
    """(e, a, b, i, j) from _integrate -> (e, a, i, b, j), the element Jacobian's order."""
    return block.transpose(0, 1, 3, 2, 4)


def _newton_blocks(je, problem, fields: GaussFields, wts: _Weights) -> None:
    """d Rx / d (x, C): mass stiffness, aerodynamic force derivatives, C F_D.

    d (C F_D)_i / d C_ij' = F_j' (the same 3-vector in each row i: integrated once), plus
    C dF_D/dC11 in the C11 column."""
    m, lengths = problem.mass, fields.h[:, 0, 0]
    loads, cmat = fields.loads, fields.cmat
    hh = lengths[:, None, None, None, None]
    je[:, :, X, :, X] = -m * wts.stiff[None, :, None, :, None] * np.eye(3)[None, None, :, None, :] / hh
    if loads is None:
        return
    je[:, :, X, :, X] -= _by_rows(_integrate(wts.w_pd, cmat @ loads.dF_dv))
    force_block = -_integrate(wts.w_pp, fields.h * loads.force)  # (n, a, b, 3)
    for i in range(3):
        je[:, :, X.start + i, :, C.start + 3 * i : C.start + 3 * i + 3] = force_block
    dfc = (cmat @ loads.dF_dc[..., None])[..., 0]
    je[:, :, X, :, C11] -= _integrate(wts.w_pp, fields.h * dfc).transpose(0, 1, 3, 2)


def _euler_blocks(je, problem, fields: GaussFields, wts: _Weights) -> None:
    """d Rq / d (q, x, C11): stiffness, gyroscopic terms, aerodynamic moment derivatives."""
    inertia, lengths = problem.inertia, fields.h[:, 0, 0]
    om, loads = fields.om, fields.loads
    hh = lengths[:, None, None, None, None]
    hvec = despun_momentum(om, inertia, problem.spin_rate)
    dg_dw = cross_matrix(om) * inertia[None, None, None, :] - cross_matrix(hvec)
    je[:, :, Q, :, Q] = -wts.stiff[None, :, None, :, None] * np.diag(inertia)[None, None, :, None, :] / hh
    je[:, :, Q, :, Q] += _by_rows(_integrate(wts.w_pd, dg_dw))
    if loads is not None:
        for i in loads.moment_rows:  # only the components of M_D that can be non-zero
            row = Q.start + i
            je[:, :, row, :, X] -= _integrate(wts.w_pd, loads.dM_dv[..., i, :])
            je[:, :, row, :, C11] -= _integrate(wts.w_pp, lengths[:, None] * loads.dM_dc[..., i])


# C E_k as a gather: (C E_k)[i, l] = SIGN[k, l] * C[i, SOURCE[k, l]] (E_k = [e_k x] has one
# non-zero per column), instead of a three-operand einsum
SOURCE = np.array([[int(np.flatnonzero(GENERATORS[k][:, col])[0]) if GENERATORS[k][:, col].any() else 0
                    for col in range(3)] for k in range(3)])  # fmt: skip
SIGN = np.array([[GENERATORS[k][SOURCE[k, col], col] for col in range(3)] for k in range(3)])


def _poisson_blocks(je, fields: GaussFields, wts: _Weights) -> None:
    """d RC / d (C, C', q'): d/dC' = identity, d/dC = -kron(I3, [w x]^T), d/dw_k = -C E_k.

    The Kronecker structure is kept: the 3 x 3 block -[w x]^T is integrated once and placed
    on the three diagonal blocks, rather than a 9 x 9 matrix integrated 81 wide."""
    cq, cmat = fields.cq, fields.cmat
    for c in range(9):
        je[:, :, C.start + c, :, C.start + c] = wts.mass_t
    wxt = np.swapaxes(cross_matrix(fields.om), -1, -2)
    rotation_block = _by_rows(_integrate(wts.w_tp, -(fields.h[..., None] * wxt)))  # (n, a, 3, b, 3)
    for i in range(3):
        rows = slice(C.start + 3 * i, C.start + 3 * i + 3)
        je[:, :, rows, :, rows] += rotation_block
    dp_dw = -(cmat[..., :, SOURCE] * SIGN)  # (n, G, i, k, l)
    dp_dw = np.ascontiguousarray(dp_dw.transpose(0, 1, 2, 4, 3)).reshape(cq.shape[:2] + (9, 3))
    je[:, :, C, :, Q] = _by_rows(_integrate(wts.w_td, dp_dw))


def expansion_columns(problem, fields: GaussFields) -> NDArray | None:
    """d re / d (V_h, c_h), shape (n, k+1, 15, 2), for the sliding model (else None)."""
    loads = fields.loads
    if loads is None or loads.dF_dext is None:
        return None
    wp = problem.tables.weights[:, None] * problem.tables.psi
    h = fields.h
    n, k1 = fields.v.shape[0], problem.tables.order + 1
    je_ext = np.zeros((n, k1, NODE_SIZE, 2))
    df_dext = fields.cmat @ loads.dF_dext
    je_ext[:, :, X, :] = -np.einsum("ga,egik->eaik", wp, h[..., None] * df_dext)
    for i in loads.moment_rows:
        je_ext[:, :, Q.start + i, :] = -(wp.T @ (h * loads.dM_dext[..., i, :]))
    return je_ext


def element_jacobian(problem, fields: GaussFields) -> NDArray:
    """Exact element Jacobian d re / d ye, shape (n, k+1, 15, k+1, 15)."""
    k1 = problem.tables.order + 1
    je = np.zeros((fields.v.shape[0], k1, NODE_SIZE, k1, NODE_SIZE))
    wts = _Weights.of(problem.tables)
    _newton_blocks(je, problem, fields, wts)
    _euler_blocks(je, problem, fields, wts)
    _poisson_blocks(je, fields, wts)
    return je


def element_terms(problem, model: AeroModel, ye: NDArray, lengths: NDArray, expansion: dict | None, *,
                  jacobian: bool):  # fmt: skip
    """Residual (and Jacobian) contributions of a batch of elements.

    Parameters
    ----------
    problem : Problem
    model : AeroModel - at the current continuation scale.
    ye : ndarray, shape (n, k+1, 15) - nodal values of the elements.
    lengths : ndarray, shape (n,) - element lengths, s.
    expansion : dict of (n, ...) arrays or None - sliding expansion point per element.
    jacobian : also return the element Jacobian and the expansion-point columns.

    Returns
    -------
    re : (n, k+1, 15); je : (n, k+1, 15, k+1, 15) or None;
    je_ext : (n, k+1, 15, 2) or None - d re / d (V_h, c_h) for the sliding model.
    """
    fields = gauss_fields(problem.tables, model, ye, lengths, expansion)
    re = element_residual(problem, fields)
    if not jacobian:
        return re, None, None
    return re, element_jacobian(problem, fields), expansion_columns(problem, fields)
