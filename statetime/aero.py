"""The aerodynamic model that every solver is handed (formulation.md, section 2).

One object, :class:`AeroModel`, carries the model: the loads Q = (L, D, M) and their
derivatives, vectorised over any leading shape; the D-frame force and moment they make;
the sliding linearisation; a plain-float evaluator for time-marching right-hand sides;
and the range of states where the model holds. Solvers never test "is it active, is it
sliding" themselves: they ask the model.

The seed paper's model (``model = "paper"``), with V = |v|, c = C11 and qS = rho V^2 S / 2:

    L = qS cL(c),  D = qS cD(c),  M = qS l cM(c),   cX(c) = X0 + X1 c + X2 c^2
    F_D = (-D, -L, 0),  M_D = (0, 0, M)

is Q = K V^2 f(c) with K = (rho S / 2, rho S / 2, rho S l / 2). Another coefficient law
(a table in C11, say) is a subclass that overrides :meth:`AeroModel.coefficients`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np
from numpy.typing import NDArray

TINY_SPEED = 1e-300  # guards v / |v| at rest (the sliding model's only non-smooth point)
# F_D = FORCE_MAP @ (L, D, M) and M_D = MOMENT_MAP @ (L, D, M): drag against d1, lift
# against d2, pitching moment about d3.
FORCE_MAP = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
MOMENT_MAP = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
MOMENT_ROWS = tuple(int(i) for i in np.flatnonzero(MOMENT_MAP.any(axis=1)))  # components of M_D that can be non-zero
# Validity of the paper's quadratic fits: near-axial ascent. Its coefficients are fitted for
# small angles of attack; at C11 = 0.5 (60 degrees) the lift law already reverses sign, so
# beyond it the model is an extrapolation. It is incompressible: 0.3 Mach at sea level.
MIN_AXIAL_COSINE = 0.5
MAX_SPEED = 100.0  # m/s


@dataclass(frozen=True)
class Loads:
    """D-frame aerodynamic force and moment at a batch of points, with the derivatives the
    state-time Jacobian needs. Shapes: force, moment (..., 3); dF_dv, dM_dv (..., 3, 3)
    (d F_i / d v_j, v in N); dF_dc, dM_dc (..., 3) (d / d C11); dF_dext, dM_dext
    (..., 3, 2) or None: d / d (V_h, c_h) of the sliding expansion point. ``moment_rows``:
    the components of M_D that can be non-zero (the kernels skip the others)."""

    force: NDArray
    moment: NDArray
    dF_dv: NDArray
    dF_dc: NDArray
    dM_dv: NDArray
    dM_dc: NDArray
    dF_dext: NDArray | None = None
    dM_dext: NDArray | None = None
    moment_rows: tuple[int, ...] = MOMENT_ROWS


@dataclass(frozen=True)
class AeroModel:
    """An aerodynamic model of the form Q = K V^2 f(C11), Q = (L, D, M).

    Attributes
    ----------
    k : ndarray, shape (3,) - (rho S/2, rho S/2, rho S l/2), kg/m, kg/m, kg.
    coeffs : ndarray, shape (3, 3) - rows lift, drag, moment; columns X0, X1, X2; already
        multiplied by ``scale``.
    sliding : bool - the paper's sliding linearisation about each interval's start.
    scale : float - the continuation parameter that multiplies every coefficient.
    enabled : bool - False for ``model = "none"``.
    """

    k: NDArray
    coeffs: NDArray
    sliding: bool = False
    scale: float = 1.0
    enabled: bool = True
    name: ClassVar[str] = "paper"

    @classmethod
    def from_scenario(cls, scenario) -> AeroModel:
        """The model of ``scenario`` (``[aero]`` and ``[environment]``) at full scale."""
        env, aero = scenario.environment, scenario.aero
        half = 0.5 * env.air_density * env.reference_area
        k = np.array([half, half, half * env.reference_length])
        coeffs = np.array([aero.lift, aero.drag, aero.moment], dtype=float)
        return cls(k=k, coeffs=coeffs, sliding=aero.linearization == "sliding", enabled=aero.model != "none")

    def scaled(self, scale: float) -> AeroModel:
        """The same model with every coefficient multiplied by ``scale`` (continuation)."""
        return dataclasses.replace(self, coeffs=scale * self.coeffs, scale=self.scale * scale)

    @property
    def active(self) -> bool:
        """Whether the model exerts any load (false for "none" and at scale 0)."""
        return self.enabled and self.scale != 0.0

    @property
    def sliding_active(self) -> bool:
        """Whether loads depend on each interval's expansion point."""
        return self.active and self.sliding

    # -- coefficient law: the one model-specific piece
    def coefficients(self, c: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """f, f', f'' of the three coefficient laws at C11 = c; each of shape c.shape + (3,)."""
        c = np.asarray(c)[..., None]
        coeffs = self.coeffs
        f = coeffs[:, 0] + coeffs[:, 1] * c + coeffs[:, 2] * c * c
        df = coeffs[:, 1] + 2.0 * coeffs[:, 2] * c
        d2f = np.broadcast_to(2.0 * coeffs[:, 2], f.shape)
        return f, df, d2f

    # -- exact model
    def exact(self, v: NDArray, c: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Exact Q = (L, D, M) and its derivatives.

        Parameters
        ----------
        v : ndarray, shape (..., 3) - velocity in N, m/s.
        c : ndarray, shape (...,) - C11 = cos(alpha).

        Returns
        -------
        q : ndarray, shape (..., 3) - (L, D, M) in N, N, N m.
        dq_dv : ndarray, shape (..., 3, 3) - d q_i / d v_j.
        dq_dc : ndarray, shape (..., 3) - d q_i / d C11.
        """
        v = np.asarray(v, dtype=float)
        speed2 = np.sum(v * v, axis=-1)[..., None]
        f, df, _ = self.coefficients(c)
        q = self.k * speed2 * f
        dq_dv = (2.0 * self.k * f)[..., :, None] * v[..., None, :]
        dq_dc = self.k * speed2 * df
        return q, dq_dv, dq_dc

    # -- sliding linearisation
    def expansion_values(self, v_h: NDArray, c_h: NDArray) -> dict[str, NDArray]:
        """Q and its first and second derivatives in (V, c) at expansion points (V_h, c_h).

        ``v_h`` has shape (..., 3) (a velocity vector), ``c_h`` shape (...,). Keys: V, c, q,
        qV, qc, qVV, qVc, qcc, each of shape (..., 3) but V and c (...,).
        """
        speed = np.linalg.norm(np.asarray(v_h, dtype=float), axis=-1)
        s = speed[..., None]
        f, df, d2f = self.coefficients(c_h)
        k = self.k
        return {
            "V": speed,
            "c": np.asarray(c_h, dtype=float),
            "q": k * s * s * f,
            "qV": 2.0 * k * s * f,
            "qc": k * s * s * df,
            "qVV": 2.0 * k * f,
            "qVc": 2.0 * k * s * df,
            "qcc": k * s * s * d2f,
        }

    @staticmethod
    def linearised(v: NDArray, c: NDArray, point: dict[str, NDArray]) -> tuple[NDArray, ...]:
        """First-order Taylor expansion of Q in (V, c) about ``point``.

        ``point`` comes from :meth:`expansion_values` and broadcasts against ``c``.

        Returns
        -------
        q, dq_dv, dq_dc : as in :meth:`exact`.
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

    # -- what the solvers call
    def quantities(self, v: NDArray, c: NDArray, expansion: tuple[NDArray, NDArray] | None = None) -> NDArray:
        """(L, D, M), shape (..., 3): for time-marching solvers and for reporting.

        ``expansion`` is (v_h (..., 3), c_h (...,)) of each point's interval when the model
        is sliding; ignored otherwise. Zero when the model is inactive.
        """
        v = np.asarray(v, dtype=float)
        if not self.active:
            return np.zeros(v.shape[:-1] + (3,))
        if not self.sliding:
            return self.exact(v, c)[0]
        v_h, c_h = expansion
        point = self.expansion_values(np.asarray(v_h), np.asarray(c_h))
        return self.linearised(v, c, point)[0]

    @staticmethod
    def force_and_moment(q: NDArray) -> tuple[NDArray, NDArray]:
        """F_D (N) and M_D (N m), D components, from q = (L, D, M); shapes (..., 3)."""
        q = np.asarray(q)
        return q @ FORCE_MAP.T, q @ MOMENT_MAP.T

    def loads(self, v: NDArray, c: NDArray, point: dict[str, NDArray] | None = None) -> Loads | None:
        """D-frame force and moment with derivatives, for the state-time kernels; None when
        the model is inactive. ``point`` (from :meth:`expansion_values`, broadcasting
        against ``c``) is required when the model is sliding."""
        if not self.active:
            return None
        if self.sliding:
            q, dq_dv, dq_dc, dq_dvh, dq_dch = self.linearised(v, c, point)
            extra = (dq_dvh, dq_dch)
        else:
            q, dq_dv, dq_dc = self.exact(v, c)
            extra = None
        force, moment = q @ FORCE_MAP.T, q @ MOMENT_MAP.T
        loads = {
            "force": force,
            "moment": moment,
            "dF_dv": FORCE_MAP @ dq_dv,
            "dF_dc": dq_dc @ FORCE_MAP.T,
            "dM_dv": MOMENT_MAP @ dq_dv,
            "dM_dc": dq_dc @ MOMENT_MAP.T,
        }
        if extra is not None:
            loads["dF_dext"] = np.stack([e @ FORCE_MAP.T for e in extra], axis=-1)
            loads["dM_dext"] = np.stack([e @ MOMENT_MAP.T for e in extra], axis=-1)
        return Loads(**loads)

    def kernel_inputs(self, c: NDArray, point: dict[str, NDArray] | None = None) -> tuple[NDArray, ...]:
        """What :func:`loads_at` needs besides the state: f and f' of the coefficient laws at
        C11 = c (shape c.shape + (3,); zeros when sliding, which does not use them, or when
        the model is inactive), and the expansion points packed as (..., 20)
        (:data:`POINT_KEYS`; (1, 20) zeros when not sliding). ``point`` from
        :meth:`expansion_values`, required when the model slides."""
        shape = np.shape(c) + (3,)
        if not self.active:
            return np.zeros(shape), np.zeros(shape), np.zeros((1, 20))
        if self.sliding:
            packed = np.concatenate([np.reshape(point[key], np.shape(point["V"]) + (-1,)) for key in POINT_KEYS],
                                    axis=-1)  # fmt: skip
            return np.zeros(shape), np.zeros(shape), np.ascontiguousarray(packed, dtype=float)
        f, df, _ = self.coefficients(c)
        return np.ascontiguousarray(f, dtype=float), np.ascontiguousarray(df, dtype=float), np.zeros((1, 20))

    def point_evaluator(self) -> PointAero:
        """A plain-float evaluator of this model (see :class:`PointAero`)."""
        return PointAero(self)

    # -- validity
    def out_of_range(self, speed: NDArray, c: NDArray) -> NDArray:
        """Mask, shape (...,), of states where the model does not hold (never for an
        inactive model): C11 < MIN_AXIAL_COSINE or speed > MAX_SPEED."""
        speed, c = np.asarray(speed, dtype=float), np.asarray(c, dtype=float)
        if not self.enabled:
            return np.zeros(np.broadcast(speed, c).shape, dtype=bool)
        return ~((c >= MIN_AXIAL_COSINE) & (speed <= MAX_SPEED))


# -- the same loads, compiled, for the state-time kernels (statetime.fem.element): one point at
# a time inside the element loop. The coefficient law stays :meth:`AeroModel.coefficients`
# (evaluated with NumPy at the Gauss points and passed in); this is the structure
# Q = K V^2 f(c) and the sliding expansion, as in :meth:`AeroModel.exact` and
# :meth:`AeroModel.linearised` (tests/test_physics.py checks the two against each other).
POINT_KEYS = ("V", "c", "q", "qV", "qc", "qVV", "qVc", "qcc")  # packed expansion point: 2 + 6 x 3 values


# Layout of the output vector of loads_at: force (3), moment (3), dF/dv (3 x 3), dF/dc (3),
# dM/dv (3 x 3), dM/dc (3), dF/d(V_h, c_h) (3 x 2), dM/d(V_h, c_h) (3 x 2)
LOADS_AT_SIZE = 42


@numba.njit(cache=True, nogil=True)
def loads_at(v0, v1, v2, c, f0, f1, f2, d0, d1, d2, point, k, sliding, derivatives, dq, out):  # pragma: no cover
    """D-frame loads and, with ``derivatives``, their derivatives at one point, into ``out``
    (:data:`LOADS_AT_SIZE`; the layout above, the shapes of :class:`Loads` without the
    leading axes). Inputs: the velocity (v0, v1, v2) and C11 = c at the point; f and f' of
    the coefficient laws at c (exact model); point (20,) the packed expansion point
    (:data:`POINT_KEYS`, sliding model); K (3,); ``dq`` (7, 3) workspace. The sliding columns
    are written only when sliding. Scalars and three arrays, no allocation: this runs at
    every Gauss point of every element in every Newton step, and each array argument of a
    compiled call costs more than the arithmetic here."""
    speed2 = v0 * v0 + v1 * v1 + v2 * v2
    # dq rows: 0 q, 1-3 dq/dv, 4 dq/dc, 5 dq/dV_h, 6 dq/dc_h
    if sliding:
        speed = np.sqrt(speed2)
        dv, dc = speed - point[0], c - point[1]
        inv = 1.0 / max(speed, TINY_SPEED)
        for i in range(3):
            q_v, q_c = point[5 + i], point[8 + i]
            dq[0, i] = point[2 + i] + q_v * dv + q_c * dc
            if derivatives:
                dq[1 + i, 0], dq[1 + i, 1], dq[1 + i, 2] = q_v * v0 * inv, q_v * v1 * inv, q_v * v2 * inv
                dq[4, i] = q_c
                dq[5, i] = point[11 + i] * dv + point[14 + i] * dc
                dq[6, i] = point[14 + i] * dv + point[17 + i] * dc
    else:
        for i, (fi, dfi) in enumerate(((f0, d0), (f1, d1), (f2, d2))):
            kf = k[i] * fi
            dq[0, i] = kf * speed2
            if derivatives:
                dq[1 + i, 0], dq[1 + i, 1], dq[1 + i, 2] = 2.0 * kf * v0, 2.0 * kf * v1, 2.0 * kf * v2
                dq[4, i] = k[i] * speed2 * dfi
    for i in range(3):
        force, moment = 0.0, 0.0
        for j in range(3):
            force += FORCE_MAP[i, j] * dq[0, j]
            moment += MOMENT_MAP[i, j] * dq[0, j]
        out[i], out[3 + i] = force, moment
        if not derivatives:
            continue
        df_dc, dm_dc = 0.0, 0.0
        for j in range(3):
            df_dc += FORCE_MAP[i, j] * dq[4, j]
            dm_dc += MOMENT_MAP[i, j] * dq[4, j]
        out[15 + i], out[27 + i] = df_dc, dm_dc
        for col in range(3):
            df_dv, dm_dv = 0.0, 0.0
            for j in range(3):
                df_dv += FORCE_MAP[i, j] * dq[1 + j, col]
                dm_dv += MOMENT_MAP[i, j] * dq[1 + j, col]
            out[6 + 3 * i + col], out[18 + 3 * i + col] = df_dv, dm_dv
        if sliding:
            for s in range(2):
                df_ext, dm_ext = 0.0, 0.0
                for j in range(3):
                    df_ext += FORCE_MAP[i, j] * dq[5 + s, j]
                    dm_ext += MOMENT_MAP[i, j] * dq[5 + s, j]
                out[30 + 2 * i + s], out[36 + 2 * i + s] = df_ext, dm_ext


# [aero] model -> the builder of its model object. A new law (a coefficient table in C11, say)
# is a subclass of AeroModel overriding ``coefficients`` plus one line here and its keys in
# the scenario model.
MODELS = {"none": AeroModel.from_scenario, "paper": AeroModel.from_scenario}


def model_for(scenario) -> AeroModel:
    """The aerodynamic model of ``scenario`` (``[aero] model``), at full scale."""
    return MODELS[scenario.aero.model](scenario)


def expansion_point(v: NDArray, dcm: NDArray) -> NDArray:
    """The sliding expansion point of an interval from the state that opens it: (v (3), C11),
    shape (4,). The references call it with the state just after each pulse (the initial
    state for the first interval)."""
    return np.array([*np.asarray(v, dtype=float), float(np.asarray(dcm)[0, 0])])


class PointAero:
    """Plain-float (F_D, M_D) of an :class:`AeroModel` at one state.

    Time-marching integrators call their right-hand side hundreds of thousands of times
    with one state; NumPy's per-call overhead on 3-vectors then costs far more than the
    arithmetic. This evaluates exactly the formulas of :class:`AeroModel` in Python floats
    (the tests check it against the vectorised model). The force is returned as the two
    non-zero D components of F_D = (-D, -L, 0) and the moment as M_D's third, in the
    order :func:`FORCE_MAP` and :func:`MOMENT_MAP` define.
    """

    def __init__(self, model: AeroModel) -> None:
        self.model = model
        self.active, self.sliding = model.active, model.sliding
        self.k = [float(v) for v in model.k]
        self.coeffs = [[float(c) for c in row] for row in model.coeffs]
        self.point = None

    def set_expansion(self, v_h, c_h: float) -> None:
        """Expansion point of the sliding linearisation for the current interval."""
        p = self.model.expansion_values(np.asarray(v_h, float), np.asarray(c_h, float))
        self.point = (float(p["V"]), float(c_h), [float(v) for v in p["q"]], [float(v) for v in p["qV"]],
                      [float(v) for v in p["qc"]])  # fmt: skip

    def quantities(self, vx: float, vy: float, vz: float, c: float) -> tuple[float, float, float]:
        """(L, D, M) in N, N, N m."""
        if not self.active:
            return 0.0, 0.0, 0.0
        if self.sliding:
            speed_h, c_h, q, q_v, q_c = self.point
            dv, dc = math.sqrt(vx * vx + vy * vy + vz * vz) - speed_h, c - c_h
            return tuple(q[i] + q_v[i] * dv + q_c[i] * dc for i in range(3))
        v2 = vx * vx + vy * vy + vz * vz
        return tuple(self.k[i] * v2 * (row[0] + row[1] * c + row[2] * c * c) for i, row in enumerate(self.coeffs))

    def __call__(self, vx: float, vy: float, vz: float, c: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """F_D (N) and M_D (N m), D components, as plain-float triples."""
        lift, drag, moment = self.quantities(vx, vy, vz, c)
        return (-drag, -lift, 0.0), (0.0, 0.0, moment)
