"""Element residuals and exact element Jacobians: one compiled loop over elements.

Per element e and local test slot a (docs/formulation.md, section 3), with tests psi_a for
Newton and Euler and the Poisson tests tau_a (Legendre or psi, see ``basis``):

    Rx[a] = - m INT x' psi_a' - INT (C F_D + m g_N) psi_a
    Rq[a] = - INT I q' psi_a' + INT (q' x (I q' + I1 s d1) - M_D) psi_a
    RC[a] =   INT (C' - C [q' x]) tau_a

The Jacobian is analytic: pointwise derivatives of the integrands with respect to
(x', q', C, C') at the Gauss points, chained to the nodal unknowns by the shape functions.
Arrays are element-first: ``Re[e, a, 15]``, ``Je[e, a, 15, b, 15]``; the 15 slots are the
named fields of :mod:`statetime.state` (rows: Newton at X, Euler at Q, Poisson at C).
The kernels do not know how their blocks are stored: that is the assembly's business.

The kernel (numba, ``nogil``) interpolates the fields at each Gauss point, evaluates the
aerodynamic loads there (:func:`statetime.physics.aero.loads_at`, the point form of every model:
its coefficient law and the loads structure) and integrates residual and Jacobian element by
element, so that no (n, G, ...) temporaries are built and nothing is scattered into the
blocks' sparse structure: per element (k = 2, one thread) about 3.5 us for residual and
Jacobian, 0.9 us for the residual alone.
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.physics.aero import (
    DQ_ROWS,
    LAW_SIZE,
    LOAD_DF_DC,
    LOAD_DF_DEXT,
    LOAD_DF_DV,
    LOAD_DM_DC,
    LOAD_DM_DEXT,
    LOAD_DM_DV,
    LOAD_F,
    LOAD_M,
    LOADS_SIZE,
    MOMENT_ROWS,
    POINT_SIZE,
    AeroModel,
    loads_at,
)  # fmt: skip
from statetime.physics.frames import cross_matrix
from statetime.state import C11, NODE_SIZE, C, Q, X

GENERATORS = cross_matrix(np.eye(3))  # E_k = [e_k x], shape (3, 3, 3)
MOMENT_ROWS_ARRAY = np.array(MOMENT_ROWS, dtype=np.int64)  # the components of M_D that can be non-zero
X0, Q0, C0 = X.start, Q.start, C.start  # the first slot of each field (statetime.state), for the compiled loops

# What the kernel takes, packed and named (numba passes a named tuple as one typed argument):
# the element tables at the Gauss points (statetime.fem.basis.ElementTables) and E_k = [e_k x];
KernelTables = namedtuple("KernelTables", "weights psi dpsi tests stiff mass_t generators")
# the craft: mass (kg), principal inertia (3,) (kg m^2), spin rate (rad/s), g_N (3,) (m/s^2);
KernelCraft = namedtuple("KernelCraft", "mass inertia spin gravity")
# the loads: active, sliding, the rows of M_D that can be non-zero, the packed law, K (3,),
# the expansion points (n, POINT_SIZE) (one row of zeros when not sliding).
KernelAero = namedtuple("KernelAero", "active sliding moment_rows law k point")


@dataclass(frozen=True)
class GaussFields:
    """What the compiled kernel takes for a batch of n elements besides the tables: nodal
    values ye (n, k+1, 15) (the kernel interpolates x', q', C and C' at the Gauss points
    itself); h (n,) the element lengths; and what the compiled loads need: ``active``,
    ``sliding``, the packed coefficient law, K (3,), the expansion points (n, POINT_SIZE)
    (one row of zeros when not sliding)."""

    ye: NDArray
    h: NDArray
    active: bool
    sliding: bool
    law: NDArray
    k: NDArray
    point: NDArray


def gauss_fields(model: AeroModel, ye: NDArray, lengths: NDArray, points: NDArray | None) -> GaussFields:
    """The kernel's inputs for elements with nodal values ``ye`` (n, k+1, 15) and lengths (n,);
    ``points`` (n, POINT_SIZE): each element's sliding expansion point, or None."""
    sliding = model.sliding_active
    point = np.ascontiguousarray(points, dtype=float) if sliding else np.zeros((1, POINT_SIZE))
    return GaussFields(ye=np.ascontiguousarray(ye, dtype=float), h=np.ascontiguousarray(lengths, dtype=float),
                       active=model.active, sliding=sliding, law=model.law.packed,
                       k=np.asarray(model.k, dtype=float), point=point)  # fmt: skip


@numba.njit(cache=True, nogil=True)
def point_law(
    om, cq, mass, inertia, spin, gravity, has_loads, force, moment, wx, hv, gyro, f, poisson
):  # pragma: no cover
    """The rigid-body law at one point, the one statement that both formulations' kernels test: from
    the despun rates om (3,), C row-major cq (9,) and the D-frame loads ``force``, ``moment`` (read
    when ``has_loads``), fill [om x] ``wx`` (3, 3), h = I om + I1 s d1 ``hv`` (3,), the Euler term
    ``gyro`` = om x h - M_D (3,), the Newton force ``f`` = m g_N + C F_D (3,) and the Poisson term
    ``poisson`` = -C [om x] (9,) (the C' part is the formulation's)."""
    o0, o1, o2 = om[0], om[1], om[2]
    wx[0, 0], wx[0, 1], wx[0, 2] = 0.0, -o2, o1
    wx[1, 0], wx[1, 1], wx[1, 2] = o2, 0.0, -o0
    wx[2, 0], wx[2, 1], wx[2, 2] = -o1, o0, 0.0
    for i in range(3):
        hv[i] = inertia[i] * om[i]
    hv[0] += inertia[0] * spin
    gyro[0] = o1 * hv[2] - o2 * hv[1]
    gyro[1] = o2 * hv[0] - o0 * hv[2]
    gyro[2] = o0 * hv[1] - o1 * hv[0]
    for i in range(3):
        acc = mass * gravity[i]
        if has_loads:
            for j in range(3):
                acc += cq[3 * i + j] * force[j]
            gyro[i] -= moment[i]
        f[i] = acc
        for col in range(3):
            acc = 0.0
            for j in range(3):
                acc -= cq[3 * i + j] * wx[j, col]
            poisson[3 * i + col] = acc


@numba.njit(cache=True, nogil=True)
def point_law_derivatives(
    wx, hv, cq, inertia, gens, has_loads, df_dv, df_dc, dg_dw, dp_dw, cdf, dfc
):  # pragma: no cover
    """The derivatives of :func:`point_law` at one point: d gyro / d om ``dg_dw`` (3, 3) (without
    the moment), d poisson / d om = -C E_k ``dp_dw`` (9, 3), and with ``has_loads`` C dF/dv ``cdf``
    (3, 3) and C dF/dC11 ``dfc`` (3,)."""
    for i in range(3):
        for j in range(3):
            dg_dw[i, j] = wx[i, j] * inertia[j]
    dg_dw[0, 1] += hv[2]
    dg_dw[0, 2] -= hv[1]
    dg_dw[1, 0] -= hv[2]
    dg_dw[1, 2] += hv[0]
    dg_dw[2, 0] += hv[1]
    dg_dw[2, 1] -= hv[0]
    for i in range(3):
        for col in range(3):
            for kk in range(3):
                acc = 0.0
                for j in range(3):
                    acc += cq[3 * i + j] * gens[kk, j, col]
                dp_dw[3 * i + col, kk] = -acc
        if has_loads:
            dfc[i] = 0.0
            for j in range(3):
                acc = 0.0
                for mm in range(3):
                    acc += cq[3 * i + mm] * df_dv[mm, j]
                cdf[i, j] = acc
                dfc[i] += cq[3 * i + j] * df_dc[j]


@numba.njit(cache=True, nogil=True)
def _kernel(tables, craft, aero, ye, h, want_jac, re, je, je_ext):  # pragma: no cover
    """Residual ``re`` (n, k+1, 15) and, with ``want_jac``, Jacobian ``je``
    (n, k+1, 15, k+1, 15) and sliding columns ``je_ext`` (n, k+1, 15, 2) of n elements,
    written in full (the outputs need not be zeroed), from nodal values ye (n, k+1, 15)
    and lengths h (n,) (x', q', C, C' interpolated at each Gauss point); ``tables``
    (:class:`KernelTables`), ``craft`` (:class:`KernelCraft`), ``aero`` (:class:`KernelAero`:
    what :func:`statetime.physics.aero.loads_at` takes). One element at a time, so every pointwise
    product stays in registers and cache; the formulas are the module docstring's,
    differentiated by hand."""
    w, psi, dpsi, tests, stiff, mass_t, gens = tables
    mass, inertia, spin, gravity = craft
    has_loads, has_ext, moment_rows, law, k_aero, point = aero
    n, n_g = ye.shape[0], psi.shape[0]
    k1 = psi.shape[1]
    v, om, cq, cd = np.empty(3), np.empty(3), np.empty(9), np.empty(9)  # at the current Gauss point
    wx = np.empty((3, 3))  # [om x]
    dg_dw = np.empty((3, 3))
    cdf = np.empty((3, 3))
    dfc = np.empty(3)
    dp_dw = np.empty((9, 3))
    f = np.empty(3)
    gyro = np.empty(3)
    hv = np.empty(3)
    poisson = np.empty(9)
    cdext = np.empty((3, 2))
    scratch, coef = np.zeros((DQ_ROWS, 3)), np.zeros(LAW_SIZE)
    loads = np.zeros(LOADS_SIZE)  # loads_at's output, and views of its parts
    force, moment = loads[LOAD_F : LOAD_F + 3], loads[LOAD_M : LOAD_M + 3]
    df_dc, dm_dc = loads[LOAD_DF_DC : LOAD_DF_DC + 3], loads[LOAD_DM_DC : LOAD_DM_DC + 3]
    df_dv, dm_dv = loads[LOAD_DF_DV : LOAD_DF_DV + 9].reshape(3, 3), loads[LOAD_DM_DV : LOAD_DM_DV + 9].reshape(3, 3)
    df_dext = loads[LOAD_DF_DEXT : LOAD_DF_DEXT + 6].reshape(3, 2)
    dm_dext = loads[LOAD_DM_DEXT : LOAD_DM_DEXT + 6].reshape(3, 2)
    for e in range(n):
        he = h[e]
        re[e] = 0.0
        if want_jac:
            je[e] = 0.0
            if has_ext:
                je_ext[e] = 0.0
        for g in range(n_g):
            wg = w[g]
            for fld in range(3):
                acc_v, acc_w = 0.0, 0.0
                for b in range(k1):
                    acc_v += dpsi[g, b] * ye[e, b, X0 + fld]
                    acc_w += dpsi[g, b] * ye[e, b, Q0 + fld]
                v[fld], om[fld] = acc_v / he, acc_w / he
            for fld in range(9):
                acc_c, acc_d = 0.0, 0.0
                for b in range(k1):
                    acc_c += psi[g, b] * ye[e, b, C0 + fld]
                    acc_d += dpsi[g, b] * ye[e, b, C0 + fld]
                cq[fld], cd[fld] = acc_c, acc_d / he
            if has_loads:
                loads_at(v[0], v[1], v[2], cq[0], law, point[e if has_ext else 0], k_aero, has_ext, want_jac, scratch,
                         coef, loads)  # fmt: skip
            point_law(om, cq, mass, inertia, spin, gravity, has_loads, force, moment, wx, hv, gyro, f, poisson)
            for r in range(9):
                poisson[r] += cd[r]  # C' - C [q' x]
            for a in range(k1):
                wd, wp, wt = wg * dpsi[g, a], wg * psi[g, a] * he, wg * tests[g, a] * he
                for i in range(3):
                    re[e, a, X0 + i] += -mass * wd * v[i] - wp * f[i]
                    re[e, a, Q0 + i] += -wd * inertia[i] * om[i] + wp * gyro[i]
                for r in range(9):
                    re[e, a, C0 + r] += wt * poisson[r]
            if not want_jac:
                continue
            # pointwise derivatives: d gyro / d om; C dF/dv, C dF/dc; d poisson / d om = -C E_k
            point_law_derivatives(wx, hv, cq, inertia, gens, has_loads, df_dv, df_dc, dg_dw, dp_dw, cdf, dfc)
            for a in range(k1):
                for b in range(k1):
                    pd = wg * psi[g, a] * dpsi[g, b]
                    pp = wg * psi[g, a] * psi[g, b] * he
                    td = wg * tests[g, a] * dpsi[g, b]
                    tp = wg * tests[g, a] * psi[g, b] * he
                    for i in range(3):
                        for j in range(3):
                            je[e, a, Q0 + i, b, Q0 + j] += pd * dg_dw[i, j]
                        for p in range(3):
                            for q in range(3):
                                je[e, a, C0 + 3 * i + p, b, C0 + 3 * i + q] -= tp * wx[q, p]
                    for r in range(9):
                        for kk in range(3):
                            je[e, a, C0 + r, b, Q0 + kk] += td * dp_dw[r, kk]
                    if has_loads:
                        for i in range(3):
                            for j in range(3):
                                je[e, a, X0 + i, b, X0 + j] -= pd * cdf[i, j]
                                je[e, a, X0 + i, b, C0 + 3 * i + j] -= pp * force[j]
                            je[e, a, X0 + i, b, C11] -= pp * dfc[i]
                        for i in moment_rows:
                            for j in range(3):
                                je[e, a, Q0 + i, b, X0 + j] -= pd * dm_dv[i, j]
                            je[e, a, Q0 + i, b, C11] -= pp * dm_dc[i]
            if has_ext:
                for i in range(3):
                    for s in range(2):
                        acc = 0.0
                        for j in range(3):
                            acc += cq[3 * i + j] * df_dext[j, s]
                        cdext[i, s] = acc
                for a in range(k1):
                    wp = wg * psi[g, a] * he
                    for s in range(2):
                        for i in range(3):
                            je_ext[e, a, X0 + i, s] -= wp * cdext[i, s]
                        for i in moment_rows:
                            je_ext[e, a, Q0 + i, s] -= wp * dm_dext[i, s]
        if want_jac:
            for a in range(k1):
                for b in range(k1):
                    s_ab = stiff[a, b] / he
                    for i in range(3):
                        je[e, a, X0 + i, b, X0 + i] -= mass * s_ab
                        je[e, a, Q0 + i, b, Q0 + i] -= inertia[i] * s_ab
                    for c in range(9):
                        je[e, a, C0 + c, b, C0 + c] += mass_t[a, b]


def _run_kernel(problem, fields: GaussFields, *, jacobian: bool):
    """Call :func:`_kernel` on a batch; returns (re, je or None, je_ext or None)."""
    tb = problem.tables
    n, k1 = fields.ye.shape[0], tb.order + 1
    has_ext = fields.sliding
    re = np.empty((n, k1, NODE_SIZE))
    je = np.empty((n, k1, NODE_SIZE, k1, NODE_SIZE) if jacobian else (1, 1, 1, 1, 1))
    je_ext = np.empty((n, k1, NODE_SIZE, 2) if jacobian and has_ext else (1, 1, 1, 1))
    tables = KernelTables(tb.weights, tb.psi, tb.dpsi, tb.tests, tb.stiff, tb.mass_t, GENERATORS)
    craft = KernelCraft(float(problem.mass), problem.inertia, float(problem.spin_rate), problem.gravity)
    aero = KernelAero(fields.active, has_ext, MOMENT_ROWS_ARRAY, fields.law, fields.k, fields.point)
    _kernel(tables, craft, aero, fields.ye, fields.h, jacobian, re, je, je_ext)
    if not jacobian:
        return re, None, None
    return re, je, je_ext if has_ext else None


def element_terms(problem, model: AeroModel, ye: NDArray, lengths: NDArray, points: NDArray | None, *,
                  jacobian: bool):  # fmt: skip
    """Residual (and Jacobian) contributions of a batch of elements.

    Parameters
    ----------
    problem : Problem
    model : AeroModel - at the current continuation scale.
    ye : ndarray, shape (n, k+1, 15) - nodal values of the elements.
    lengths : ndarray, shape (n,) - element lengths, s.
    points : ndarray, shape (n, POINT_SIZE), or None - sliding expansion point per element.
    jacobian : also return the element Jacobian and the expansion-point columns.

    Returns
    -------
    re : (n, k+1, 15); je : (n, k+1, 15, k+1, 15) or None;
    je_ext : (n, k+1, 15, 2) or None - d re / d (V_h, c_h) for the sliding model.
    """
    fields = gauss_fields(model, ye, lengths, points)
    return _run_kernel(problem, fields, jacobian=jacobian)
