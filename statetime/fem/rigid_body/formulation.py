"""What the rigid body's cG and dG formulations share: the closed-form first guesses (the unforced
motion, the march's predictor), the pulse jumps between windows, the sampling of a nodal solution into
x, v, omega and C, and the run record's indicators and orthogonality defect."""

from __future__ import annotations

import abc

import numpy as np
from numpy.typing import NDArray

from statetime.fem.formulation import BOUNDARY_MATCH, WindowKernel
from statetime.fem.rigid_body.estimate import goal_error
from statetime.fem.rigid_body.problem import Problem
from statetime.fem.rigid_body.window import (
    RigidData,
    add_pulse,
    axisymmetric,
    free_motion_nodes,
    march_state,
    motion_of,
    unpack,
)
from statetime.models.frames import orthogonality_defect
from statetime.models.rigid_body.aero import SLIDING_SIZE
from statetime.models.rigid_body.analytic import closed_form, free_motion
from statetime.models.rigid_body.state import C
from statetime.solvers import States


class RigidFormulation:
    """The hooks of :class:`statetime.fem.formulation.Formulation` that the rigid body's cG and dG share
    (a mixin before their family class); each adds its node layout's :meth:`motion_nodes` and
    :meth:`boundary_states`."""

    # C at the same slots in both its nodes: its Poisson rows structure the diagonal blocks
    poisson_blocks = C.start
    sliding_size = SLIDING_SIZE
    distributed = True

    @abc.abstractmethod
    def motion_nodes(self, x, v, q, omega, dcm) -> NDArray:
        """Nodal values (n, n_s) of a motion given as x, v, q, omega (n, 3) and C (n, 3, 3)."""

    @abc.abstractmethod
    def boundary_states(self, solution):
        """x (n_e+1, 3), C (n_e+1, 3, 3) and v, omega as (pre, post) pairs at the element boundaries."""

    @property
    def problem_type(self):
        return Problem

    def first_guess(self, scenario, problem, budget=None) -> NDArray:
        """The unforced closed form (:func:`closed_form_nodes`) at every node but node 0, (n_s N,)."""
        return closed_form_nodes(scenario, problem, slice(1, problem.mesh.n_nodes), budget).ravel()

    def guess_nodes(self, scenario, problem, nodes: slice, budget=None) -> NDArray:
        return closed_form_nodes(scenario, problem, nodes, budget)

    def march_start(self, problem) -> NDArray:
        """The initial state as the march carries it (:func:`statetime.fem.rigid_body.window.march_state`)."""
        return march_state(problem.x0, problem.v0, np.zeros(3), problem.w0, problem.c0)

    def window_guess(self, problem, state: NDArray, tau: NDArray) -> NDArray:
        """The closed-form motion (gravity and pulses, no aerodynamics) from the march ``state`` (21,): the
        compiled form that the march's compiled windows take (:mod:`statetime.fem.rigid_body.window`), the
        elliptic one for a triaxial body."""
        if axisymmetric(problem):
            out = np.empty((len(tau), self.node_size))
            free_motion_nodes(motion_of(problem), self.slots, state, np.ascontiguousarray(tau, dtype=float), out)
            return out
        x, v, q, w, dcm = free_motion(tau, *unpack(state), problem.gravity, problem.inertia, problem.spin_rate)
        return self.motion_nodes(x, v, q, w, dcm)

    def window_end(self, window, pulse: int | None) -> NDArray:
        """The window's end state (:meth:`end_state`) as the march carries it, after pulse ``pulse``."""
        state = march_state(*window.end_state())
        if pulse is not None:
            add_pulse(motion_of(window.problem), pulse, state)
        return state

    @abc.abstractmethod
    def compiled_windows(self, problem, model, windows: NDArray) -> tuple:
        """The layout's part of :meth:`window_kernel`: its specialisation of
        :func:`statetime.fem.chord.window_run`, its element kernel's arguments for every element, and the
        windows it covers (n_windows,)."""

    def window_kernel(self, problem, model, windows: NDArray) -> WindowKernel | None:
        """The march's windows compiled (:mod:`statetime.fem.rigid_body.window`); none for the sliding model
        (its expansion points move with the unknowns) or a triaxial body (its closed form is elliptic)."""
        if model.sliding_active or not axisymmetric(problem):
            return None
        run, args, covered = self.compiled_windows(problem, model, windows)
        mesh = problem.mesh
        data = RigidData(
            args,
            motion_of(problem),
            self.slots,
            int(mesh.stride),
            np.ascontiguousarray(mesh.pulse_nodes, dtype=np.int64),
            np.ascontiguousarray(problem.v0, dtype=float),
            np.ascontiguousarray(problem.w0, dtype=float),
        )
        return WindowKernel(run, data, np.ascontiguousarray(covered, dtype=np.bool_))

    def goal_error(self, problem, nodal: NDArray, goal: str):
        return goal_error(problem, nodal, goal)

    def sample(self, solution, t: NDArray, side: NDArray) -> States:
        """Boundary rows from the nodes and the one-sided rates of :meth:`boundary_states`, rows inside
        elements from the interpolant; x, v, omega, C (and the sliding expansion points)."""
        problem, mesh = solution.problem, solution.problem.mesh
        x_b, c_b, (v_pre, v_post), (w_pre, w_post) = self.boundary_states(solution)
        boundary = np.searchsorted(mesh.boundaries, t)
        at_boundary = (boundary < len(mesh.boundaries)) & np.isclose(
            mesh.boundaries[np.minimum(boundary, len(mesh.boundaries) - 1)],
            t,
            rtol=0,
            atol=BOUNDARY_MATCH * mesh.boundaries[-1],
        )
        x, v, omega, dcm = self.interpolate(problem, solution.nodal, t)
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
        model = problem.aero(1.0)
        if model.sliding_active:
            v_h, c_h, _ = self.expansion_points(problem, model, solution.nodal)
            expansions = np.column_stack((v_h, c_h))
        return States(x=x, v=v, omega=omega, dcm=dcm, expansions=expansions)

    def mesh_indicators(self, solution, elements: slice | None = None) -> dict:
        """The velocity and rate indicators of :meth:`indicators` (m/s, rad/s)."""
        velocity, rate = self.indicators(solution, elements)
        return {"velocity_jump": velocity, "rate_jump": rate}

    def diagnostics(self, states) -> dict:
        """The largest orthogonality defect |C^T C - I| of the sampled attitudes."""
        return {"max_orth_defect": float(np.max(orthogonality_defect(states.dcm)))}


def closed_form_nodes(scenario, problem, nodes: slice, budget=None) -> NDArray:
    """The unforced closed form (no gravity, no aerodynamics, pulses) at the nodes ``nodes`` of
    ``problem``'s mesh, in its formulation's layout: (n, n_s). ``budget`` is spent while it is built."""
    mesh, form = problem.mesh, problem.formulation
    sides = form.node_sides(mesh)
    cf = closed_form(scenario, mesh.node_times[nodes], None if sides is None else sides[nodes], gravity=False,
                     inertia=problem.inertia, budget=budget)  # fmt: skip
    return form.motion_nodes(cf.x, cf.v, cf.q, cf.omega, cf.dcm)
