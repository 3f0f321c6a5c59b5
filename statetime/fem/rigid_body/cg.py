"""The rigid body's continuous Galerkin in time (``[statetime] formulation = "cg"``), the paper's: (x, q, C)
continuous, Newton and Euler in second-order weak form (docs/formulation.md, sections 2-4).

The element kernel is :mod:`statetime.fem.rigid_body.element`'s, the capabilities every cG shares
:mod:`statetime.fem.cg`'s. This module holds what only the rigid body's cG has: its node layout (k nodes per
element, one shared with the next; (x, q, C) at each), the natural and impulse terms at the nodes,
Newton's scales, the sliding expansion about the interpolant's start, and its reading of a nodal
solution: the nodal velocities and rates by flux recovery (formulation.md, section 3). An element's
own weak form tested with the shape function of its end node gives

    m v(t_b-) = m INT_e x' psi_b' + INT_e (C F_D + m g_N) psi_b = -Rx_e[k]
    I w(t_b-) = INT_e I q' psi_b' - INT_e (q' x h - M_D) psi_b = -Rq_e[k]

and with the start node m v(t_a+) = Rx_e[0], I w(t_a+) = Rq_e[0]: the element residual contributions
at its end slots, without the natural and impulse terms. These converge as O(h^2k), like the nodal
positions; x' of the interpolant is a whole order k worse.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.fem import assembly, chord, sequencing
from statetime.fem.basis import element_tables, lagrange, nodal_basis
from statetime.fem.cg import CGFamily
from statetime.fem.formulation import ElementKernel
from statetime.fem.rigid_body import element
from statetime.fem.rigid_body.formulation import RigidFormulation
from statetime.fem.rigid_body.window import SQ, SV, SW, SX, Slots, end_attitude, window_guess
from statetime.fem.system import reference_rates
from statetime.models.rigid_body.aero import TINY_SPEED
from statetime.models.rigid_body.pulses import impulse_in_n, impulses_in_n
from statetime.models.rigid_body.state import C11, NODE_SIZE, Y_C, Y_SIZE, Y_V, Y_W, Y_X, C, Q, X


class ContinuousGalerkin(RigidFormulation, CGFamily):
    """The rigid body's cG(k), k = 1-4: nodal orders 2k (docs/formulation.md, sections 2-4)."""

    node_size = NODE_SIZE
    slots = Slots(x=X.start, v=-1, q=Q.start, w=-1, c=C.start)  # the march's guess (no rates at the nodes)
    unknowns_formula = "15 k"
    shared_rows = True
    banded = True
    pulse_inside = False  # a pulse is a jump of x' and q': it has to sit on a node
    backends = ("block", "direct", "gmres", "splu", "scan")
    kinematics = ("galerkin", "paper")
    indicator = "recovered and interpolated nodal "
    style = {"galerkin": "-o", "paper": "--s"}  # per kinematics

    @classmethod
    def describe(cls, settings) -> str:
        return f"continuous Galerkin cG({settings.order}), {settings.kinematics} kinematics"

    @classmethod
    def verify_label(cls, sweep) -> str:
        return f"k={sweep.order} {sweep.kinematics}"

    @classmethod
    def expected_order(cls, sweep, quantity: str) -> float | None:
        """2k at the nodes (measured, not predicted, between them and for the paper's kinematics at k = 1, 3)."""
        if sweep.where != "nodes":
            return None  # measured: k + 1 for x and q-rates at k = 1, 3; 4 / 2 / 4 / 2 at k = 2
        if sweep.kinematics == "paper" and quantity != "angular_rate":
            return 2.0 if sweep.order == 2 else None
        return 2.0 * sweep.order

    def node_times(self, boundaries: NDArray, lengths: NDArray, order: int) -> NDArray:
        """k nodes per element, equally spaced, the end node shared with the next element."""
        frac = np.arange(order) / order
        return np.concatenate(((boundaries[:-1, None] + lengths[:, None] * frac).ravel(), [boundaries[-1]]))

    def tables(self, order: int, points: int, kinematics: str):
        return element_tables(order, points, kinematics)

    def prescribed_node(self, problem) -> NDArray:
        """Node 0: (x0, q0 = 0, C0), (15,)."""
        return np.concatenate((problem.x0, np.zeros(3), problem.c0.ravel()))

    def motion_nodes(self, x, v, q, omega, dcm) -> NDArray:
        """Nodal values (n, 15) from positions x (n, 3) (m), angle unknowns q (n, 3) (rad) and
        attitudes C (n, 3, 3): how a closed-form motion becomes an initial guess."""
        nodal = np.empty((len(x), NODE_SIZE))
        nodal[:, X], nodal[:, Q], nodal[:, C] = x, q, np.reshape(dcm, (-1, 9))
        return nodal

    def element_terms(self, problem, model, nodal, interval_points, elements: slice, *, jacobian: bool):
        mesh = problem.mesh
        points = None if interval_points is None else interval_points[mesh.element_interval[elements]]
        ye, lengths = nodal[mesh.element_nodes[elements]], mesh.lengths[elements]
        return element.element_terms(problem, model, ye, lengths, points, jacobian=jacobian)

    def element_kernel(self, problem, model, elements: slice):
        """:func:`statetime.fem.rigid_body.element.residual_kernel` for ``elements``; none for the sliding model
        (its expansion points move with the unknowns) or where a pulse node lies among the range's unknown
        nodes (its impulse term reads C there)."""
        k, pulse_nodes = problem.mesh.order, problem.mesh.pulse_nodes
        inside = np.searchsorted(pulse_nodes, elements.stop * k) - np.searchsorted(pulse_nodes, elements.start * k,
                                                                                   side="right")  # fmt: skip
        if model.sliding_active or inside:
            return None
        lengths = problem.mesh.lengths[chord.reaching(problem.mesh, elements)]
        return ElementKernel(element.window_residual, element.chord_steps,
                             element.kernel_arguments(problem, model, lengths, None))  # fmt: skip

    def compiled_windows(self, problem, model, windows: NDArray) -> tuple:
        """The windows without a pulse node among their unknown nodes (:meth:`element_kernel`'s test)."""
        mesh = problem.mesh
        k, pulse_nodes = mesh.order, mesh.pulse_nodes
        inside = np.searchsorted(pulse_nodes, windows[1:] * k) - np.searchsorted(pulse_nodes, windows[:-1] * k,
                                                                                 side="right")  # fmt: skip
        return window_run, element.kernel_arguments(problem, model, mesh.lengths, None), inside == 0

    def natural_terms(self, problem, nodal, rows, elements: slice) -> None:
        """-m v0, -I w0 at node 0 and -C G_h, -H_h at each pulse node among the nodes lo k ..
        hi k - 1 of ``elements``, into ``rows`` (the rows of the nodes from max(lo - 1, 0) k on)."""
        k = problem.mesh.order
        offset = max(elements.start - 1, 0) * k
        if elements.start == 0:
            rows[0, X] -= problem.mass * problem.v0
            rows[0, Q] -= problem.inertia * problem.w0
        pulse_nodes = problem.mesh.pulse_nodes  # increasing
        inside = slice(*np.searchsorted(pulse_nodes, (elements.start * k, elements.stop * k)))
        nodes = pulse_nodes[inside]
        if not len(nodes):
            return
        c_pulse = np.ascontiguousarray(nodal[nodes, C].reshape(-1, 3, 3))
        impulses = np.empty((len(nodes), 3))  # C G: the compiled windows' product (its bits)
        impulses_in_n(c_pulse, np.ascontiguousarray(problem.linear_impulse[inside]), impulses)
        rows[nodes - offset, X] -= impulses
        rows[nodes - offset, Q] -= problem.angular_impulse[inside]

    def impulse_jacobian(self, problem, sink, elements: slice | None = None) -> None:
        """d(-C(t_h) G_h)/dC at every pulse node (of the pulses at the nodes of ``elements``, if
        given): single entries into ``sink`` (global indices)."""
        pulse_nodes, impulses = problem.mesh.pulse_nodes, problem.linear_impulse
        if elements is not None:
            k = problem.mesh.order
            near = slice(
                np.searchsorted(pulse_nodes, elements.start * k),
                np.searchsorted(pulse_nodes, elements.stop * k, side="right"),
            )  # increasing
            pulse_nodes, impulses = pulse_nodes[near], impulses[near]
        if not len(pulse_nodes):
            return
        rows = NODE_SIZE * pulse_nodes[:, None, None] + X.start + np.arange(3)[None, :, None]
        cols = NODE_SIZE * (pulse_nodes[:, None, None] - 1) + C.start + 3 * np.arange(3)[None, :, None]
        cols = cols + np.arange(3)[None, None, :]
        vals = -np.broadcast_to(impulses[:, None, :], cols.shape)
        sink.add_entries(np.broadcast_to(rows, cols.shape), cols, vals)

    def scales(self, problem) -> tuple[NDArray, NDArray]:
        """Row scaling (15 N,) of the cG residual and column scaling (15 N,) of the step."""
        mesh = problem.mesh
        v_ref, w_ref = reference_rates(problem)
        n = mesh.n_nodes - 1
        row_element = np.minimum(np.arange(n) // mesh.stride, mesh.n_elements - 1)
        rows = np.empty((n, NODE_SIZE))
        rows[:, X] = 1.0 / (problem.mass * v_ref)
        rows[:, Q] = 1.0 / (problem.inertia.max() * w_ref)
        rows[:, C] = 1.0 / (mesh.lengths[row_element] * w_ref)[:, None]
        cols = np.empty((n, NODE_SIZE))
        cols[:, X] = 1.0 / (v_ref * problem.duration)
        cols[:, Q] = 1.0 / (w_ref * problem.duration)
        cols[:, C] = 1.0
        return rows.ravel(), cols.ravel()

    def expansion_points(self, problem, model, nodal: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """Sliding expansion point (v_h (3), c_h) of every interval, and its expansion values
        (P + 1, POINT_SIZE) (:meth:`statetime.models.rigid_body.aero.AeroModel.expansion_values`).

        Interval 0 expands about the initial state; interval j >= 1 about the state just after
        pulse j - 1: c_h = C11 at the pulse node and v_h = x' of the interpolant at the start of
        the interval's first element.
        """
        mesh, tb = problem.mesh, problem.tables
        first = mesh.interval_first_element
        nodes = mesh.element_nodes[first]
        v_h = np.einsum("b,jbi->ji", tb.dpsi_start, nodal[nodes, X]) / mesh.lengths[first][:, None]
        c_h = nodal[nodes[:, 0], C11].copy()
        v_h[0], c_h[0] = problem.v0, problem.c0[0, 0]
        return v_h, c_h, model.expansion_values(v_h, c_h)

    def sliding_rows(self, problem, model, nodal: NDArray):
        """S_j of the sliding coupling per interval: d(V_h, c_h)/d(unknowns), split into its action
        on U_{e0} (P + 1, 2, 15 k) (e0 the interval's first element) and on the last node of
        U_{e0 - 1}, the interval's start node (P + 1, 2, 15); None when the model does not slide.
        V_h is |x'| of the interpolant at the interval's start, c_h the start node's C11."""
        if not model.sliding_active:
            return None
        mesh, tb, k = problem.mesh, problem.tables, problem.mesh.order
        v_h, _, _ = self.expansion_points(problem, model, nodal)
        first = mesh.interval_first_element
        speed = np.linalg.norm(v_h, axis=1)
        unit = v_h / np.maximum(speed, TINY_SPEED)[:, None]
        dv = unit[:, None, :] * tb.dpsi_start[None, :, None] / mesh.lengths[first][:, None, None]  # (P+1, k+1, 3)
        s_own = np.zeros((len(first), 2, k, NODE_SIZE))
        s_last = np.zeros((len(first), 2, NODE_SIZE))
        s_own[:, 0, :, X] = dv[:, 1:, :]
        s_last[:, 0, X] = dv[:, 0, :]
        s_last[:, 1, C11] = 1.0
        s_own[0], s_last[0] = 0.0, 0.0  # interval 0 expands about the fixed initial state
        return s_own.reshape(len(first), 2, NODE_SIZE * k), s_last

    def end_state(self, window) -> tuple[NDArray, ...]:
        """x, v-, q, omega-, C at the range's last node (rates recovered from the last element's
        end test row: the boundary flux, pre-pulse)."""
        problem = window.problem
        k, node = problem.mesh.order, window.hi * problem.mesh.order
        re = assembly.element_residuals(problem, window.model, window.nodal, slice(window.hi - 1, window.hi))
        v = -re[-1, k, X] / problem.mass
        w = -re[-1, k, Q] / problem.inertia
        nodal = window.nodal[node]
        return nodal[X].copy(), v, nodal[Q].copy(), w, nodal[C].reshape(3, 3).copy()

    def derive(self, solution):
        """The recovered one-sided rates at the element boundaries of ``solution.elements`` (one
        residual pass, shared by sampling and the error indicator): v_start, w_start, v_end, w_end."""
        return boundary_rates(solution.problem, solution.nodal, elements=solution.elements)

    def node_sides(self, mesh) -> NDArray | None:
        return None  # (x, q, C) are continuous: a node on a pulse takes either limit alike

    def boundary_states(self, solution):
        """The nodes and the recovered rates at the element boundaries."""
        problem, mesh = solution.problem, solution.problem.mesh
        bnodes = np.arange(0, mesh.n_nodes, mesh.order)
        v_start, w_start, v_end, w_end = solution.derived
        v_pre = np.vstack((problem.v0[None], v_end))
        w_pre = np.vstack((problem.w0[None], w_end))
        v_post = np.vstack((problem.v0[None], v_start[1:], v_end[-1:]))
        w_post = np.vstack((problem.w0[None], w_start[1:], w_end[-1:]))
        return solution.nodal[bnodes, X], solution.nodal[bnodes, C].reshape(-1, 3, 3), (v_pre, v_post), (w_pre, w_post)

    def interpolate(self, problem, nodal: NDArray, times: NDArray):
        """x, v = x', omega = q' and C of the interpolant at ``times`` (inside elements)."""
        mesh = problem.mesh
        e = np.clip(np.searchsorted(mesh.boundaries, times, side="right") - 1, 0, mesh.n_elements - 1)
        xi = (times - mesh.boundaries[e]) / mesh.lengths[e]
        psi, dpsi = lagrange(mesh.order, xi)
        ye = nodal[mesh.element_nodes[e]]
        vals = np.einsum("nb,nbc->nc", psi, ye)
        ders = np.einsum("nb,nbc->nc", dpsi, ye) / mesh.lengths[e][:, None]
        return vals[:, X], ders[:, X], ders[:, Q], vals[:, C].reshape(-1, 3, 3)

    def indicators(self, solution, elements: slice | None = None) -> tuple[float, float]:
        """The largest difference between the recovered velocity and rates at an element's end
        and the interpolant's derivatives there (m/s, rad/s): O(h^k)."""
        mesh = solution.problem.mesh
        elements = elements or solution.elements or slice(0, mesh.n_elements)
        _, _, v_end, w_end = (r[elements] for r in solution.derived)
        ye = solution.nodal[mesh.element_nodes[elements]]
        _, dpsi_end = lagrange(mesh.order, np.array([1.0]))
        rates = np.einsum("b,ebi->ei", dpsi_end[0], ye) / mesh.lengths[elements, None]
        return (float(np.max(np.linalg.norm(rates[:, X] - v_end, axis=1), initial=0.0)),
                float(np.max(np.linalg.norm(rates[:, Q] - w_end, axis=1), initial=0.0)))  # fmt: skip

    def prolong(self, coarse, nodal, fine):
        return sequencing.prolong(coarse, nodal, fine)

    def motion(self, problem, nodal: NDArray, elements: slice, xi: NDArray) -> tuple[NDArray, NDArray]:
        """The marching state of the element polynomials and its time derivative at ``xi`` (n, s) in
        each of the n elements ``elements``: x, v = x', C, w = q' and (v, x'', C', q''), each (n, s, 18)."""
        mesh = problem.mesh
        nodes = np.linspace(0.0, 1.0, mesh.order + 1)
        ye = nodal[mesh.element_nodes[elements]]  # (n, k + 1, 15)
        h = mesh.lengths[elements][:, None, None]
        psi, dpsi, ddpsi = (nodal_basis(nodes, xi, d) for d in range(3))  # (n, s, k + 1)
        # the derivatives from differences to the element's first node: the weights sum to zero, and x ~ 10 m
        # against its change over an element ~ 1e-3 m would leave x'' = O(eps |x| / h^2) of rounding
        rel = ye - ye[:, :1]
        vals = ye[:, :1] + np.einsum("nsb,nbc->nsc", psi, rel)
        ders = np.einsum("nsb,nbc->nsc", dpsi, rel) / h
        seconds = np.einsum("nsb,nbc->nsc", ddpsi, rel[:, :, np.r_[X, Q]]) / h**2
        y, dy = np.empty((*xi.shape, Y_SIZE)), np.empty((*xi.shape, Y_SIZE))
        y[..., Y_X], y[..., Y_V], y[..., Y_C], y[..., Y_W] = vals[..., X], ders[..., X], vals[..., C], ders[..., Q]
        dy[..., Y_X], dy[..., Y_V], dy[..., Y_C], dy[..., Y_W] = ders[..., X], seconds[..., :3], ders[..., C], seconds[
            ..., 3:]  # fmt: skip
        return y, dy

    def end_rate_test(self, order: int, xi: NDArray) -> NDArray:
        """The end node's shape function psi_b at ``xi`` (s,): the flux recovery's test function (module
        docstring; its weak form is m v(t_b-) = m x'(t_b) + INT_e m r_v psi_b, and I w alike)."""
        return nodal_basis(np.linspace(0.0, 1.0, order + 1), np.asarray(xi, dtype=float), 0)[..., -1]


def boundary_rates(problem, nodal: NDArray, scale: float = 1.0,
                   elements: slice | None = None) -> tuple[NDArray, NDArray, NDArray, NDArray]:  # fmt: skip
    """Recovered one-sided limits at element boundaries (the module docstring's flux recovery).

    ``elements``: recover only these (a time slab's, under MPI); the other rows are NaN.

    Returns
    -------
    v_start, w_start : ndarray, shape (n_e, 3) - v(t_e+) (m/s, N) and omega(t_e+) (rad/s, D)
        at the start of each element.
    v_end, w_end : ndarray, shape (n_e, 3) - v(t_e+1 -) and omega(t_e+1 -) at its end.
    """
    mesh = problem.mesh
    elements = elements or slice(0, mesh.n_elements)
    re = assembly.element_residuals(problem, problem.aero(scale), nodal, elements)
    k = mesh.order
    m, inertia = problem.mass, problem.inertia
    out = np.full((4, mesh.n_elements, 3), np.nan)
    out[:, elements] = re[:, 0, X] / m, re[:, 0, Q] / inertia, -re[:, k, X] / m, -re[:, k, Q] / inertia
    return out[0], out[1], out[2], out[3]


# -- the march's compiled windows (statetime.fem.chord.window_run)

X0, Q0, C0 = X.start, Q.start, C.start


@numba.njit(cache=True, nogil=True)
def window_arguments(data, first, hi):  # pragma: no cover - compiled
    """:func:`statetime.fem.rigid_body.element.kernel_arguments` of elements first .. hi - 1 from every
    element's (``data.args``): the march's compiled windows' ``window_args``."""
    tables, craft, aero, lengths = data.args
    return tables, craft, aero, lengths[first:hi]


@numba.njit(cache=True, nogil=True)
def window_natural_terms(data, nodal, lo, hi, first, out):  # pragma: no cover - compiled
    """The values to subtract from window lo .. hi - 1's rows (the nodes lo k .. hi k - 1), (n_w k 15,):
    :meth:`ContinuousGalerkin.natural_terms`, the same arithmetic (-m v0, -I w0 at node 0, -C G_h and -H_h
    at each pulse node), negated."""
    k = data.stride
    terms = np.zeros(((hi - lo) * k, nodal.shape[1]))
    motion = data.motion
    if lo == 0:
        for c in range(3):
            terms[0, X0 + c] -= motion.mass * data.v0[c]
            terms[0, Q0 + c] -= motion.inertia[c] * data.w0[c]
    product = np.empty(3)
    for h in range(np.searchsorted(data.pulse_nodes, lo * k), np.searchsorted(data.pulse_nodes, hi * k)):
        row = data.pulse_nodes[h] - lo * k
        impulse_in_n(np.ascontiguousarray(nodal[data.pulse_nodes[h], C0 : C0 + 9]).reshape((3, 3)),
                     motion.linear_impulse[h], product)  # fmt: skip
        for c in range(3):
            terms[row, X0 + c] -= product[c]
            terms[row, Q0 + c] -= motion.angular_impulse[h, c]
    flat = terms.reshape(out.shape[0])
    for i in range(out.shape[0]):
        out[i] = -flat[i]


@numba.njit(cache=True, nogil=True)
def window_end(data, nodal, lo, hi, pulse, state):  # pragma: no cover - compiled
    """The march state (21,) after window lo .. hi - 1, in place: x, q, C of its last node and v-, omega-
    recovered from its last element's end test row (:meth:`ContinuousGalerkin.end_state`, the same
    arithmetic), then the jumps of pulse ``pulse`` (-1: none)."""
    k = data.stride
    ye = np.empty((1, k + 1, nodal.shape[1]))
    for b in range(k + 1):
        ye[0, b] = nodal[(hi - 1) * k + b]
    re = np.empty_like(ye)
    element.residual_kernel(window_arguments(data, hi - 1, hi), ye, re)
    y = nodal[hi * k]
    for c in range(3):
        state[SX + c], state[SV + c] = y[X0 + c], -re[0, k, X0 + c] / data.motion.mass
        state[SQ + c], state[SW + c] = y[Q0 + c], -re[0, k, Q0 + c] / data.motion.inertia[c]
    end_attitude(data, y, pulse, state)


@numba.njit(cache=True, nogil=True)
def window_run(data, mesh, nodal, chunks, kept, carry, tests, run):  # pragma: no cover - compiled
    """:func:`statetime.fem.chord.window_run` on the cG element kernel and cG's window hooks (its cached
    specialisation)."""
    return chord.window_run(element.residual_kernel, window_arguments, window_natural_terms, window_guess,
                            window_end, data, mesh, nodal, chunks, kept, carry, tests, run)  # fmt: skip
