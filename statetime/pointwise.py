"""Plain-float right-hand side of the despun equations, one state at a time.

Time-marching integrators call the right-hand side hundreds of thousands of times with a
single 18-vector; NumPy's per-call overhead on 3-vectors then costs far more than the
arithmetic. :class:`DespunRHS` evaluates exactly the formulas of
:func:`statetime.dynamics.state_derivative` in Python floats (the tests check it against
that vectorised statement).
"""

from __future__ import annotations

import numpy as np

from statetime.aero import AeroModel


class DespunRHS:
    """d/dt of y = (x, v, C row-major, w) for the despun equations (formulation.md, 2).

    ``aero`` is the model's plain-float evaluator; set its expansion point per interval
    when the model is sliding (``rhs.aero.set_expansion``).
    """

    def __init__(self, scenario, model: AeroModel) -> None:
        craft = scenario.craft
        self.mass = float(craft.mass)
        self.i1, self.i2, self.i3 = (float(v) for v in craft.inertia)
        self.spin = float(craft.spin_rate)
        self.g = float(scenario.environment.gravity)
        self.aero = model.point_evaluator()

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        (_, _, _, vx, vy, vz, c11, c12, c13, c21, c22, c23, c31, c32, c33, w1, w2, w3) = y.tolist()
        (f1, f2, f3), (m1, m2, m3) = self.aero(vx, vy, vz, c11)
        m = self.mass
        h1 = self.i1 * (w1 + self.spin)
        h2, h3 = self.i2 * w2, self.i3 * w3
        return np.array((
            vx, vy, vz,
            (c11 * f1 + c12 * f2 + c13 * f3) / m - self.g,
            (c21 * f1 + c22 * f2 + c23 * f3) / m,
            (c31 * f1 + c32 * f2 + c33 * f3) / m,
            c12 * w3 - c13 * w2, c13 * w1 - c11 * w3, c11 * w2 - c12 * w1,
            c22 * w3 - c23 * w2, c23 * w1 - c21 * w3, c21 * w2 - c22 * w1,
            c32 * w3 - c33 * w2, c33 * w1 - c31 * w3, c31 * w2 - c32 * w1,
            (m1 - (w2 * h3 - w3 * h2)) / self.i1,
            (m2 - (w3 * h1 - w1 * h3)) / self.i2,
            (m3 - (w1 * h2 - w2 * h1)) / self.i3,
        ))  # fmt: skip
