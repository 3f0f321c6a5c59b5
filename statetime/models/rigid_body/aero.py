"""The aerodynamic models that every solver is handed (docs/formulation.md, section 2).

A model is two things, each written once, in compiled point form:

- its **coefficient law** c -> (cL, cD, cM)(c), c = C11 = cos(alpha), with its first and second
  derivatives: a piecewise cubic polynomial in c (:class:`CoefficientLaw`, evaluated by
  :func:`law_at`). The paper's quadratic fits are one piece; a table is a C1 cubic spline
  through its rows, continued linearly outside them. A law is built from the scenario by the
  builder registered in :data:`MODELS`.
- the **loads structure**, the same for every law (:func:`loads_at`): with V = |v|,

      Q = (L, D, M) = K V^2 f(c),  K = (rho S / 2, rho S / 2, rho S l / 2),
      F_D = (-D, -L, 0),  M_D = (0, 0, M),

  exact, or (the paper's sliding linearisation) replaced by its first-order Taylor expansion
  in (V, c) about each interval's expansion point (:func:`expansion_at`).

Every other form is derived from these two: the vectorised ones (:meth:`CoefficientLaw.__call__`,
:meth:`AeroModel.loads`, :meth:`AeroModel.quantities`, :meth:`AeroModel.expansion_values`) are
compiled loops over them, the state-time kernels (:mod:`statetime.fem.rigid_body.element`) and the
despun right-hand side of the marching references (:mod:`statetime.models.rigid_body.dynamics`) call them point
by point, and Exudyn's load functions call :meth:`AeroModel.point_loads`. A new law is one
builder returning a :class:`CoefficientLaw` and one line in :data:`MODELS`; no solver changes.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.running.plugins import PluginError, plugins

TINY_SPEED = 1e-300  # guards v / |v| at rest (the sliding model's only non-smooth point)
# F_D = FORCE_MAP @ (L, D, M) and M_D = MOMENT_MAP @ (L, D, M): drag against d1, lift
# against d2, pitching moment about d3.
FORCE_MAP = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
MOMENT_MAP = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
MOMENT_ROWS = tuple(int(i) for i in np.flatnonzero(MOMENT_MAP.any(axis=1)))  # components of M_D that can be non-zero
# Validity of the paper's quadratic fits: near-axial ascent. Its coefficients are fitted for
# small angles of attack; at C11 = 0.5 (60 degrees) the lift law already reverses sign, so
# beyond it the model is an extrapolation. Every model is incompressible: 0.3 Mach at sea level.
MIN_AXIAL_COSINE = 0.5
MAX_SPEED = 100.0  # m/s
MIN_TABLE_ROWS = 4  # a not-a-knot cubic spline needs four points (and then reproduces cubics exactly)

# -- named layouts of the compiled forms (the same names index the NumPy views)
# A coefficient law packed into one float vector: [m, knots (m - 1), origins (m), poly (m x 3 x 4)]
# with m pieces; piece i holds, for lift, drag and moment, the coefficients of the powers
# 0..3 of (c - origins[i]), and covers knots[i - 1] <= c < knots[i].
LAW_POWERS = 4
# The three coefficient laws at a point: f (3), f' (3), f'' (3).
LAW_F, LAW_DF, LAW_D2F, LAW_SIZE = 0, 3, 6, 9
# A sliding expansion point: V_h, c_h, then Q and its derivatives in (V, c) at (V_h, c_h), 3 each.
POINT_V, POINT_C, POINT_Q, POINT_QV, POINT_QC, POINT_QVV, POINT_QVC, POINT_QCC, POINT_SIZE = (
    0,
    1,
    2,
    5,
    8,
    11,
    14,
    17,
    20,
)
# The output of loads_at: F_D (3), M_D (3), dF/dv (3 x 3, row-major), dF/dc (3), dM/dv (3 x 3),
# dM/dc (3), dF/d(V_h, c_h) (3 x 2), dM/d(V_h, c_h) (3 x 2), Q = (L, D, M) (3).
LOAD_F, LOAD_M, LOAD_DF_DV, LOAD_DF_DC, LOAD_DM_DV, LOAD_DM_DC = 0, 3, 6, 15, 18, 27
LOAD_DF_DEXT, LOAD_DM_DEXT, LOAD_Q, LOADS_SIZE = 30, 36, 42, 45
# The rows of loads_at's workspace dq (7, 3): Q, dQ/dv (3 rows, one per Q component), dQ/dc,
# dQ/dV_h, dQ/dc_h.
DQ_Q, DQ_DV, DQ_DC, DQ_DVH, DQ_DCH, DQ_ROWS = 0, 1, 4, 5, 6, 7
SLIDING_SIZE = 2  # the sliding unknowns of an interval: the expansion point's increments (dV_h, dc_h)


@numba.njit(cache=True, nogil=True)
def law_at(c, law, out):  # pragma: no cover
    """f, f', f'' of the three coefficient laws at C11 = ``c`` into ``out`` (LAW_SIZE), from a
    packed law (the layout above): the one evaluation of every law."""
    m = int(law[0])
    lo, hi = 0, m - 1  # the piece: how many knots lie at or below c
    while lo < hi:
        mid = (lo + hi) // 2
        if c >= law[1 + mid]:
            lo = mid + 1
        else:
            hi = mid
    x = c - law[m + lo]
    base = 2 * m + 3 * LAW_POWERS * lo
    for i in range(3):
        a0, a1, a2, a3 = law[base + 4 * i], law[base + 4 * i + 1], law[base + 4 * i + 2], law[base + 4 * i + 3]
        # power form, in the order the quadratic laws have always been summed (a3 = 0 adds an exact zero)
        out[LAW_F + i] = a0 + a1 * x + a2 * x * x + a3 * x * x * x
        out[LAW_DF + i] = a1 + 2.0 * a2 * x + 3.0 * a3 * x * x
        out[LAW_D2F + i] = 2.0 * a2 + 6.0 * a3 * x


@numba.njit(cache=True, nogil=True)
def expansion_at(v0, v1, v2, c, law, k, coef, out):  # pragma: no cover
    """The sliding expansion point at velocity (v0, v1, v2) and C11 = c into ``out``
    (POINT_SIZE): V_h, c_h and Q, Q_V, Q_c, Q_VV, Q_Vc, Q_cc there. ``coef`` (LAW_SIZE) workspace."""
    speed = np.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    law_at(c, law, coef)
    out[POINT_V], out[POINT_C] = speed, c
    for i in range(3):
        f, df, d2f = coef[LAW_F + i], coef[LAW_DF + i], coef[LAW_D2F + i]
        out[POINT_Q + i] = k[i] * speed * speed * f
        out[POINT_QV + i] = 2.0 * k[i] * speed * f
        out[POINT_QC + i] = k[i] * speed * speed * df
        out[POINT_QVV + i] = 2.0 * k[i] * f
        out[POINT_QVC + i] = 2.0 * k[i] * speed * df
        out[POINT_QCC + i] = k[i] * speed * speed * d2f


@numba.njit(cache=True, nogil=True, inline="always")
def _to_frame(i, q):  # pragma: no cover
    """Component i of F_D = FORCE_MAP q and of M_D = MOMENT_MAP q, for q = (L, D, M) or one of its
    derivatives (3,)."""
    force, moment = 0.0, 0.0
    for j in range(3):
        force += FORCE_MAP[i, j] * q[j]
        moment += MOMENT_MAP[i, j] * q[j]
    return force, moment


@numba.njit(cache=True, nogil=True)
def loads_at(v0, v1, v2, c, law, point, k, sliding, derivatives, dq, coef, out):  # pragma: no cover
    """D-frame loads and, with ``derivatives``, their derivatives at one point, into ``out``
    (LOADS_SIZE, the LOAD_* layout). Inputs: the velocity (v0, v1, v2) in N and C11 = c; the
    packed law; ``point`` (POINT_SIZE) the expansion point (read only when ``sliding``); K (3,);
    workspaces ``dq`` (DQ_ROWS, 3) and ``coef`` (LAW_SIZE). The sliding columns are written
    only when sliding. Scalars and a few arrays, no allocation: this runs at every Gauss point
    of every element in every Newton step, and each array argument of a compiled call costs
    more than the arithmetic here."""
    speed2 = v0 * v0 + v1 * v1 + v2 * v2
    if sliding:
        speed = np.sqrt(speed2)
        dv, dc = speed - point[POINT_V], c - point[POINT_C]
        inv = 1.0 / max(speed, TINY_SPEED)
        for i in range(3):
            q_v, q_c = point[POINT_QV + i], point[POINT_QC + i]
            dq[DQ_Q, i] = point[POINT_Q + i] + q_v * dv + q_c * dc
            if derivatives:
                dq[DQ_DV + i, 0], dq[DQ_DV + i, 1], dq[DQ_DV + i, 2] = q_v * v0 * inv, q_v * v1 * inv, q_v * v2 * inv
                dq[DQ_DC, i] = q_c
                dq[DQ_DVH, i] = point[POINT_QVV + i] * dv + point[POINT_QVC + i] * dc
                dq[DQ_DCH, i] = point[POINT_QVC + i] * dv + point[POINT_QCC + i] * dc
    else:
        law_at(c, law, coef)
        for i in range(3):
            kf = k[i] * coef[LAW_F + i]
            dq[DQ_Q, i] = kf * speed2
            if derivatives:
                dq[DQ_DV + i, 0], dq[DQ_DV + i, 1], dq[DQ_DV + i, 2] = 2.0 * kf * v0, 2.0 * kf * v1, 2.0 * kf * v2
                dq[DQ_DC, i] = k[i] * speed2 * coef[LAW_DF + i]
    for i in range(3):
        out[LOAD_Q + i] = dq[DQ_Q, i]
        out[LOAD_F + i], out[LOAD_M + i] = _to_frame(i, dq[DQ_Q])
        if not derivatives:
            continue
        out[LOAD_DF_DC + i], out[LOAD_DM_DC + i] = _to_frame(i, dq[DQ_DC])
        for col in range(3):
            out[LOAD_DF_DV + 3 * i + col], out[LOAD_DM_DV + 3 * i + col] = _to_frame(i, dq[DQ_DV : DQ_DV + 3, col])
        if sliding:
            for s in range(2):
                out[LOAD_DF_DEXT + 2 * i + s], out[LOAD_DM_DEXT + 2 * i + s] = _to_frame(i, dq[DQ_DVH + s])


@numba.njit(cache=True)
def point_loads(v0, v1, v2, c, law, point, k, sliding):  # pragma: no cover
    """F_D (N) and M_D (N m), D components, at one state, as six floats: the loads of the
    marching references (no derivatives)."""
    out = np.zeros(LOADS_SIZE)
    loads_at(v0, v1, v2, c, law, point, k, sliding, False, np.zeros((DQ_ROWS, 3)), np.zeros(LAW_SIZE), out)
    return out[0], out[1], out[2], out[3], out[4], out[5]


# -- the vectorised forms: compiled loops over the point forms
@numba.njit(cache=True, nogil=True)
def _law_batch(c, law, out):  # pragma: no cover
    for n in range(c.shape[0]):
        law_at(c[n], law, out[n])


@numba.njit(cache=True, nogil=True)
def _expansion_batch(v, c, law, k, out):  # pragma: no cover
    coef = np.empty(LAW_SIZE)
    for n in range(c.shape[0]):
        expansion_at(v[n, 0], v[n, 1], v[n, 2], c[n], law, k, coef, out[n])


@numba.njit(cache=True, nogil=True)
def _loads_batch(v, c, law, points, k, sliding, derivatives, out):  # pragma: no cover
    dq, coef = np.zeros((DQ_ROWS, 3)), np.zeros(LAW_SIZE)
    for n in range(c.shape[0]):
        point = points[n if points.shape[0] > 1 else 0]
        loads_at(v[n, 0], v[n, 1], v[n, 2], c[n], law, point, k, sliding, derivatives, dq, coef, out[n])


@dataclass(frozen=True)
class CoefficientLaw:
    """cL, cD, cM as a piecewise cubic polynomial in c = C11.

    Attributes
    ----------
    knots : ndarray, shape (m - 1,) - increasing breakpoints; piece i covers knots[i-1] <= c < knots[i].
    origins : ndarray, shape (m,) - the point each piece's polynomial is expanded about.
    poly : ndarray, shape (m, 3, 4) - rows lift, drag, moment; coefficients of (c - origin)^0..3.
    valid : (float, float) - the C11 range where the law is data rather than extrapolation.
    """

    knots: NDArray
    origins: NDArray
    poly: NDArray
    valid: tuple[float, float] = (-1.0, 1.0)

    @classmethod
    def quadratic(cls, lift, drag, moment, valid: tuple[float, float] = (MIN_AXIAL_COSINE, 1.0)) -> CoefficientLaw:
        """The paper's law: each coefficient X0 + X1 c + X2 c^2 (one piece)."""
        poly = np.zeros((1, 3, LAW_POWERS))
        poly[0, :, :3] = np.array([lift, drag, moment], dtype=float)
        return cls(knots=np.zeros(0), origins=np.zeros(1), poly=poly, valid=valid)

    @classmethod
    def table(cls, c, values) -> CoefficientLaw:
        """A not-a-knot cubic spline through rows (c_i, cL_i, cD_i, cM_i) (continuous value, first
        and second derivatives, so Newton's Jacobian stays exact), continued linearly with its end
        value and slope outside [c_0, c_n]; ``valid`` is [c_0, c_n]: a flight that goes outside is
        out of the model. The spline reproduces any cubic in c, so a table sampled from the paper's
        quadratic law is that law."""
        from scipy.interpolate import CubicSpline

        c, values = np.asarray(c, dtype=float), np.asarray(values, dtype=float)
        spline = CubicSpline(c, values, bc_type="not-a-knot", axis=0)
        inner = np.transpose(spline.c[::-1], (1, 2, 0))  # (n, 3, 4): powers 0..3 of (c - c_i)
        ends = np.zeros((2, 3, LAW_POWERS))
        ends[0, :, 0], ends[0, :, 1] = spline(c[0]), spline(c[0], 1)
        ends[1, :, 0], ends[1, :, 1] = spline(c[-1]), spline(c[-1], 1)
        poly = np.concatenate((ends[:1], inner, ends[1:]))
        origins = np.concatenate(([c[0]], c[:-1], [c[-1]]))
        # the last row belongs to the spline (f'' continuous up to C11 = 1, vertical flight): the
        # linear continuation starts one ulp above it
        knots = np.concatenate((c[:-1], [np.nextafter(c[-1], np.inf)]))
        return cls(knots=knots, origins=origins, poly=poly, valid=(float(c[0]), float(c[-1])))

    def scaled(self, scale: float) -> CoefficientLaw:
        """The same law with every coefficient multiplied by ``scale``."""
        return dataclasses.replace(self, poly=scale * self.poly)

    @functools.cached_property
    def packed(self) -> NDArray:
        """The law as one float vector for the compiled forms (the layout at the top)."""
        m = len(self.origins)
        return np.concatenate(([float(m)], self.knots, self.origins, self.poly.ravel())).astype(float)

    def __call__(self, c: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """f, f', f'' of the three laws at C11 = c; each of shape c.shape + (3,)."""
        c = np.asarray(c, dtype=float)
        out = np.empty((c.size, LAW_SIZE))
        _law_batch(np.ascontiguousarray(c.ravel()), self.packed, out)
        out = out.reshape(c.shape + (LAW_SIZE,))
        return out[..., LAW_F : LAW_F + 3], out[..., LAW_DF : LAW_DF + 3], out[..., LAW_D2F : LAW_D2F + 3]


@dataclass(frozen=True)
class Loads:
    """D-frame aerodynamic force and moment at a batch of points, with the derivatives the
    state-time Jacobian needs. Shapes: force, moment, q (..., 3) (q = (L, D, M)); dF_dv, dM_dv
    (..., 3, 3) (d F_i / d v_j, v in N); dF_dc, dM_dc (..., 3) (d / d C11); dF_dext, dM_dext
    (..., 3, 2) or None: d / d (V_h, c_h) of the sliding expansion point."""

    q: NDArray
    force: NDArray
    moment: NDArray
    dF_dv: NDArray
    dF_dc: NDArray
    dM_dv: NDArray
    dM_dc: NDArray
    dF_dext: NDArray | None = None
    dM_dext: NDArray | None = None


@dataclass(frozen=True)
class AeroModel:
    """An aerodynamic model Q = K V^2 f(C11), Q = (L, D, M), with its coefficient law.

    Attributes
    ----------
    k : ndarray, shape (3,) - (rho S/2, rho S/2, rho S l/2), kg/m, kg/m, kg.
    law : CoefficientLaw - f(c), already multiplied by ``scale``.
    sliding : bool - the paper's sliding linearisation about each interval's start.
    scale : float - the continuation parameter that multiplies every coefficient.
    enabled : bool - False for ``model = "none"``.
    """

    k: NDArray
    law: CoefficientLaw
    sliding: bool = False
    scale: float = 1.0
    enabled: bool = True

    @classmethod
    def from_scenario(cls, scenario) -> AeroModel:
        """The model of ``scenario`` (``[aero]`` and ``[environment]``) at full scale."""
        env, aero = scenario.environment, scenario.aero
        half = 0.5 * env.air_density * env.reference_area
        k = np.array([half, half, half * env.reference_length])
        law = models()[aero.model](aero)
        return cls(k=k, law=law, sliding=aero.linearization == "sliding", enabled=aero.model != "none")

    def scaled(self, scale: float) -> AeroModel:
        """The same model with every coefficient multiplied by ``scale`` (continuation)."""
        return dataclasses.replace(self, law=self.law.scaled(scale), scale=self.scale * scale)

    @property
    def active(self) -> bool:
        """Whether the model exerts any load (false for "none" and at scale 0)."""
        return self.enabled and self.scale != 0.0

    @property
    def sliding_active(self) -> bool:
        """Whether loads depend on each interval's expansion point."""
        return self.active and self.sliding

    def expansion_values(self, v_h: NDArray, c_h: NDArray) -> NDArray:
        """Sliding expansion points (POINT_SIZE layout), shape (n, POINT_SIZE), at velocities
        v_h (n, 3) (N, m/s) and C11 values c_h (n,)."""
        v_h = np.ascontiguousarray(np.reshape(v_h, (-1, 3)), dtype=float)
        c_h = np.ascontiguousarray(np.ravel(c_h), dtype=float)
        out = np.empty((len(c_h), POINT_SIZE))
        _expansion_batch(v_h, c_h, self.law.packed, np.asarray(self.k, dtype=float), out)
        return out

    def loads(self, v: NDArray, c: NDArray, points: NDArray | None = None, *, derivatives: bool = True) -> Loads | None:
        """Loads and their derivatives at velocities v (..., 3) (N, m/s) and C11 = c (...,);
        None when the model is inactive. ``points`` (..., POINT_SIZE) or (POINT_SIZE,): each
        point's expansion point (from :meth:`expansion_values`), required when sliding."""
        if not self.active:
            return None
        v = np.asarray(v, dtype=float)
        shape = v.shape[:-1]
        flat_v = np.ascontiguousarray(v.reshape(-1, 3))
        flat_c = np.ascontiguousarray(np.broadcast_to(np.asarray(c, dtype=float), shape).ravel())
        if self.sliding:
            flat_p = np.ascontiguousarray(np.broadcast_to(points, shape + (POINT_SIZE,)).reshape(-1, POINT_SIZE))
        else:
            flat_p = np.zeros((1, POINT_SIZE))
        out = np.zeros((len(flat_c), LOADS_SIZE))
        _loads_batch(flat_v, flat_c, self.law.packed, flat_p, np.asarray(self.k, dtype=float), self.sliding,
                     derivatives, out)  # fmt: skip
        out = out.reshape(shape + (LOADS_SIZE,))

        def part(start, *tail):
            return out[..., start : start + int(np.prod(tail))].reshape(shape + tail)

        ext = (part(LOAD_DF_DEXT, 3, 2), part(LOAD_DM_DEXT, 3, 2)) if self.sliding and derivatives else (None, None)
        return Loads(q=part(LOAD_Q, 3), force=part(LOAD_F, 3), moment=part(LOAD_M, 3), dF_dv=part(LOAD_DF_DV, 3, 3),
                     dF_dc=part(LOAD_DF_DC, 3), dM_dv=part(LOAD_DM_DV, 3, 3), dM_dc=part(LOAD_DM_DC, 3),
                     dF_dext=ext[0], dM_dext=ext[1])  # fmt: skip

    def quantities(self, v: NDArray, c: NDArray, expansion: tuple[NDArray, NDArray] | None = None) -> NDArray:
        """(L, D, M) in N, N, N m, shape (..., 3): for reporting. ``expansion`` is
        (v_h (..., 3), c_h (...,)) of each point's interval when the model is sliding; ignored
        otherwise. Zero when the model is inactive."""
        v = np.asarray(v, dtype=float)
        if not self.active:
            return np.zeros(v.shape[:-1] + (3,))
        points = None
        if self.sliding:
            v_h, c_h = (np.asarray(a, dtype=float) for a in expansion)
            shape = v.shape[:-1]
            points = self.expansion_values(np.broadcast_to(v_h, shape + (3,)), np.broadcast_to(c_h, shape))
            points = points.reshape(shape + (POINT_SIZE,))
        return self.loads(v, c, points, derivatives=False).q

    def point_loads(self) -> Callable[[float, float, float, float], tuple[float, ...]]:
        """A function (vx, vy, vz, C11) -> (F1, F2, F3, M1, M2, M3) (D components, N and N m) for
        time-marching loads; while the model slides, set the current interval's expansion point
        with its ``set_expansion(v_h, c_h)``."""
        return PointLoads(self)

    def out_of_range(self, speed: NDArray, c: NDArray) -> NDArray:
        """Mask, shape (...,), of states where the model does not hold (never for an inactive
        model): C11 outside the law's ``valid`` range, or speed > MAX_SPEED."""
        speed, c = np.asarray(speed, dtype=float), np.asarray(c, dtype=float)
        if not self.enabled:
            return np.zeros(np.broadcast(speed, c).shape, dtype=bool)
        lo, hi = self.law.valid
        return ~((c >= lo) & (c <= hi) & (speed <= MAX_SPEED))

    def in_range(self, speed: float, c: float) -> bool:
        """:meth:`out_of_range`'s complement for one state, in floats (references check it per step)."""
        lo, hi = self.law.valid
        return not self.enabled or (lo <= c <= hi and speed <= MAX_SPEED)


class PointLoads:
    """F_D and M_D of a model at one state (see :meth:`AeroModel.point_loads`)."""

    def __init__(self, model: AeroModel) -> None:
        self.model = model
        self.law, self.k = model.law.packed, np.asarray(model.k, dtype=float)
        self.sliding = model.sliding_active
        self.point = np.zeros(POINT_SIZE)
        self.active = model.active

    def set_expansion(self, v_h, c_h: float) -> None:
        """Expansion point of the sliding linearisation for the current interval."""
        self.point = self.model.expansion_values(np.asarray(v_h, dtype=float), np.asarray([c_h], dtype=float))[0]

    def __call__(self, vx: float, vy: float, vz: float, c: float) -> tuple[float, ...]:
        if not self.active:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        return point_loads(vx, vy, vz, c, self.law, self.point, self.k, self.sliding)


def expansion_point(v: NDArray, dcm: NDArray) -> NDArray:
    """The sliding expansion point of an interval from the state that opens it: (v (3), C11),
    shape (4,). The references call it with the state just after each pulse (the initial
    state for the first interval)."""
    return np.array([*np.asarray(v, dtype=float), float(np.asarray(dcm)[0, 0])])


# -- the registry of coefficient laws: [aero] model -> builder (scenario's Aero -> CoefficientLaw)
def paper_law(aero) -> CoefficientLaw:
    """The seed paper's quadratic fits ``[aero] lift, drag, moment`` (valid for C11 >= 0.5)."""
    return CoefficientLaw.quadratic(aero.lift, aero.drag, aero.moment)


def table_law(aero) -> CoefficientLaw:
    """A table of (C11, cL, cD, cM) rows, ``[aero] table`` (see :meth:`CoefficientLaw.table`)."""
    rows = np.asarray(aero.table, dtype=float)
    return CoefficientLaw.table(rows[:, 0], rows[:, 1:])


def no_law(aero) -> CoefficientLaw:
    """``model = "none"``: no loads (every coefficient zero)."""
    return CoefficientLaw.quadratic((0.0,) * 3, (0.0,) * 3, (0.0,) * 3, valid=(-1.0, 1.0))


# A new law: one builder and one line here (and its keys, if any, in the scenario model); or, from
# a distribution of one's own, an entry point in the group "statetime.aero_models" naming a
# builder (the Aero section -> CoefficientLaw) that reads the section's lift, drag and moment.
MODELS: dict[str, Callable] = {"none": no_law, "paper": paper_law, "table": table_law}
PLUGIN_GROUP = "statetime.aero_models"


def models() -> dict[str, Callable]:
    """Every law a scenario may name: the built-ins (MODELS), then the installed plugins' (read when
    a scenario is first validated, imported when one flies it; statetime.running.plugins)."""
    found = dict(MODELS)
    for name, plugin in plugins(PLUGIN_GROUP, tuple(MODELS)).items():
        found[name] = functools.partial(_plugin_law, plugin)
    return found


def _plugin_law(plugin, aero) -> CoefficientLaw:
    builder = plugin.load()
    try:
        law = builder(aero)
    except Exception as exc:  # the plugin's own failure names the plugin, not a traceback
        raise PluginError(f"{plugin.describe()}: its law failed ({type(exc).__name__}: {exc})") from None
    if not isinstance(law, CoefficientLaw):
        raise PluginError(f"{plugin.describe()}: returned {type(law).__name__}, not a CoefficientLaw")
    return law


def model_for(scenario) -> AeroModel:
    """The aerodynamic model of ``scenario`` (``[aero] model``), at full scale."""
    return AeroModel.from_scenario(scenario)
