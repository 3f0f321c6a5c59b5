"""Newton-Raphson with continuation (paper eq. 22-23) on the whole state-time system.

Convergence is judged on the scaled residual: Newton rows divided by m V_ref, Euler rows
by I_max W_ref, Poisson rows by h_e W_ref, so that every entry is a dimensionless
relative imbalance. The step is reported scaled the same way (x by V_ref T, q by W_ref T).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from statetime.fem import assembly
from statetime.state import NODE_SIZE, C, Q, X

MAX_BACKTRACKS = 6  # step halvings when a full Newton step increases the residual
REFACTOR_RATIO = 0.1  # modified Newton: refactor when a step reduces the residual less than this


@dataclass
class StageRecord:
    scale: float
    iterations: int = 0
    residuals: list[float] = field(default_factory=list)
    steps: list[float] = field(default_factory=list)
    converged: bool = False

    def as_dict(self) -> dict:
        return {"aero_scale": self.scale, "iterations": self.iterations,
                "residuals": self.residuals, "steps": self.steps, "converged": self.converged}  # fmt: skip


def scales(problem) -> tuple[NDArray, NDArray]:
    """Row scaling (15 N,) of the residual and column scaling (15 N,) of the step."""
    mesh = problem.mesh
    g_total = np.abs(problem.linear_impulse).sum() / problem.mass
    v_ref = max(np.linalg.norm(problem.v0) + np.linalg.norm(problem.gravity) * problem.duration + g_total, 1.0)
    w_ref = max(np.linalg.norm(problem.w0) + np.abs(problem.angular_impulse / problem.inertia).sum(), 1.0)
    n = mesh.n_nodes - 1
    row_element = np.minimum(np.arange(n) // mesh.order, mesh.n_elements - 1)
    rows = np.empty((n, NODE_SIZE))
    rows[:, X] = 1.0 / (problem.mass * v_ref)
    rows[:, Q] = 1.0 / (problem.inertia.max() * w_ref)
    rows[:, C] = 1.0 / (mesh.lengths[row_element] * w_ref)[:, None]
    cols = np.empty((n, NODE_SIZE))
    cols[:, X] = 1.0 / (v_ref * problem.duration)
    cols[:, Q] = 1.0 / (w_ref * problem.duration)
    cols[:, C] = 1.0
    return rows.ravel(), cols.ravel()


def newton_stage(problem, u: NDArray, scale: float, linear, *, tol: float, max_iter: int,
                 record: StageRecord, reuse: bool = False, threads: int | None = None) -> NDArray:  # fmt: skip
    """Run Newton at one continuation stage from ``u``; return the last iterate.

    ``linear`` is a backend of :mod:`statetime.fem.linear`: it builds J(u) itself (so the
    Jacobian's storage is its business) and solves. ``record`` receives the scaled residual
    before each step and the scaled step sizes. With ``reuse`` (modified Newton) the
    factorisation is kept from step to step and renewed only when a step reduces the scaled
    residual by less than REFACTOR_RATIO.
    """
    row_scale, col_scale = scales(problem)

    def residual(x):
        r, _ = assembly.evaluate(problem, x, scale, jacobian=False, threads=threads)
        return r, float(np.max(np.abs(r * row_scale)))

    r, res = residual(u)
    record.residuals.append(res)
    refactor = True
    while res > tol and record.iterations < max_iter:
        du = -linear.step(problem, u, scale, r, refactor=refactor, threads=threads)
        if not reuse:
            linear.release()  # the factorisation is not reused: free it before the next Jacobian
        record.iterations += 1
        step = 1.0
        r_new, res_new = residual(u + du)
        if not (np.isfinite(res_new) and res_new < res):  # backtrack on the residual alone
            for _ in range(MAX_BACKTRACKS):
                step *= 0.5
                r_try, res_try = residual(u + step * du)
                if np.isfinite(res_try) and res_try < res:
                    r_new, res_new = r_try, res_try
                    break
            else:
                step = 1.0  # no decrease found: keep the full step and let the count decide
        refactor = not reuse or not res_new <= REFACTOR_RATIO * res
        record.steps.append(float(np.max(np.abs(step * du * col_scale))))
        u, r, res = u + step * du, r_new, res_new
        record.residuals.append(res)
        if not np.isfinite(res):
            break
    linear.release()
    record.converged = bool(res <= tol)
    return u
