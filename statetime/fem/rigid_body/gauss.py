"""The rigid-body law at a Gauss point, written once and specialised per formulation at compile time.

At each Gauss point of an element both formulations evaluate the same law (docs/formulation.md,
section 2): from the velocity v, the despun rates w and the attitude C at the point, the loads
(:func:`statetime.models.rigid_body.aero.loads_at`), the Newton force f = m g_N + C F_D, the Euler term
w x (I w + I1 s d1) - M_D and the Poisson term -C [w x] (:func:`point_law`), and their derivatives
(:func:`point_law_derivatives`). They differ in where the fields live and how they are tested:

- cG: v = x' and w = q' are derivatives of the nodal (x, q), tested by psi_a and (the linear
  "stiffness" parts) by psi_a'; C' enters the Poisson rows at the point; rows X (Newton), Q (Euler),
  C (Poisson); element e's own nodes are its slots 0..k.
- dG: v and w are nodal unknowns of their own, tested by phi_a; the kinematics rows x' - v at X,
  Newton at V, Euler at W, Poisson at C; slot 0 is the upwind node, the own nodes 1..k+1.

:func:`gauss_point_integrator` closes over a formulation's :class:`Layout` and returns one compiled
function that adds every Gauss point's residual and Jacobian of one element: the offsets are
constants to numba, so each formulation's kernel gets its own specialised loop from the one source
(a shared loop with the offsets as arguments measured 2x slower in the cG kernel). The time-marching
references integrate the same :func:`point_law` (:func:`statetime.models.rigid_body.dynamics.despun_derivative`).
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np

from statetime.models.frames import cross_matrix
from statetime.models.rigid_body.aero import (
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
    loads_at,
)  # fmt: skip
from statetime.models.rigid_body.dynamics import KernelCraft, point_law, point_law_derivatives  # noqa: F401 (KernelCraft: the kernels')
from statetime.models.rigid_body.state import C11, C

GENERATORS = cross_matrix(np.eye(3))  # E_k = [e_k x], shape (3, 3, 3)
MOMENT_ROWS_ARRAY = np.array(MOMENT_ROWS, dtype=np.int64)  # the components of M_D that can be non-zero

# What the kernels take, packed and named (numba passes a named tuple as one typed argument):
# the element tables at the Gauss points: weights (G,), the own nodes' basis ``value`` and its d/dxi
# ``deriv`` (G, k+1), the Poisson rows' tests (G, k+1); with rates that are derivatives, the exact
# element matrices of the linear terms, INT psi_a' psi_b' ``stiffness`` and INT tau_a psi_b'
# ``time_derivative`` (k+1, k+1) (else unused); and E_k = [e_k x];
KernelTables = namedtuple("KernelTables", "weights value deriv poisson_tests stiffness time_derivative generators")
# the loads: active, sliding, the rows of M_D that can be non-zero, the packed law, K (3,),
# the expansion points (n, POINT_SIZE) (one row of zeros when not sliding).
KernelAero = namedtuple("KernelAero", "active sliding moment_rows law k point")

# Where a formulation keeps its fields and equations (slots of a node, statetime.models.rigid_body.state), and how it
# reads and tests them:
#   newton, euler, poisson - the rows of the three laws; kinematics - the rows of x' - v (-1: none);
#   velocity, rate - the columns of v and w (cG: x and q, whose derivatives they are);
#   own - the slot of an element's first own node; rates_are_derivatives - v, w (and C') are the
#   derivatives of the nodal fields: the Newton and Euler rows carry the psi_a' tests (the second-order
#   form) and their linear terms' Jacobian is the element matrices'; clears - the integrator zeroes an
#   element's terms first (False: the formulation's kernel has written its own terms already).
Layout = namedtuple("Layout", "newton euler poisson kinematics velocity rate own rates_are_derivatives clears")


def point_inputs(problem, model, points) -> tuple[KernelCraft, KernelAero]:
    """The craft and the loads as the integrator takes them, for ``problem`` with ``model`` (at its
    continuation scale); ``points`` (n, POINT_SIZE): each element's sliding expansion point, or None."""
    sliding = model.sliding_active
    point = np.ascontiguousarray(points, dtype=float) if sliding else np.zeros((1, POINT_SIZE))
    craft = KernelCraft(float(problem.mass), problem.inertia, float(problem.spin_rate), problem.gravity)
    aero = KernelAero(model.active, sliding, MOMENT_ROWS_ARRAY, model.law.packed, np.asarray(model.k, dtype=float),
                      point)  # fmt: skip
    return craft, aero


@numba.njit(cache=True, nogil=True)
def workspace(k1):  # pragma: no cover
    """The scratch arrays of :func:`gauss_point_integrator`'s function for elements of k1 nodes."""
    loads = np.zeros(LOADS_SIZE)  # loads_at's output, and views of its parts
    views = (loads[LOAD_F : LOAD_F + 3], loads[LOAD_M : LOAD_M + 3], loads[LOAD_DF_DC : LOAD_DF_DC + 3],
             loads[LOAD_DM_DC : LOAD_DM_DC + 3], loads[LOAD_DF_DV : LOAD_DF_DV + 9].reshape(3, 3),
             loads[LOAD_DM_DV : LOAD_DM_DV + 9].reshape(3, 3), loads[LOAD_DF_DEXT : LOAD_DF_DEXT + 6].reshape(3, 2),
             loads[LOAD_DM_DEXT : LOAD_DM_DEXT + 6].reshape(3, 2))  # fmt: skip
    point = (np.empty(3), np.empty(3), np.empty(9), np.empty(9), np.empty(3), np.empty(3), np.empty(3), np.empty(9))
    derivatives = (np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty((9, 3)),
                   np.empty((3, 2)))  # fmt: skip
    weights = (np.empty(k1), np.empty(k1))
    return loads, views, point, derivatives, weights, np.zeros((DQ_ROWS, 3)), np.zeros(LAW_SIZE)


def gauss_point_integrator(layout: Layout, jacobian: bool):
    """The compiled function ``integrate(tables, craft, aero, ye, h, re, je, je_ext)`` that adds the
    Gauss-point terms of n elements of lengths h (n,) to their residuals ``re`` (n, slots, n_s) and,
    with ``jacobian``, Jacobians ``je`` (n, slots, n_s, slots, n_s) and sliding columns ``je_ext``
    (n, slots, n_s, 2), from the nodal values ``ye`` (n, slots, n_s); ``tables`` :data:`KernelTables`,
    ``craft`` :data:`KernelCraft`, ``aero`` :data:`KernelAero`. Specialised for ``layout`` and for
    ``jacobian`` (a residual-only loop without the Jacobian's code runs 25 % faster). It runs the
    element loop itself: unpacking its packed arguments once per element cost a third of the residual."""
    newton, euler, poisson_row, kinematics = layout.newton, layout.euler, layout.poisson, layout.kinematics
    vel, rate, own, derivatives = layout.velocity, layout.rate, layout.own, layout.rates_are_derivatives
    clears, c0, want_jac = layout.clears, C.start, jacobian

    @numba.njit(cache=True, nogil=True)
    def integrate(tables, craft, aero, ye, h, re, je, je_ext):  # pragma: no cover
        w, value, deriv, poisson_tests, stiffness, time_derivative, gens = tables
        mass, inertia, spin, gravity = craft
        has_loads, has_ext, moment_rows, law, k_aero, point = aero
        loads, views, at_point, dpoint, weights, scratch, coef = workspace(value.shape[1])
        force, moment, df_dc, dm_dc, df_dv, dm_dv, df_dext, dm_dext = views
        v, om, cq, cd, f, gyro, hv, poisson = at_point
        wx, dg_dw, cdf, dfc, dp_dw, cdext = dpoint
        t_rate, t_pois = weights  # the tests of the rate and the Poisson rows at the current point
        n_g, k1 = value.shape
        for e in range(ye.shape[0]):
            he = h[e]
            if clears:
                re[e] = 0.0
                if want_jac:
                    je[e] = 0.0
                    if has_ext:
                        je_ext[e] = 0.0
            for g in range(n_g):
                wg = w[g]
                for fld in range(3):  # v and w: the derivatives of x and q (cG), or nodal fields of their own
                    acc_v, acc_w = 0.0, 0.0
                    for b in range(k1):
                        shape = deriv[g, b] if derivatives else value[g, b]
                        acc_v += shape * ye[e, own + b, vel + fld]
                        acc_w += shape * ye[e, own + b, rate + fld]
                    v[fld], om[fld] = (acc_v / he, acc_w / he) if derivatives else (acc_v, acc_w)
                for fld in range(9):
                    acc_c, acc_d = 0.0, 0.0
                    if derivatives:
                        for b in range(k1):
                            acc_c += value[g, b] * ye[e, own + b, c0 + fld]
                            acc_d += deriv[g, b] * ye[e, own + b, c0 + fld]
                        cq[fld], cd[fld] = acc_c, acc_d / he
                    else:
                        for b in range(k1):
                            acc_c += value[g, b] * ye[e, own + b, c0 + fld]
                        cq[fld] = acc_c
                if has_loads:
                    loads_at(v[0], v[1], v[2], cq[0], law, point[e if has_ext else 0], k_aero, has_ext, want_jac,
                             scratch, coef, loads)  # fmt: skip
                point_law(om, cq, mass, inertia, spin, gravity, has_loads, force, moment, wx, hv, gyro, f, poisson)
                if derivatives:
                    for r in range(9):
                        poisson[r] += cd[r]  # C' - C [q' x]: cG's C' is the point's (dG's is in its element matrix)
                for a in range(k1):
                    # the tests of the rate and Poisson rows at this point (with the element length)
                    if derivatives:
                        wd, ta, pa = wg * deriv[g, a], wg * value[g, a] * he, wg * poisson_tests[g, a] * he
                        for i in range(3):  # the second-order form: - m x' psi_a' and - I q' psi_a' at the point
                            re[e, a, newton + i] += -mass * wd * v[i] - ta * f[i]
                            re[e, a, euler + i] += -wd * inertia[i] * om[i] + ta * gyro[i]
                    else:
                        ta, pa = wg * he * value[g, a], wg * he * poisson_tests[g, a]
                        for i in range(3):
                            re[e, a, newton + i] -= ta * f[i]
                            re[e, a, euler + i] += ta * gyro[i]
                            if kinematics >= 0:
                                re[e, a, kinematics + i] -= ta * v[i]
                    for r in range(9):
                        re[e, a, poisson_row + r] += pa * poisson[r]
                    if want_jac:
                        t_rate[a], t_pois[a] = ta, pa
                if not want_jac:
                    continue
                point_law_derivatives(wx, hv, cq, inertia, gens, has_loads, df_dv, df_dc, dg_dw, dp_dw, cdf, dfc)
                for a in range(k1):
                    for b in range(k1):
                        # the rate rows' weights on the rate and C columns, and the Poisson rows'
                        if derivatives:  # v = x' / h: the lengths cancel on the rate columns
                            tv, tc = wg * value[g, a] * deriv[g, b], wg * value[g, a] * value[g, b] * he
                            pv = wg * poisson_tests[g, a] * deriv[g, b]
                            pc = wg * poisson_tests[g, a] * value[g, b] * he
                        else:
                            tv = t_rate[a] * value[g, b]
                            tc, pv, pc = tv, t_pois[a] * value[g, b], t_pois[a] * value[g, b]
                        sb = own + b
                        for i in range(3):
                            if kinematics >= 0:
                                je[e, a, kinematics + i, sb, vel + i] -= tv
                            for j in range(3):
                                je[e, a, euler + i, sb, rate + j] += tv * dg_dw[i, j]
                            for p in range(3):
                                for q in range(3):
                                    je[e, a, poisson_row + 3 * i + p, sb, c0 + 3 * i + q] -= pc * wx[q, p]
                        for r in range(9):
                            for kk in range(3):
                                je[e, a, poisson_row + r, sb, rate + kk] += pv * dp_dw[r, kk]
                        if has_loads:
                            for i in range(3):
                                for j in range(3):
                                    je[e, a, newton + i, sb, vel + j] -= tv * cdf[i, j]
                                    je[e, a, newton + i, sb, c0 + 3 * i + j] -= tc * force[j]
                                je[e, a, newton + i, sb, C11] -= tc * dfc[i]
                            for i in moment_rows:
                                for j in range(3):
                                    je[e, a, euler + i, sb, vel + j] -= tv * dm_dv[i, j]
                                je[e, a, euler + i, sb, C11] -= tc * dm_dc[i]
                if has_ext:
                    for i in range(3):
                        for s in range(2):
                            acc = 0.0
                            for j in range(3):
                                acc += cq[3 * i + j] * df_dext[j, s]
                            cdext[i, s] = acc
                    for a in range(k1):
                        ta = t_rate[a]
                        for s in range(2):
                            for i in range(3):
                                je_ext[e, a, newton + i, s] -= ta * cdext[i, s]
                            for i in moment_rows:
                                je_ext[e, a, euler + i, s] -= ta * dm_dext[i, s]
            if derivatives and want_jac:  # the linear terms of the second-order form, from their exact matrices
                for a in range(k1):
                    for b in range(k1):
                        s_ab = stiffness[a, b] / he
                        for i in range(3):
                            je[e, a, newton + i, own + b, vel + i] -= mass * s_ab
                            je[e, a, euler + i, own + b, rate + i] -= inertia[i] * s_ab
                        for c in range(9):
                            je[e, a, poisson_row + c, own + b, c0 + c] += time_derivative[a, b]

    return integrate
