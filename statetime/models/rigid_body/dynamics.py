"""The despun equations of motion (docs/formulation.md, section 2), shared physics.

    m v' = C F_D + m g_N
    I w' = M_D - w x (I w + I1 spin_rate d1)
    C'   = C [w x]

:func:`point_law` is their one statement at a point, compiled, with its derivatives
(:func:`point_law_derivatives`): the state-time kernels evaluate it at every Gauss point
(:mod:`statetime.fem.rigid_body.gauss`) and :func:`despun_derivative`, the time-marching references' right-hand
side, at every step (integrators call it hundreds of thousands of times with a single 18-vector, and
NumPy's per-call overhead on 3-vectors would cost far more than the arithmetic). The loads come from
:func:`statetime.models.rigid_body.aero.loads_at`, the same point form for every solver.
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.models.rigid_body.aero import (
    DQ_ROWS,
    LAW_SIZE,
    LOAD_DF_DC,
    LOAD_DF_DV,
    LOAD_DM_DC,
    LOAD_DM_DV,
    LOAD_F,
    LOAD_M,
    LOADS_SIZE,
    AeroModel,
    loads_at,
)
from statetime.models.rigid_body.state import Y_C, Y_SIZE, Y_V, Y_W, Y_X


def gravity_vector(gravity: float) -> NDArray:
    """g_N = (-g, 0, 0), m/s^2, for the magnitude ``gravity`` (m/s^2) along -n1."""
    return np.array([-gravity, 0.0, 0.0])


@numba.njit(cache=True, nogil=True)
def point_law(
    om, cq, mass, inertia, spin, gravity, has_loads, force, moment, wx, hv, gyro, f, poisson
):  # pragma: no cover
    """The rigid-body law at one point, the one statement that both formulations' kernels
    (statetime.fem.rigid_body.gauss) and the marching right-hand side (:func:`despun_derivative`) evaluate: from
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


@numba.njit(cache=True, inline="always")
def despun_derivative(y, craft, law, point, k, active, sliding, loads, work, out):  # pragma: no cover
    """d/dt of y = (x, v, C row-major, w) (the marching state, :mod:`statetime.models.rigid_body.state`) into ``out``
    (18,), from :func:`point_law`: v' = f / m, w' = -gyro / I, C' = -poisson. ``craft``: mass (kg),
    inertia (3,), spin rate (rad/s), g_N (3,) (:data:`KernelCraft`); ``law``, ``point``, ``k``, ``sliding``
    as :func:`statetime.models.rigid_body.aero.loads_at` takes them (``active`` False: no loads); ``loads``
    (LOADS_SIZE) and ``work`` (:func:`marching_workspace`) scratch."""
    mass, inertia, spin, gravity = craft
    om, cq, wx, hv, gyro, f, poisson, scratch, coef = work
    for i in range(3):
        om[i] = y[Y_W.start + i]
    for r in range(9):
        cq[r] = y[Y_C.start + r]
    if active:
        v0 = Y_V.start
        loads_at(y[v0], y[v0 + 1], y[v0 + 2], cq[0], law, point, k, sliding, False, scratch, coef, loads)
    point_law(om, cq, mass, inertia, spin, gravity, active, loads[LOAD_F : LOAD_F + 3], loads[LOAD_M : LOAD_M + 3],
              wx, hv, gyro, f, poisson)  # fmt: skip
    for i in range(3):
        out[Y_X.start + i] = y[Y_V.start + i]
        out[Y_V.start + i] = f[i] / mass
        out[Y_W.start + i] = -gyro[i] / inertia[i]
    for r in range(9):
        out[Y_C.start + r] = -poisson[r]


@numba.njit(cache=True)
def marching_workspace():  # pragma: no cover
    """The scratch arrays of :func:`despun_derivative`."""
    return (np.empty(3), np.empty(9), np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(3), np.empty(9),
            np.empty((DQ_ROWS, 3)), np.empty(LAW_SIZE))  # fmt: skip


# the craft's constants as the point law takes them (numba passes a named tuple as one typed argument):
# mass (kg), principal inertia (3,) (kg m^2), spin rate (rad/s), g_N (3,) (m/s^2)
KernelCraft = namedtuple("KernelCraft", "mass inertia spin gravity")


class DespunRHS:
    """The right-hand side f(t, y) of the despun equations for SciPy's integrators.

    While the model slides, set each interval's expansion point with :meth:`set_expansion`.
    """

    def __init__(self, scenario, model: AeroModel) -> None:
        craft = scenario.craft
        self.craft = KernelCraft(float(craft.mass), np.asarray(craft.inertia, dtype=float), float(craft.spin_rate),
                           gravity_vector(scenario.environment.gravity))  # fmt: skip
        self.aero = model.point_loads()  # its law, K and expansion point are what despun_derivative reads
        self.loads = np.zeros(LOADS_SIZE)
        self.work = marching_workspace()

    def set_expansion(self, v_h: NDArray, c_h: float) -> None:
        """The sliding expansion point (v_h (3) in N, C11) of the current interval."""
        self.aero.set_expansion(v_h, c_h)

    def kernel_args(self) -> tuple:
        """What :func:`despun_derivative` takes after the state, for a compiled marcher: (craft, law,
        expansion point, K, active, sliding, loads, work); read again after :meth:`set_expansion`."""
        a = self.aero
        return (self.craft, a.law, a.point, a.k, bool(a.active), bool(a.sliding), self.loads, self.work)

    def __call__(self, t: float, y: NDArray) -> NDArray:
        out = np.empty(Y_SIZE)
        a = self.aero
        despun_derivative(y, self.craft, a.law, a.point, a.k, a.active, a.sliding, self.loads, self.work, out)
        return out


@numba.njit(cache=True, nogil=True)
def despun_linearization(ys, craft, law, points, point_of, k, active, sliding, f_out, a_out):  # pragma: no cover
    """The right-hand side and its Jacobian at many marching states: f(y) (:func:`despun_derivative`, the one
    law) into ``f_out`` (n, 18) and df/dy into ``a_out`` (n, 18, 18), for states ``ys`` (n, 18). ``points``
    (P + 1, POINT_SIZE): the sliding expansion points, row ``point_of[n]`` at state n (held fixed: the
    derivative is the marching law's at a given expansion point); the other arguments as
    :func:`despun_derivative` takes them. The Jacobian is written from the law's terms (v' = (m g + C F_D) / m,
    w' = -(w x h - M_D) / I, C' = C [w x]) and tested against differences of :func:`despun_derivative`."""
    mass, inertia, spin, gravity = craft
    work = marching_workspace()
    cq, wx, hv = work[1], work[2], work[3]
    loads, dq, coef = np.zeros(LOADS_SIZE), np.zeros((DQ_ROWS, 3)), np.zeros(LAW_SIZE)
    for n in range(ys.shape[0]):
        y, a = ys[n], a_out[n]
        point = points[point_of[n]]
        despun_derivative(y, craft, law, point, k, active, sliding, loads, work, f_out[n])
        a[:, :] = 0.0
        for i in range(3):
            a[Y_X.start + i, Y_V.start + i] = 1.0
        # Euler: d(-gyro / I) / dw, gyro = w x h, h = I w + I1 s d1
        for i in range(3):
            for j in range(3):
                a[Y_W.start + i, Y_W.start + j] = -wx[i, j] * inertia[j] / inertia[i]
        a[Y_W.start + 0, Y_W.start + 1] -= hv[2] / inertia[0]
        a[Y_W.start + 0, Y_W.start + 2] += hv[1] / inertia[0]
        a[Y_W.start + 1, Y_W.start + 0] += hv[2] / inertia[1]
        a[Y_W.start + 1, Y_W.start + 2] -= hv[0] / inertia[1]
        a[Y_W.start + 2, Y_W.start + 0] -= hv[1] / inertia[2]
        a[Y_W.start + 2, Y_W.start + 1] += hv[0] / inertia[2]
        # Poisson: (C [w x])_ic = sum_j C_ij [w x]_jc, [w x]_jc = -eps_jcl w_l
        for i in range(3):
            for c in range(3):
                row = Y_C.start + 3 * i + c
                for j in range(3):
                    a[row, Y_C.start + 3 * i + j] = wx[j, c]
                c1, c2 = (c + 1) % 3, (c + 2) % 3
                # cyclic c, c1, c2: [w x]_(c1, c) = w_c2 and [w x]_(c2, c) = -w_c1
                a[row, Y_W.start + c2] += cq[3 * i + c1]
                a[row, Y_W.start + c1] -= cq[3 * i + c2]
        if active:
            v0 = Y_V.start
            loads_at(y[v0], y[v0 + 1], y[v0 + 2], cq[0], law, point, k, sliding, True, dq, coef, loads)
            for i in range(3):
                for j in range(3):
                    a[Y_V.start + i, Y_C.start + 3 * i + j] += loads[LOAD_F + j] / mass
                    a[Y_W.start + i, Y_V.start + j] += loads[LOAD_DM_DV + 3 * i + j] / inertia[i]
                    for m in range(3):
                        a[Y_V.start + i, Y_V.start + m] += cq[3 * i + j] * loads[LOAD_DF_DV + 3 * j + m] / mass
                    a[Y_V.start + i, Y_C.start] += cq[3 * i + j] * loads[LOAD_DF_DC + j] / mass
                a[Y_W.start + i, Y_C.start] += loads[LOAD_DM_DC + i] / inertia[i]
