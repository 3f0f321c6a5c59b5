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

    ``record`` receives the scaled residual before each step and the scaled step sizes.
    With ``reuse`` (modified Newton) the factorisation is kept from step to step and the
    Jacobian is evaluated and factored again only when a step reduces the scaled residual
    by less than REFACTOR_RATIO.
    """
    row_scale, col_scale = scales(problem)
    workspace: dict = {}  # one band buffer for every Jacobian of the stage

    def evaluate(x, jacobian=True):
        return assembly.evaluate(problem, x, scale, jacobian=jacobian, workspace=workspace, threads=threads)

    r, jac = evaluate(u)
    res = float(np.max(np.abs(r * row_scale)))
    record.residuals.append(res)
    while res > tol and record.iterations < max_iter:
        if jac is not None:
            linear.factor(jac)
        du = -linear.solve(r)
        if not reuse:
            linear.release()  # the factorisation is not reused: free it before the next Jacobian
        del jac
        record.iterations += 1
        step = 1.0
        r_new, jac_new = evaluate(u + du, jacobian=not reuse)
        res_new = float(np.max(np.abs(r_new * row_scale)))
        if not (np.isfinite(res_new) and res_new < res):  # backtrack on the residual alone
            for _ in range(MAX_BACKTRACKS):
                step *= 0.5
                r_try, _ = evaluate(u + step * du, jacobian=False)
                res_try = float(np.max(np.abs(r_try * row_scale)))
                if np.isfinite(res_try) and res_try < res:
                    break
            else:
                step = 1.0  # no decrease found: keep the full step and let the count decide
            if step != 1.0:
                r_new, jac_new = evaluate(u + step * du, jacobian=not reuse)
                res_new = float(np.max(np.abs(r_new * row_scale)))
        if reuse and not res_new <= REFACTOR_RATIO * res and res_new > tol:
            _, jac_new = evaluate(u + step * du)  # refactor next
        record.steps.append(float(np.max(np.abs(step * du * col_scale))))
        u, r, jac, res = u + step * du, r_new, jac_new, res_new
        del r_new, jac_new  # one Jacobian alive at a time
        record.residuals.append(res)
        if not np.isfinite(res):
            break
    linear.release()
    record.converged = bool(res <= tol)
    return u
