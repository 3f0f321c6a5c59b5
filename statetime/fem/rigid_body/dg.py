"""The rigid body's discontinuous Galerkin in time (``[statetime] formulation = "dg"``): element residuals and
exact element Jacobians, one compiled loop over elements, and the formulation's own reading
of its nodal solution (docs/formulation.md, section 6).

The state is the first-order system y = (x, v, C, w) (the marching state,
:mod:`statetime.models.rigid_body.state`), a polynomial of degree k on each element, discontinuous at element
boundaries. With phi_a (a = 0..k) the Lagrange basis on the element's own nodes, y+ its start
value and y^ the upwind value (the previous element's end value, plus the pulse's jump where a
pulse sits on the boundary), element e's equations are

    Rx[a] =   INT (x' - v) phi_a              + (x+ - x^) phi_a(0)
    Rv[a] =   INT (m v' - C F_D - m g_N) phi_a + m (v+ - v^) phi_a(0),   m v^ = m v- + C- G_h
    Rw[a] =   INT (I w' + w x h - M_D) phi_a  + I (w+ - w^) phi_a(0),    I w^ = I w- + H_h
    RC[a] =   INT (C' - C [w x]) phi_a        + (C+ - C-) phi_a(0)

with h = I w + I1 s d1 (the despun frame's momentum, as in the cG Euler rows). Element e reads
only its own nodes and one earlier node (the upwind one), so the Jacobian is block lower
bidiagonal in time and every block machinery of the cG system runs it unchanged.

Kernel arrays use the mesh's stride s = k + 1 (:mod:`statetime.fem.mesh`): ``ye[e, 0]`` is the
upwind node, ``ye[e, 1 + b]`` the own nodes; the k + 1 equations sit in the row slots 0..k and
slot k + 1 is zero (no equation is shared with the next element, unlike cG's end test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.fem import chord
from statetime.fem.basis import nodal_basis
from statetime.fem.dg import DGFamily, basis, node_positions
from statetime.fem.formulation import ElementKernel
from statetime.fem.rigid_body.formulation import RigidFormulation
from statetime.fem.rigid_body.gauss import (
    GENERATORS,
    KernelTables,
    Layout,
    gauss_point_integrator,
    point_inputs,
)
from statetime.fem.rigid_body.window import SQ, SV, SW, SX, Slots, end_attitude, no_natural_terms, window_guess
from statetime.fem.system import reference_rates
from statetime.models.rigid_body.aero import TINY_SPEED, AeroModel
from statetime.models.rigid_body.pulses import rate_jump, velocity_jump
from statetime.models.rigid_body.state import C11, DG_NODE_SIZE, C, V, W, X
from statetime.quadrature import gauss_legendre

X0, V0, C0, W0 = X.start, V.start, C.start, W.start  # first slot of each field, for the compiled loop
JUMP_SIZE = (V.stop - V.start) + (W.stop - W.start)  # per element: G_h / m (D frame) and H_h / I of its pulse


@dataclass(frozen=True)
class DGTables:
    """Tables of one dG element of degree ``order`` on [0, 1].

    weights (G,); phi, dphi (G, k+1) - the own nodes' Lagrange basis and d/dxi at the Gauss
    points; phi_start (k+1,), phi_end (k+1,) - at xi = 0 and 1; dmat (k+1, k+1) =
    INT phi_a phi_b' + phi_a(0) phi_b(0): the time derivative and the upwind term on the own
    nodes (exact: degree 2k - 1).
    """

    order: int
    weights: NDArray
    phi: NDArray
    dphi: NDArray
    phi_start: NDArray
    phi_end: NDArray
    dmat: NDArray


def element_tables(order: int, points: int) -> DGTables:
    xi, w = gauss_legendre(points)
    phi, dphi = basis(order, xi)
    ends, _ = basis(order, np.array([0.0, 1.0]))
    dmat = (w[:, None] * phi).T @ dphi + np.outer(ends[0], ends[0])
    assert np.allclose(ends[1], np.eye(order + 1)[-1]) and node_positions(order)[-1] == 1.0
    return DGTables(order=order, weights=w, phi=phi, dphi=dphi, phi_start=ends[0], phi_end=ends[1], dmat=dmat)


# dG's layout: kinematics at X, Newton at V, Euler at W, Poisson at C; v, w nodal; slot 0 the upwind node
LAYOUT = Layout(newton=V0, euler=W0, poisson=C0, kinematics=X0, velocity=V0, rate=W0, own=1,
                rates_are_derivatives=False, clears=False)  # fmt: skip
# elements whose linear terms are written before their Gauss points are added: a block's Jacobians
# (41 KB each at k = 2) stay in cache between the two
BLOCK_ELEMENTS = 8
_gauss_residual, _gauss_jacobian = gauss_point_integrator(LAYOUT, False), gauss_point_integrator(LAYOUT, True)


@numba.njit(cache=True, nogil=True)
def _kernel(tables, phi0, dmat, craft, aero, ye, h, jump, xi, phi_pulse, want_jac, re, je, je_ext):  # pragma: no cover
    """Residual ``re`` (n, k+2, 18) and, with ``want_jac``, Jacobian ``je`` (n, k+2, 18, k+2, 18)
    and sliding columns ``je_ext`` (n, k+2, 18, 2) of n elements, written in full, from the
    nodal values ye (n, k+2, 18) (slot 0 upwind, 1..k+1 own), lengths h (n,), each element's
    pulse jump (n, JUMP_SIZE), where the pulse sits xi (n,) (0: on the start boundary, the jump
    of the upwind value; inside: the jump in the weak form, tested at xi) and the tests there
    phi_pulse (n, k+1); ``phi0`` (k+1,) the tests at the start, ``dmat`` (DGTables). The
    Gauss-point terms are the one point law's (statetime.fem.rigid_body.gauss); the linear time derivative,
    the upwind value and the pulse are added here. The formulas are the module docstring's,
    differentiated by hand."""
    mass, inertia = craft[0], craft[1]
    n, k1, ns = ye.shape[0], phi0.shape[0], ye.shape[2]
    has_ext = aero[1]
    yhat = np.empty(ns)
    rel = np.empty((k1, ns))  # an element's own values less its upwind value
    factor = np.ones(ns)  # each row's coefficient of y': 1 (x, C), m (v), I (w)
    for i in range(3):
        factor[V0 + i] = mass
        factor[W0 + i] = inertia[i]
    has_loads, moment_rows, law, k_aero, point = aero[0], aero[2], aero[3], aero[4], aero[5]
    for lo in range(0, n, BLOCK_ELEMENTS):  # a block's linear terms, then its Gauss points, while in cache
        hi = min(lo + BLOCK_ELEMENTS, n)
        for e in range(lo, hi):
            re[e] = 0.0
            if want_jac:
                je[e] = 0.0
                if has_ext:
                    je_ext[e] = 0.0
            # the upwind value: the previous end value, with the pulse's jump in v and w when the
            # pulse is on the start boundary
            upwind = xi[e] == 0.0
            for fld in range(ns):
                yhat[fld] = ye[e, 0, fld]
            if upwind:
                for i in range(3):
                    acc = 0.0
                    for j in range(3):
                        acc += ye[e, 0, C0 + 3 * i + j] * jump[e, j]
                    yhat[V0 + i] += acc
                    yhat[W0 + i] += jump[e, 3 + i]
            # sum_b dmat[a, b] y_b - phi0[a] y^ on the differences y_b - y^ (sum_b dmat[a, b] = phi0[a]): from
            # the values themselves the rounding is eps |y|, the same from element to element while y changes
            # little, and it drifted the 15 s flight's height by 1e-9 m
            for b in range(k1):
                for fld in range(ns):
                    rel[b, fld] = ye[e, 1 + b, fld] - yhat[fld]
            for a in range(k1):
                for fld in range(ns):
                    acc = 0.0
                    for b in range(k1):
                        acc += dmat[a, b] * rel[b, fld]
                    re[e, a, fld] = factor[fld] * acc
                if want_jac:
                    for fld in range(ns):
                        je[e, a, fld, 0, fld] = -factor[fld] * phi0[a]
                        for b in range(k1):
                            je[e, a, fld, 1 + b, fld] = factor[fld] * dmat[a, b]
                    if upwind:
                        for i in range(3):  # m v^ = m v- + C- G: on the upwind C
                            for j in range(3):
                                je[e, a, V0 + i, 0, C0 + 3 * i + j] -= mass * phi0[a] * jump[e, j]
                if not upwind:  # - m C(t_h) G phi_a(t_h), - H phi_a(t_h): the pulse tested where it acts
                    pa = phi_pulse[e, a]
                    for i in range(3):
                        acc = 0.0
                        for j in range(3):
                            c_ij = 0.0
                            for b in range(k1):
                                c_ij += phi_pulse[e, b] * ye[e, 1 + b, C0 + 3 * i + j]
                            acc += c_ij * jump[e, j]
                        re[e, a, V0 + i] -= mass * pa * acc
                        re[e, a, W0 + i] -= inertia[i] * pa * jump[e, 3 + i]
                        if want_jac:
                            for j in range(3):
                                for b in range(k1):
                                    je[e, a, V0 + i, 1 + b, C0 + 3 * i + j] -= mass * pa * phi_pulse[e, b] * jump[e, j]
        block = (has_loads, has_ext, moment_rows, law, k_aero, point[lo:hi] if has_ext else point)
        if want_jac:
            _gauss_jacobian(tables, craft, block, ye[lo:hi], h[lo:hi], re[lo:hi], je[lo:hi], je_ext[lo:hi])
        else:
            _gauss_residual(tables, craft, block, ye[lo:hi], h[lo:hi], re[lo:hi], je, je_ext)


def element_pulses(problem) -> tuple[NDArray, NDArray, NDArray]:
    """What the kernel needs of the pulses, for every element (computed once per problem: the
    formulation's ``prepare``, kept as ``Problem.prepared``): the jump (n_e, JUMP_SIZE), G_h / m
    and H_h / I for an element that opens interval j >= 1 (pulse h = j - 1), zero for every other;
    where the pulse sits in it (n_e,), 0 on its start boundary (the jump of the upwind value), xi in
    (0, 1) inside (the jump in the weak form, ``pulse_offset``); and the tests there (n_e, k + 1)
    (read where xi > 0)."""
    mesh = problem.mesh
    jumps, xi = np.zeros((mesh.n_elements, JUMP_SIZE)), np.zeros(mesh.n_elements)
    opens = mesh.interval_first_element[1:]  # the first element of each interval j >= 1: pulse j - 1
    jumps[opens, :3] = problem.linear_impulse / problem.mass
    jumps[opens, 3:] = rate_jump(problem.angular_impulse, problem.inertia)
    xi[opens] = mesh.pulse_xi
    return jumps, xi, basis(mesh.order, xi)[0]


def kernel_arguments(problem, model: AeroModel, interval_points: NDArray | None, elements: slice) -> tuple:
    """What :func:`_kernel` takes besides the nodal values and the outputs, for ``elements``: (tables,
    phi0, dmat, craft, aero, lengths, jumps, xi, phi_pulse)."""
    mesh, tb = problem.mesh, problem.tables
    points = interval_points[mesh.element_interval[elements]] if model.sliding_active else None
    no_matrix = np.zeros((1, 1))  # dG's linear terms are its kernel's own (dmat, the upwind value)
    tables = KernelTables(tb.weights, tb.phi, tb.dphi, tb.phi, no_matrix, no_matrix, GENERATORS)  # Poisson tests: phi
    craft, aero = point_inputs(problem, model, points)
    jumps, xi, phi_pulse = (np.ascontiguousarray(a[elements]) for a in problem.prepared)
    return (tables, tb.phi_start, tb.dmat, craft, aero, np.ascontiguousarray(mesh.lengths[elements]), jumps, xi,
            phi_pulse)  # fmt: skip


@numba.njit(cache=True, nogil=True)
def residual_kernel(args, ye, re):  # pragma: no cover - compiled
    """The residual re (n, k+2, 18) of n elements from their nodal values ye (n, k+2, 18): the compiled form
    of :func:`element_terms` (its :data:`statetime.fem.formulation.ElementKernel`); ``args`` is
    :func:`kernel_arguments`'."""
    tables, phi0, dmat, craft, aero, h, jumps, xi, phi_pulse = args
    _kernel(tables, phi0, dmat, craft, aero, ye, h, jumps, xi, phi_pulse, False, re, np.empty((1, 1, 1, 1, 1)),
            np.empty((1, 1, 1, 1)))  # fmt: skip


@numba.njit(cache=True, nogil=True)
def window_residual(rows, u, out):  # pragma: no cover - compiled
    """:func:`statetime.fem.chord.window_residual` on :func:`residual_kernel` (its cached specialisation)."""
    chord.window_residual(residual_kernel, rows, u, out)


@numba.njit(cache=True, nogil=True)
def chord_steps(rows, chunks, kept, scales, start, history, tests):  # pragma: no cover - compiled
    """:func:`statetime.fem.chord.chord_steps` on :func:`residual_kernel` (its cached specialisation)."""
    return chord.chord_steps(residual_kernel, rows, chunks, kept, scales, start, history, tests)


@numba.njit(cache=True, nogil=True)
def window_arguments(data, first, hi):  # pragma: no cover - compiled
    """:func:`kernel_arguments` of elements first .. hi - 1 from every element's (``data.args``): the march's
    compiled windows' ``window_args``."""
    tables, phi0, dmat, craft, aero, h, jumps, xi, phi_pulse = data.args
    return tables, phi0, dmat, craft, aero, h[first:hi], jumps[first:hi], xi[first:hi], phi_pulse[first:hi]


@numba.njit(cache=True, nogil=True)
def window_end(data, nodal, lo, hi, pulse, state):  # pragma: no cover - compiled
    """The march state (21,) after window lo .. hi - 1, in place: x, v-, q = 0, omega-, C of its last node
    (:meth:`DiscontinuousGalerkin.end_state`), then the jumps of pulse ``pulse`` (-1: none)."""
    y = nodal[hi * data.stride]
    for c in range(3):
        state[SX + c], state[SV + c], state[SQ + c], state[SW + c] = y[X0 + c], y[V0 + c], 0.0, y[W0 + c]
    end_attitude(data, y, pulse, state)


@numba.njit(cache=True, nogil=True)
def window_run(data, mesh, nodal, chunks, kept, carry, tests, run):  # pragma: no cover - compiled
    """:func:`statetime.fem.chord.window_run` on :func:`residual_kernel` and dG's window hooks (its cached
    specialisation)."""
    return chord.window_run(residual_kernel, window_arguments, no_natural_terms, window_guess, window_end, data,
                            mesh, nodal, chunks, kept, carry, tests, run)  # fmt: skip


def element_terms(problem, model: AeroModel, nodal: NDArray, interval_points: NDArray | None, elements: slice, *,
                  jacobian: bool):  # fmt: skip
    """Residual (and Jacobian) of the dG elements ``elements``: re (n, k+2, 18); je
    (n, k+2, 18, k+2, 18) or None; je_ext (n, k+2, 18, 2) or None (sliding)."""
    mesh = problem.mesh
    ye = np.ascontiguousarray(nodal[mesh.element_nodes[elements]], dtype=float)
    n, s1 = ye.shape[0], ye.shape[1]
    sliding = model.sliding_active
    re = np.empty((n, s1, DG_NODE_SIZE))
    je = np.empty((n, s1, DG_NODE_SIZE, s1, DG_NODE_SIZE) if jacobian else (1, 1, 1, 1, 1))
    je_ext = np.empty((n, s1, DG_NODE_SIZE, 2) if jacobian and sliding else (1, 1, 1, 1))
    tables, phi0, dmat, craft, aero, h, jumps, xi, phi_pulse = kernel_arguments(problem, model, interval_points,
                                                                                elements)  # fmt: skip
    _kernel(tables, phi0, dmat, craft, aero, ye, h, jumps, xi, phi_pulse, jacobian, re, je, je_ext)
    if not jacobian:
        return re, None, None
    return re, je, je_ext if sliding else None


# -- the formulation's reading of its nodal solution


def nodal_states(x: NDArray, v: NDArray, omega: NDArray, dcm: NDArray) -> NDArray:
    """dG nodal values (n, 18) from x, v (n, 3), omega (n, 3) (D, rad/s) and C (n, 3, 3)."""
    nodal = np.empty((len(x), DG_NODE_SIZE))
    nodal[:, X], nodal[:, V], nodal[:, W], nodal[:, C] = x, v, omega, np.reshape(dcm, (-1, 9))
    return nodal


def node_sides(mesh) -> NDArray:
    """Which limit each node takes at a boundary time (n_nodes,): -1 for an element's end node
    (t-), +1 for the others (its start node is t+); node 0 is the initial state (+1)."""
    side = np.ones(mesh.n_nodes, dtype=int)
    side[mesh.end_nodes[1:]] = -1
    return side


def scales(problem) -> tuple[NDArray, NDArray]:
    """Newton's row scaling (18 N,) of the dG residual and column scaling (18 N,) of the step:
    the rows in the units of their field (x: m over v_ref h; v: momentum; w: I w_ref; C: h w_ref),
    the columns x over v_ref T, v over v_ref, w over w_ref, C one."""
    mesh = problem.mesh
    v_ref, w_ref = reference_rates(problem)
    n = mesh.n_nodes - 1
    h = mesh.lengths[np.minimum(np.arange(n) // mesh.stride, mesh.n_elements - 1)]
    rows = np.empty((n, DG_NODE_SIZE))
    rows[:, X] = 1.0 / (v_ref * h)[:, None]
    rows[:, V] = 1.0 / (problem.mass * v_ref)
    rows[:, W] = 1.0 / (problem.inertia.max() * w_ref)
    rows[:, C] = 1.0 / (h * w_ref)[:, None]
    cols = np.empty((n, DG_NODE_SIZE))
    cols[:, X] = 1.0 / (v_ref * problem.duration)
    cols[:, V] = 1.0 / v_ref
    cols[:, W] = 1.0 / w_ref
    cols[:, C] = 1.0
    return rows.ravel(), cols.ravel()


def expansion_points(problem, model, nodal: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Sliding expansion point of every interval: v_h (P + 1, 3) and c_h (P + 1,) at the start
    node (t+, post-pulse) of the interval's first element; interval 0 the initial state."""
    mesh = problem.mesh
    start = mesh.element_nodes[mesh.interval_first_element, 1]
    v_h, c_h = nodal[start, V].copy(), nodal[start, C11].copy()
    v_h[0], c_h[0] = problem.v0, problem.c0[0, 0]
    return v_h, c_h, model.expansion_values(v_h, c_h)


def sliding_rows(problem, model, nodal: NDArray):
    """S_j (:func:`statetime.fem.assembly.sliding_rows`): V_h = |v| and c_h = C11 of the first
    own node of the interval's first element, so S_j acts on U_{e0} only (s_last is zero)."""
    if not model.sliding_active:
        return None
    mesh = problem.mesh
    v_h, _, _ = expansion_points(problem, model, nodal)
    p1, m = len(mesh.interval_first_element), DG_NODE_SIZE * mesh.stride
    unit = v_h / np.maximum(np.linalg.norm(v_h, axis=1), TINY_SPEED)[:, None]
    s_own = np.zeros((p1, 2, m))
    s_own[:, 0, V] = unit
    s_own[:, 1, C11] = 1.0
    s_own[0] = 0.0  # interval 0 expands about the fixed initial state
    return s_own, np.zeros((p1, 2, DG_NODE_SIZE))


def interpolate(problem, nodal: NDArray, times: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """x, v, omega and C of the element polynomials at ``times`` (inside elements)."""
    mesh = problem.mesh
    e = np.clip(np.searchsorted(mesh.boundaries, times, side="right") - 1, 0, mesh.n_elements - 1)
    xi = (times - mesh.boundaries[e]) / mesh.lengths[e]
    phi, _ = basis(mesh.order, xi)
    vals = np.einsum("nb,nbc->nc", phi, nodal[mesh.element_nodes[e, 1:]])
    return vals[:, X], vals[:, V], vals[:, W], vals[:, C].reshape(-1, 3, 3)


def boundary_states(problem, nodal: NDArray):
    """Element-boundary states from the end values (the superconvergent ones): x (n_e+1, 3),
    C (n_e+1, 3, 3), and v, omega as (pre, post) pairs (n_e+1, 3); post = pre plus the pulse's
    jump on a pulse boundary (the upwind value the next element starts from)."""
    mesh = problem.mesh
    ends = nodal[mesh.end_nodes]
    v_pre, w_pre = ends[:, V].copy(), ends[:, W].copy()
    v_post, w_post = v_pre.copy(), w_pre.copy()
    on_boundary = mesh.pulse_xi == 0.0  # a pulse inside an element is no boundary's
    b = (mesh.pulse_nodes // mesh.stride)[on_boundary]  # the boundary index of each pulse
    dcm = ends[:, C].reshape(-1, 3, 3)
    v_post[b] += velocity_jump(dcm[b], problem.linear_impulse[on_boundary], problem.mass)
    w_post[b] += rate_jump(problem.angular_impulse[on_boundary], problem.inertia)
    return ends[:, X], dcm, (v_pre, v_post), (w_pre, w_post)


def upwind_jumps(problem, nodal: NDArray, elements: slice | None = None) -> tuple[float, float]:
    """dG's error indicators (m/s, rad/s): the largest jump |y(t_e+) - y^| in v and w between an
    element's start value and its upwind value over ``elements`` (O(h^(k+1)), the polynomials'
    own error; the end values are O(h^(2k+1)))."""
    mesh = problem.mesh
    elements = elements or slice(0, mesh.n_elements)
    ye = nodal[mesh.element_nodes[elements]]
    start = np.einsum("b,ebi->ei", problem.tables.phi_start, ye[:, 1:])
    up = ye[:, 0]
    jumps, xi = (a[elements].copy() for a in problem.prepared[:2])
    jumps[xi > 0] = 0.0  # a pulse inside an element: no jump at its start
    dv = start[:, V] - up[:, V] - velocity_jump(up[:, C].reshape(-1, 3, 3), jumps[:, :3], 1.0)  # jumps: G / m
    dw = start[:, W] - up[:, W] - jumps[:, 3:]
    return (float(np.max(np.linalg.norm(dv, axis=1), initial=0.0)),
            float(np.max(np.linalg.norm(dw, axis=1), initial=0.0)))  # fmt: skip


def prolong(coarse, nodal: NDArray, fine) -> NDArray:
    """A coarse dG solution's polynomials at the fine dG mesh's nodes, each node from the coarse
    element on its side of a boundary (end nodes from the left, the others from the right)."""
    t, side = fine.node_times, node_sides(fine)
    left = np.searchsorted(coarse.boundaries, t, side="left") - 1
    right = np.searchsorted(coarse.boundaries, t, side="right") - 1
    element = np.clip(np.where(side < 0, left, right), 0, coarse.n_elements - 1)
    xi = np.clip((t - coarse.boundaries[element]) / coarse.lengths[element], 0.0, 1.0)
    phi, _ = basis(coarse.order, xi)
    out = np.einsum("nb,nbi->ni", phi, nodal[coarse.element_nodes[element, 1:]])
    out[0] = nodal[0]
    return out


class DiscontinuousGalerkin(RigidFormulation, DGFamily):
    """The rigid body's dG(k), k = 0-4, on the first-order system y = (x, v, C, w), upwind: orders 2k + 1
    at the element ends, k + 1 between them (docs/formulation.md, section 6)."""

    node_size = DG_NODE_SIZE
    slots = Slots(x=X.start, v=V.start, q=-1, w=W.start, c=C.start)  # the march's guess (no angle unknowns)
    unknowns_formula = "18 (k + 1)"
    shared_rows = False
    banded = False
    pulse_inside = True  # the jump enters the weak form through the tests where the pulse acts
    backends = ("block", "scan")  # the assembled band storage is written for the continuous layout
    kinematics = ()  # no angle unknowns: C's equation is tested like the others
    indicator = "the element polynomials' start and upwind "
    style = {"nodes": ":^", "interior": ":^"}  # per kinematics, or per where when it has none

    @classmethod
    def describe(cls, settings) -> str:
        offset = f", pulses inside elements at {settings.pulse_offset:g}" if settings.pulse_offset else ""
        return f"discontinuous Galerkin dG({settings.order}) (first-order system, upwind){offset}"

    def tables(self, order: int, points: int, kinematics: str):
        return element_tables(order, points)

    def prepare(self, problem):
        return element_pulses(problem)

    def prescribed_node(self, problem) -> NDArray:
        """Node 0: the initial state y0 (18,)."""
        return nodal_states(problem.x0[None], problem.v0[None], problem.w0[None], problem.c0[None])[0]

    def motion_nodes(self, x, v, q, omega, dcm) -> NDArray:
        return nodal_states(x, v, omega, dcm)

    def element_terms(self, problem, model, nodal, interval_points, elements: slice, *, jacobian: bool):
        return element_terms(problem, model, nodal, interval_points, elements, jacobian=jacobian)

    def element_kernel(self, problem, model, elements: slice):
        """:func:`residual_kernel` for ``elements``; none for the sliding model (its expansion points move with
        the unknowns). The pulses are inside the kernel: dG has no natural terms."""
        if model.sliding_active:
            return None
        return ElementKernel(window_residual, chord_steps, kernel_arguments(problem, model, None, elements))

    def compiled_windows(self, problem, model, windows: NDArray) -> tuple:
        """Every window: the pulses are inside the kernel."""
        arguments = kernel_arguments(problem, model, None, slice(0, problem.mesh.n_elements))
        return window_run, arguments, np.ones(len(windows) - 1, dtype=bool)

    def scales(self, problem) -> tuple[NDArray, NDArray]:
        return scales(problem)

    def expansion_points(self, problem, model, nodal: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        return expansion_points(problem, model, nodal)

    def sliding_rows(self, problem, model, nodal: NDArray):
        return sliding_rows(problem, model, nodal)

    def end_state(self, window) -> tuple[NDArray, ...]:
        """x, v-, q = 0 (no angle unknowns), omega-, C: the range's last node, its end value."""
        y = window.nodal[window.hi * window.problem.mesh.stride]
        return y[X].copy(), y[V].copy(), np.zeros(3), y[W].copy(), y[C].reshape(3, 3).copy()

    def node_sides(self, mesh) -> NDArray:
        return node_sides(mesh)

    def boundary_states(self, solution):
        return boundary_states(solution.problem, solution.nodal)

    def interpolate(self, problem, nodal: NDArray, times: NDArray):
        return interpolate(problem, nodal, times)

    def indicators(self, solution, elements: slice | None = None) -> tuple[float, float]:
        return upwind_jumps(solution.problem, solution.nodal, elements or solution.elements)

    def prolong(self, coarse, nodal: NDArray, fine) -> NDArray:
        return prolong(coarse, nodal, fine)

    def motion(self, problem, nodal: NDArray, elements: slice, xi: NDArray) -> tuple[NDArray, NDArray]:
        """The element polynomials (the marching state itself) and their time derivative at ``xi`` (n, s)
        in each of the n elements ``elements``, each (n, s, 18)."""
        mesh = problem.mesh
        nodes = node_positions(mesh.order)
        ye = nodal[mesh.element_nodes[elements, 1:]]  # the own nodes (n, k + 1, 18)
        h = mesh.lengths[elements][:, None, None]
        phi, dphi = nodal_basis(nodes, xi), nodal_basis(nodes, xi, 1)
        rel = ye - ye[:, :1]  # differences to the first own node: the derivative's rounding stays O(eps |dy|)
        return ye[:, :1] + np.einsum("nsb,nbc->nsc", phi, rel), np.einsum("nsb,nbc->nsc", dphi, rel) / h
