"""The state-time solver: one sparse nonlinear system over the whole flight.

``solve(scenario, **options) -> Trajectory``, the same shape as every reference solver.
The initial guess is the analytic solution of the unforced problem (no gravity, no
aerodynamics, pulses included; ``statetime.analytic``); then the paper's continuation over
the aerodynamic scale c0 = 0 .. cn = 1. Every stage runs Newton on all 15 k n_e unknowns
with the exact Jacobian.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from statetime.analytic import closed_form
from statetime.errors import ConvergenceError, SolverError
from statetime.fem import assembly
from statetime.fem.linear import make_linear_solver
from statetime.fem.newton import StageRecord, newton_stage
from statetime.fem.problem import Problem
from statetime.fem.recovery import boundary_rates, interpolate
from statetime.postprocess import trajectory_from_states
from statetime.runinfo import measured
from statetime.sampling import sample_grid
from statetime.trajectory import Trajectory

SOLVER = "statetime"


@dataclass(frozen=True)
class StateTimeSolution:
    """Converged nodal solution: ``nodal`` (N + 1, 15) with x, q, C per node."""

    problem: Problem
    nodal: NDArray
    stages: list[StageRecord]
    linear_stats: dict

    def boundary_states(self):
        """Element-boundary states: x (n_e+1, 3), C (n_e+1, 3, 3), and recovered
        v, omega as (pre, post) pairs of shape (n_e+1, 3) each."""
        mesh = self.problem.mesh
        bnodes = np.arange(0, mesh.n_nodes, mesh.order)
        v_start, w_start, v_end, w_end = boundary_rates(self.problem, self.nodal)
        v_pre = np.vstack((self.problem.v0[None], v_end))
        w_pre = np.vstack((self.problem.w0[None], w_end))
        v_post = np.vstack((self.problem.v0[None], v_start[1:], v_end[-1:]))
        w_post = np.vstack((self.problem.w0[None], w_start[1:], w_end[-1:]))
        return self.nodal[bnodes, 0:3], self.nodal[bnodes, 6:15].reshape(-1, 3, 3), (v_pre, v_post), (w_pre, w_post)


def initial_guess(problem: Problem) -> NDArray:
    """Unknowns (15 N,) of the unforced closed form (no gravity, no aerodynamics, pulses)."""
    cf = closed_form(problem.scenario, problem.mesh.node_times, gravity=False, inertia=problem.inertia)
    nodal = np.hstack((cf.x, cf.q, cf.dcm.reshape(-1, 9)))
    return nodal[1:].ravel()


def solve_nodal(scenario, *, order=None, elements_per_interval=None, kinematics=None, linear_solver=None,
                quadrature_points=None, newton=None, threads=None) -> StateTimeSolution:  # fmt: skip
    """Solve and return the nodal solution. Raises ConvergenceError if a stage fails."""
    st = scenario.statetime
    opts = {"order": order, "elements_per_interval": elements_per_interval, "kinematics": kinematics,
            "quadrature_points": quadrature_points}  # fmt: skip
    problem = Problem.from_scenario(scenario, **opts)
    linear = make_linear_solver(linear_solver or st.linear_solver, st.gmres_tol)
    u = initial_guess(problem)
    records = []
    for scale in st.continuation:
        record = StageRecord(scale=float(scale))
        records.append(record)
        u = newton_stage(problem, u, scale, linear, tol=st.newton_tol, max_iter=st.max_newton, record=record,
                         reuse=(newton or st.newton) == "modified", threads=threads)  # fmt: skip
        if not record.converged:
            raise ConvergenceError(
                f"Newton did not converge at continuation stage {len(records)} (aero scale {scale:g}): scaled "
                f"residual {record.residuals[-1]:.3g} > newton_tol {st.newton_tol:g} after {record.iterations} "
                "iterations. Try more continuation stages, more elements per interval, or a larger max_newton."
            )
    nodal = assembly.nodal_values(problem, u)
    return StateTimeSolution(problem=problem, nodal=nodal, stages=records, linear_stats=linear.stats())


def solve(scenario, *, throw: bool = False, **options) -> Trajectory:
    """Solve ``scenario`` by the state-time method and sample it on the scenario's grid.

    Options (keyword-only) override ``[statetime]``: order, elements_per_interval,
    kinematics, linear_solver, quadrature_points, newton ("full" or "modified"); ``threads``
    sets the assembly threads (default $STATETIME_THREADS, else every core). With ``throw=False`` (default) a solve
    that does not converge returns a failed Trajectory with the reason; ``throw=True``
    raises :class:`ConvergenceError`.
    """
    st = scenario.statetime
    settings = {"order": st.order, "elements_per_interval": st.elements_per_interval, "kinematics": st.kinematics,
                "continuation": list(st.continuation), "newton_tol": st.newton_tol, "max_newton": st.max_newton,
                "linear_solver": st.linear_solver, "newton": st.newton,
                "aero_linearization": scenario.aero.linearization}  # fmt: skip
    settings.update({k: v for k, v in options.items() if v is not None})
    info: dict = {"settings": settings}
    try:
        with measured(info, trace_memory=True):
            solution = solve_nodal(scenario, **options)
    except (ConvergenceError, SolverError) as exc:
        if throw:
            raise
        return Trajectory.failed(SOLVER, str(exc), info)
    problem, mesh = solution.problem, solution.problem.mesh
    info.update(
        threads=assembly.resolve_threads(options.get("threads")),
        unknowns=mesh.n_unknowns, elements=mesh.n_elements, nodes=mesh.n_nodes,
        quadrature_points=len(problem.tables.weights), bandwidths=list(assembly.bandwidths(mesh.order)),
        newton_iterations=[r.iterations for r in solution.stages],
        final_residual=solution.stages[-1].residuals[-1],
        stages=[r.as_dict() for r in solution.stages], linear=solution.linear_stats,
    )  # fmt: skip
    return _sample(scenario, solution, info)


def _sample(scenario, solution: StateTimeSolution, info: dict) -> Trajectory:
    problem, mesh = solution.problem, solution.problem.mesh
    t, side = sample_grid(scenario)
    x_b, c_b, (v_pre, v_post), (w_pre, w_post) = solution.boundary_states()
    boundary = np.searchsorted(mesh.boundaries, t)
    at_boundary = (boundary < len(mesh.boundaries)) & np.isclose(
        mesh.boundaries[np.minimum(boundary, len(mesh.boundaries) - 1)], t, rtol=0, atol=1e-12 * scenario.duration
    )
    x, v, omega, dcm = interpolate(problem, solution.nodal, t)
    b = boundary[at_boundary]
    post = side[at_boundary] >= 0
    x[at_boundary], dcm[at_boundary] = x_b[b], c_b[b]
    v[at_boundary] = np.where(post[:, None], v_post[b], v_pre[b])
    omega[at_boundary] = np.where(post[:, None], w_post[b], w_pre[b])
    # ordinary boundaries: both recovered limits agree at convergence; report their mean
    plain = side[at_boundary] == 0
    v[np.flatnonzero(at_boundary)[plain]] = 0.5 * (v_pre[b[plain]] + v_post[b[plain]])
    omega[np.flatnonzero(at_boundary)[plain]] = 0.5 * (w_pre[b[plain]] + w_post[b[plain]])
    expansions = None
    if problem.sliding:
        v_h, c_h, _ = assembly.expansion_points(problem, problem.aero(1.0), solution.nodal)
        expansions = np.column_stack((v_h, c_h))
    info["max_orth_defect"] = float(np.max(np.linalg.norm(np.swapaxes(dcm, 1, 2) @ dcm - np.eye(3), axis=(1, 2))))
    return trajectory_from_states(scenario, SOLVER, t, side, x, v, omega, dcm, expansions=expansions, info=info)
