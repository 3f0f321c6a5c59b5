"""The state-time formulations (``[statetime] formulation``): what differs between continuous and
discontinuous Galerkin in time, behind one interface, so that the discrete system, Newton with
continuation, the block sweep, the march, the time slabs, sampling and the checks run either.

A formulation supplies the element tables, the element kernel, the prescribed node 0, Newton's
scales, the sliding expansion points, a window's end state, the closed-form guess on its nodes,
and its reading of a nodal solution (boundary states, interpolant, error indicators,
prolongation). The mesh layout (stride, values per node) is :class:`statetime.fem.mesh.TemporalMesh`'s.
A new formulation is one class here and one line in :data:`FORMULATIONS` (and its name in
:data:`statetime.scenario.model.FORMULATIONS`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime.fem import assembly, dg, element, recovery, sequencing, system
from statetime.fem.basis import element_tables, lagrange
from statetime.physics.analytic import closed_form
from statetime.state import C, Q, X


class ContinuousGalerkin:
    """The paper's formulation: (x, q, C) continuous, Newton and Euler in second-order weak form
    (docs/formulation.md, sections 2-4)."""

    name = "cg"
    pulse_rows = True  # the pulses and the initial rates enter as natural terms at their nodes

    @staticmethod
    def tables(order: int, points: int, kinematics: str):
        return element_tables(order, points, kinematics)

    @staticmethod
    def prescribed_node(problem) -> NDArray:
        """Node 0: (x0, q0 = 0, C0), (15,)."""
        return np.concatenate((problem.x0, np.zeros(3), problem.c0.ravel()))

    @staticmethod
    def motion_nodes(x, v, q, omega, dcm) -> NDArray:
        """Nodal values (n, 15) of a motion given as x, v, q, omega (n, 3) and C (n, 3, 3)."""
        return system.nodal_states(x, q, dcm)

    @staticmethod
    def element_terms(problem, model, nodal, interval_points, elements: slice, *, jacobian: bool):
        ye, lengths, points = assembly.element_inputs(problem, nodal, interval_points, elements)
        return element.element_terms(problem, model, ye, lengths, points, jacobian=jacobian)

    scales = staticmethod(system.cg_scales)
    expansion_points = staticmethod(assembly.cg_expansion_points)
    sliding_rows = staticmethod(assembly.cg_sliding_rows)

    @staticmethod
    def end_state(window) -> tuple[NDArray, ...]:
        """x, v-, q, omega-, C at the range's last node (rates recovered from the last element's
        end test row: the boundary flux, pre-pulse)."""
        problem = window.problem
        k, node = problem.mesh.order, window.hi * problem.mesh.order
        re = assembly.element_residuals(problem, window.model, window.nodal, slice(window.hi - 1, window.hi))
        v = -re[-1, k, X] / problem.mass
        w = -re[-1, k, Q] / problem.inertia
        nodal = window.nodal[node]
        return nodal[X].copy(), v, nodal[Q].copy(), w, nodal[C].reshape(3, 3).copy()

    @staticmethod
    def node_sides(mesh) -> NDArray | None:
        return None  # (x, q, C) are continuous: a node on a pulse takes either limit alike

    @staticmethod
    def boundary_states(solution):
        return solution.cg_boundary_states()

    @staticmethod
    def interpolate(problem, nodal, times):
        return recovery.interpolate(problem, nodal, times)

    @staticmethod
    def indicators(solution, elements: slice | None = None) -> tuple[float, float]:
        """The largest difference between the recovered velocity and rates at an element's end
        and the interpolant's derivatives there (m/s, rad/s): O(h^k)."""
        mesh = solution.problem.mesh
        elements = elements or solution.elements or slice(0, mesh.n_elements)
        _, _, v_end, w_end = (r[elements] for r in solution.recovered)
        ye = solution.nodal[mesh.element_nodes[elements]]
        _, dpsi_end = lagrange(mesh.order, np.array([1.0]))
        rates = np.einsum("b,ebi->ei", dpsi_end[0], ye) / mesh.lengths[elements, None]
        return (float(np.max(np.linalg.norm(rates[:, X] - v_end, axis=1), initial=0.0)),
                float(np.max(np.linalg.norm(rates[:, Q] - w_end, axis=1), initial=0.0)))  # fmt: skip

    @staticmethod
    def prolong(coarse, nodal, fine):
        return sequencing.prolong(coarse, nodal, fine)  # looked up at call time: one seam to replace


class DiscontinuousGalerkin:
    """dG in time: the first-order system y = (x, v, C, w), upwind (docs/formulation.md, section 6)."""

    name = "dg"
    pulse_rows = False  # the pulses are jumps of the upwind value, inside the element kernel

    @staticmethod
    def tables(order: int, points: int, kinematics: str):
        return dg.element_tables(order, points)

    @staticmethod
    def prescribed_node(problem) -> NDArray:
        """Node 0: the initial state y0 (18,)."""
        return dg.nodal_states(problem.x0[None], problem.v0[None], problem.w0[None], problem.c0[None])[0]

    @staticmethod
    def motion_nodes(x, v, q, omega, dcm) -> NDArray:
        return dg.nodal_states(x, v, omega, dcm)

    element_terms = staticmethod(dg.element_terms)
    scales = staticmethod(dg.scales)
    expansion_points = staticmethod(dg.expansion_points)
    sliding_rows = staticmethod(dg.sliding_rows)

    @staticmethod
    def end_state(window) -> tuple[NDArray, ...]:
        """x, v-, q = 0 (no angle unknowns), omega-, C: the range's last node, its end value."""
        y = window.nodal[window.hi * window.problem.mesh.stride]
        return y[X].copy(), y[dg.V].copy(), np.zeros(3), y[dg.W].copy(), y[C].reshape(3, 3).copy()

    node_sides = staticmethod(dg.node_sides)

    @staticmethod
    def boundary_states(solution):
        return dg.boundary_states(solution.problem, solution.nodal)

    interpolate = staticmethod(dg.interpolate)

    @staticmethod
    def indicators(solution, elements: slice | None = None) -> tuple[float, float]:
        return dg.upwind_jumps(solution.problem, solution.nodal, elements or solution.elements)

    prolong = staticmethod(dg.prolong)


# [statetime] formulation -> its class. A new formulation: one class above and one line here.
FORMULATIONS = {"cg": ContinuousGalerkin, "dg": DiscontinuousGalerkin}


def closed_form_nodes(scenario, problem, nodes: slice, budget=None) -> NDArray:
    """The unforced closed form (no gravity, no aerodynamics, pulses) at the nodes ``nodes`` of
    ``problem``'s mesh, in its formulation's layout: (n, n_s). ``budget`` is spent while it is built."""
    mesh, form = problem.mesh, problem.formulation
    sides = form.node_sides(mesh)
    cf = closed_form(scenario, mesh.node_times[nodes], None if sides is None else sides[nodes], gravity=False,
                     inertia=problem.inertia, budget=budget)  # fmt: skip
    return form.motion_nodes(cf.x, cf.v, cf.q, cf.omega, cf.dcm)
