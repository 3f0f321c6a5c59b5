"""Plain-float evaluation of the shared physics, one state at a time.

Time-marching integrators call the right-hand side hundreds of thousands of times with a
single 18-vector; NumPy's per-call overhead on 3-vectors then costs far more than the
arithmetic. These classes evaluate exactly the formulas of :mod:`statetime.aero` and
:mod:`statetime.dynamics` in Python floats (tests check them against those vectorised
implementations).
"""

from __future__ import annotations

import math

import numpy as np

from statetime import aero as aero_model


class PointAero:
    """(L, D, M) of the paper's model at one state, exact or sliding."""

    def __init__(self, ac: aero_model.AeroConstants) -> None:
        self.active, self.sliding = ac.active, ac.sliding
        self.k = [float(v) for v in ac.k]
        self.coeffs = [[float(c) for c in row] for row in ac.coeffs]
        self._ac = ac
        self.point = None

    def set_expansion(self, v_h, c_h: float) -> None:
        """Expansion point of the sliding linearisation for the current interval."""
        p = aero_model.expansion_values(np.asarray(v_h, float), np.asarray(c_h, float), self._ac)
        self.point = (float(p["V"]), float(c_h), [float(v) for v in p["q"]], [float(v) for v in p["qV"]],
                      [float(v) for v in p["qc"]])  # fmt: skip

    def __call__(self, vx: float, vy: float, vz: float, c: float) -> tuple[float, float, float]:
        if not self.active:
            return 0.0, 0.0, 0.0
        if self.sliding:
            speed_h, c_h, q, q_v, q_c = self.point
            dv, dc = math.sqrt(vx * vx + vy * vy + vz * vz) - speed_h, c - c_h
            return tuple(q[i] + q_v[i] * dv + q_c[i] * dc for i in range(3))
        v2 = vx * vx + vy * vy + vz * vz
        return tuple(self.k[i] * v2 * (row[0] + row[1] * c + row[2] * c * c) for i, row in enumerate(self.coeffs))


class DespunRHS:
    """d/dt of y = (x, v, C row-major, w) for the despun equations (formulation.md, 2)."""

    def __init__(self, scenario, ac: aero_model.AeroConstants) -> None:
        craft = scenario.craft
        self.mass = float(craft.mass)
        self.i1, self.i2, self.i3 = (float(v) for v in craft.inertia)
        self.spin = float(craft.spin_rate)
        self.g = float(scenario.environment.gravity)
        self.aero = PointAero(ac)

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        (_, _, _, vx, vy, vz, c11, c12, c13, c21, c22, c23, c31, c32, c33, w1, w2, w3) = y.tolist()
        lift, drag, moment = self.aero(vx, vy, vz, c11)
        f1, f2 = -drag, -lift  # F_D = (-D, -L, 0)
        m = self.mass
        h1 = self.i1 * (w1 + self.spin)
        h2, h3 = self.i2 * w2, self.i3 * w3
        return np.array((
            vx, vy, vz,
            (c11 * f1 + c12 * f2) / m - self.g, (c21 * f1 + c22 * f2) / m, (c31 * f1 + c32 * f2) / m,
            c12 * w3 - c13 * w2, c13 * w1 - c11 * w3, c11 * w2 - c12 * w1,
            c22 * w3 - c23 * w2, c23 * w1 - c21 * w3, c21 * w2 - c22 * w1,
            c32 * w3 - c33 * w2, c33 * w1 - c31 * w3, c31 * w2 - c32 * w1,
            -(w2 * h3 - w3 * h2) / self.i1,
            -(w3 * h1 - w1 * h3) / self.i2,
            (moment - (w1 * h2 - w2 * h1)) / self.i3,
        ))  # fmt: skip
