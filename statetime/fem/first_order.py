"""cG and dG in time for any model's first-order law y' = f(t, y; p) with pulses y+ = y- + g(y-): the
discretisation generic over the model (docs/formulation.md, section 7).

A model that gives a compiled point law (:class:`statetime.models.base.PointLaw`) is solved by these
kernels, closed over its f, df/dy, pulse increment g and dg/dy (numba dispatchers passed as arguments,
so each model's kernel is compiled for its own law). On element e, with z_0 the element's start value
(the previous element's end value, plus the pulse's increment where a pulse opens the element) and
z_1 .. z_s its own nodal values, both formulations are

    R_a = INT_e (y' - f(t, y)) tau_a dt + (jump term)  =  sum_b L[a, b] z_b - h sum_g w_g T[g, a] f(t_g, y_g),

    y_g = sum_b P[g, b] z_b,

with the tables of :func:`tables`:

- dG(k): y a polynomial of degree k on its own k + 1 nodes (a / k), discontinuous; the tests tau_a its
  own Lagrange basis, the start value weakly: R_a = INT (y' - f) phi_a + (y(t_e+) - z_0) phi_a(0)
  (Radau IIA at the nodes, nodal order 2k + 1).
- cG(k): y continuous from the start value z_0 through its k own nodes (a / k, a = 1..k); the tests the
  Legendre polynomials P_0 .. P_(k-1) (Gauss collocation at the nodes, nodal order 2k).

Element e reads only its own nodes and one earlier node (slot 0: the previous element's end node), so
its Jacobian is block lower bidiagonal in time and the whole-flight Newton, the block sweep, the march
and sampling run it as they run the rigid body's kernels. The rigid body keeps kernels of its own
(:mod:`statetime.fem.rigid_body.cg`, :mod:`statetime.fem.rigid_body.dg`: the despun frame, cG's second-order
kinematics, the sliding loads); a model with a point law and no kernels of its own is solved by these.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.errors import ScenarioError
from statetime.fem.basis import lagrange, legendre_tests, nodal_basis
from statetime.fem.cg import CGFamily
from statetime.fem.dg import DGFamily, node_positions
from statetime.fem.dg import basis as dg_basis
from statetime.fem.formulation import BOUNDARY_MATCH
from statetime.fem.mesh import TemporalMesh
from statetime.models import model_of
from statetime.quadrature import default_points, gauss_legendre
from statetime.solvers import States


@dataclass(frozen=True)
class FirstOrderTables:
    """One element's tables on [0, 1] (the module docstring's L, P, T), for ``stride`` + 1 node slots
    (slot 0: the start value z_0).

    order : k; xi, weights (G,) - Gauss points and weights; lin (s, s + 1) - L; trial (G, s + 1) - P;
    tests (G, s) - T; positions (s + 1,) - where each slot's node sits (slot 0: the start, 0).
    """

    order: int
    xi: NDArray
    weights: NDArray
    lin: NDArray
    trial: NDArray
    tests: NDArray
    positions: NDArray


def dg_tables(order: int, points: int) -> FirstOrderTables:
    """dG(k): own nodes :func:`statetime.fem.dg.node_positions`, tests their Lagrange basis, the start
    value z_0 tested at xi = 0."""
    xi, w = gauss_legendre(points)
    phi, dphi = dg_basis(order, xi)
    start, _ = dg_basis(order, np.array([0.0]))
    k1 = order + 1
    lin = np.zeros((k1, k1 + 1))
    lin[:, 0] = -start[0]
    lin[:, 1:] = (w[:, None] * phi).T @ dphi + np.outer(start[0], start[0])
    trial = np.zeros((len(xi), k1 + 1))
    trial[:, 1:] = phi
    return FirstOrderTables(order=order, xi=xi, weights=w, lin=lin, trial=trial, tests=phi,
                            positions=np.concatenate(([0.0], node_positions(order))))  # fmt: skip


def cg_tables(order: int, points: int) -> FirstOrderTables:
    """cG(k): the Lagrange basis on a / k through the start value and the k own nodes, tests P_0 .. P_(k-1)."""
    xi, w = gauss_legendre(points)
    phi, dphi = lagrange(order, xi)
    tests = legendre_tests(order, xi)
    return FirstOrderTables(order=order, xi=xi, weights=w, lin=(w[:, None] * tests).T @ dphi, trial=phi, tests=tests,
                            positions=np.linspace(0.0, 1.0, order + 1))  # fmt: skip


@numba.njit(nogil=True)
def _kernel(
    f, jac, jump, jump_jac, p, impulses, xi, weights, lin, trial, tests, ye, t0, h, pulse, want_jac, re, je
):  # pragma: no cover - compiled
    """Residual ``re`` (n, s + 1, n_y) and, with ``want_jac``, Jacobian ``je`` (n, s + 1, n_y, s + 1, n_y) of
    n elements, written in full, from their nodal values ``ye`` (n, s + 1, n_y) (slot 0 the previous end
    node), start times t0 and lengths h (n,), and ``pulse`` (n,): the row of ``impulses`` of the pulse that
    opens each element (-1: none). Rows in slots 0 .. s - 1; slot s is zero (no row is shared)."""
    n, slots, ny = ye.shape
    nt, ng = lin.shape[0], weights.shape[0]
    z = np.empty((slots, ny))
    yg = np.empty(ny)
    for e in range(n):
        re[e] = 0.0
        if want_jac:
            je[e] = 0.0
        for b in range(slots):
            for i in range(ny):
                z[b, i] = ye[e, b, i]
        opened = pulse[e] >= 0
        if opened:  # the start value: the end value before, plus the pulse's increment
            z[0] += jump(ye[e, 0], impulses[pulse[e]], p)
        for a in range(nt):
            for i in range(ny):
                acc = 0.0
                for b in range(slots):
                    acc += lin[a, b] * z[b, i]
                re[e, a, i] = acc
            if want_jac:
                for b in range(slots):
                    for i in range(ny):
                        je[e, a, i, b, i] = lin[a, b]
        for g in range(ng):
            for i in range(ny):
                acc = 0.0
                for b in range(slots):
                    acc += trial[g, b] * z[b, i]
                yg[i] = acc
            t = t0[e] + xi[g] * h[e]
            fg = f(t, yg, p)
            for a in range(nt):
                c = h[e] * weights[g] * tests[g, a]
                for i in range(ny):
                    re[e, a, i] -= c * fg[i]
            if want_jac:
                jg = jac(t, yg, p)
                for a in range(nt):
                    for b in range(slots):
                        c = h[e] * weights[g] * tests[g, a] * trial[g, b]
                        if c != 0.0:
                            for i in range(ny):
                                for j in range(ny):
                                    je[e, a, i, b, j] -= c * jg[i, j]
        if want_jac and opened:  # d z_0 / d y_0 = 1 + dg/dy: the chain rule on slot 0's columns
            dj = jump_jac(ye[e, 0], impulses[pulse[e]], p)
            for a in range(nt):
                row = je[e, a, :, 0, :].copy()
                for i in range(ny):
                    for j in range(ny):
                        acc = 0.0
                        for m in range(ny):
                            acc += row[i, m] * dj[m, j]
                        je[e, a, i, 0, j] += acc


@numba.njit(nogil=True)
def _march_nodes(f, jump, p, impulses, t, jump_after, y0, substeps, out):  # pragma: no cover - compiled
    """A first guess at nodes of times ``t`` (n,) (non-decreasing) from y0 at t[0]: classic RK4 with
    ``substeps`` steps between consecutive nodes, the pulse increment of ``impulses[jump_after[i]]``
    applied after node i is stored (-1: none). ``out`` (n, n_y)."""
    y = y0.copy()
    out[0] = y
    for i in range(1, t.shape[0]):
        if jump_after[i - 1] >= 0:
            y = y + jump(y, impulses[jump_after[i - 1]], p)
        step = (t[i] - t[i - 1]) / substeps
        if step > 0.0:
            for s in range(substeps):
                ts = t[i - 1] + s * step
                k1 = f(ts, y, p)
                k2 = f(ts + 0.5 * step, y + 0.5 * step * k1, p)
                k3 = f(ts + 0.5 * step, y + 0.5 * step * k2, p)
                k4 = f(ts + step, y + step * k3, p)
                y = y + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out[i] = y


# RK4 steps between consecutive nodes of the first guess: the guess only has to fall in Newton's basin
GUESS_SUBSTEPS = 2


@dataclass(frozen=True)
class LawAtScale:
    """The point law at one continuation scale, where the rigid body's kernels take its aerodynamic model:
    ``parameters`` the law's with the continued ones scaled; it has no sliding expansion points."""

    parameters: NDArray
    enabled: bool  # the law has a continuation parameter (the stages scale something)
    sliding_active: bool = False


@dataclass(frozen=True)
class FirstOrderProblem:
    """Everything the generic kernels need besides the unknowns (the rigid body's is
    :class:`statetime.fem.rigid_body.problem.Problem`).

    body : the scenario's model; law : its :class:`statetime.models.base.PointLaw`; y0 (n_y,) the initial
    state; y_ref (n_y,) each value's reference magnitude (Newton's scales, per field); duration s.
    """

    mesh: TemporalMesh
    tables: FirstOrderTables
    duration: float
    body: object
    law: object
    y0: NDArray
    y_ref: NDArray

    @classmethod
    def from_scenario(cls, scenario, boundaries: NDArray | None = None) -> FirstOrderProblem:
        st = scenario.statetime
        mesh = TemporalMesh.from_scenario(scenario, boundaries)
        body = model_of(scenario)
        law = body.point_law()
        times = np.asarray(body.pulse_times(), dtype=float)
        if not np.array_equal(times, np.asarray(scenario.pulses.times, dtype=float)):
            raise ScenarioError(scenario.source, "pulses.times", f"model {body.name!r} pulses at other times than "
                                "the pulse table's, on which the mesh's boundaries are laid")  # fmt: skip
        if len(law.impulses) != len(times):
            raise ScenarioError(scenario.source, "pulses", f"model {body.name!r} gives {len(law.impulses)} impulse "
                                f"rows for {len(times)} pulses")  # fmt: skip
        points = st.quadrature_points or default_points(mesh.order)
        y0 = np.asarray(body.initial_state(), dtype=float)
        return cls(mesh=mesh, tables=formulation_of(mesh).tables(mesh.order, points, st.kinematics),
                   duration=float(scenario.duration), body=body, law=law, y0=y0,
                   y_ref=reference_magnitudes(body, law, y0, float(scenario.duration)))  # fmt: skip

    @functools.cached_property
    def prepared(self) -> NDArray:
        """The pulse that opens each element (n_e,): its row of the law's impulses, -1 for none."""
        mesh = self.mesh
        pulse = np.full(mesh.n_elements, -1, dtype=np.int64)
        pulse[mesh.interval_first_element[1:]] = np.arange(len(mesh.interval_first_element) - 1)
        return pulse

    def aero(self, scale: float) -> LawAtScale:
        """The law at continuation scale ``scale`` (its continued parameters scaled)."""
        return LawAtScale(parameters=self.law.at_scale(scale), enabled=bool(self.law.continued))

    @property
    def state(self):
        """The model's state layout (its :attr:`statetime.models.Model.state`)."""
        return self.body.state

    @property
    def formulation(self):
        return formulation_of(self.mesh)

    def prescribed_node(self) -> NDArray:
        return self.y0.copy()


def formulation_of(mesh):
    from statetime.scenario.model import formulation

    return formulation(mesh.formulation, mesh.model)


def reference_magnitudes(body, law, y0: NDArray, duration: float) -> NDArray:
    """Each value's reference magnitude (n_y,), the same for every value of a field: the largest of the
    field's initial values, its initial rate times the duration and its pulses' increments (1 where all
    are zero)."""
    p = law.at_scale(1.0)
    rate = np.abs(law.f(0.0, y0, p)) * duration
    jumps = np.zeros_like(y0)
    for g in law.impulses:
        jumps += np.abs(law.jump(y0, g, p))
    size = np.maximum(np.maximum(np.abs(y0), rate), jumps)
    ref = np.empty_like(y0)
    for fld in body.state.fields:
        sl = body.state[fld.name]
        top = float(np.max(size[sl]))
        ref[sl] = top if top > 0.0 and np.isfinite(top) else 1.0
    return ref


def element_terms(problem: FirstOrderProblem, law: LawAtScale, nodal: NDArray, elements: slice, *, jacobian: bool):
    """Residual re (n, s + 1, n_y) and Jacobian je (n, s + 1, n_y, s + 1, n_y) or None of ``elements``."""
    mesh, tb, pl = problem.mesh, problem.tables, problem.law
    ye = np.ascontiguousarray(nodal[mesh.element_nodes[elements]], dtype=float)
    n, slots, ny = ye.shape
    re = np.empty((n, slots, ny))
    je = np.empty((n, slots, ny, slots, ny) if jacobian else (1, 1, 1, 1, 1))
    impulses = np.ascontiguousarray(pl.impulses, dtype=float)
    t0, h = np.ascontiguousarray(mesh.boundaries[:-1][elements]), np.ascontiguousarray(mesh.lengths[elements])
    pulse = np.ascontiguousarray(problem.prepared[elements])
    _kernel(pl.f, pl.jacobian, pl.jump, pl.jump_jacobian, law.parameters, impulses, tb.xi, tb.weights, tb.lin,
            tb.trial, tb.tests, ye, t0, h, pulse, jacobian, re, je)  # fmt: skip
    return re, (je if jacobian else None), None


def march_nodes(problem: FirstOrderProblem, times: NDArray, y_start: NDArray, jump_after: NDArray) -> NDArray:
    """:func:`_march_nodes` on ``problem``'s law at full scale: the first guess at ``times`` (n,), (n, n_y)."""
    pl = problem.law
    out = np.empty((len(times), len(y_start)))
    _march_nodes(pl.f, pl.jump, pl.at_scale(1.0), np.ascontiguousarray(pl.impulses, dtype=float),
                 np.ascontiguousarray(times, dtype=float), np.ascontiguousarray(jump_after, dtype=np.int64),
                 np.asarray(y_start, dtype=float), GUESS_SUBSTEPS, out)  # fmt: skip
    return out


def end_values(problem: FirstOrderProblem, nodal: NDArray) -> tuple[NDArray, NDArray]:
    """The state at every element boundary (n_e + 1, n_y) before and after it: the end nodes (node 0 the
    initial state), and after a pulse boundary the end node plus the pulse's increment."""
    mesh, pl = problem.mesh, problem.law
    pre = nodal[mesh.end_nodes].copy()
    post = pre.copy()
    p = pl.at_scale(1.0)
    for j, e in enumerate(mesh.interval_first_element[1:]):  # one per pulse: a loop over pulses, not elements
        post[e] = pre[e] + pl.jump(pre[e], pl.impulses[j], p)
    return pre, post


def interpolate(problem: FirstOrderProblem, nodal: NDArray, times: NDArray) -> NDArray:
    """The element polynomials at ``times`` (n,) inside elements, (n, n_y)."""
    mesh, tb = problem.mesh, problem.tables
    e = np.clip(np.searchsorted(mesh.boundaries, times, side="right") - 1, 0, mesh.n_elements - 1)
    xi = (times - mesh.boundaries[e]) / mesh.lengths[e]
    z = start_values(problem, nodal, e)
    return np.einsum("nb,nbi->ni", nodal_basis(tb.positions[problem.formulation.polynomial_slots], xi), z)


def start_values(problem: FirstOrderProblem, nodal: NDArray, elements: NDArray) -> NDArray:
    """The polynomial's nodal values of each element in ``elements`` (n,): (n, slots, n_y), cG's slot 0 the
    start value after the pulse that opens it."""
    mesh, pl, form = problem.mesh, problem.law, problem.formulation
    z = nodal[mesh.element_nodes[elements]].copy()
    if form.polynomial_slots.start == 0:  # the start value is the polynomial's: after the pulse's increment
        p = pl.at_scale(1.0)
        pulse = problem.prepared[elements]
        for row in np.flatnonzero(pulse >= 0):  # the elements that open an interval: one per pulse at most
            z[row, 0] += pl.jump(z[row, 0], pl.impulses[pulse[row]], p)
    return z[:, form.polynomial_slots]


def sample(problem: FirstOrderProblem, nodal: NDArray, t: NDArray, side: NDArray, atol: float) -> NDArray:
    """The state at sample rows (t, side) (n,), (n, n_y): boundary rows from the end nodes (side -1: before
    a pulse, +1 after it, 0: an ordinary boundary), rows inside elements from the polynomials."""
    mesh = problem.mesh
    pre, post = end_values(problem, nodal)
    y = interpolate(problem, nodal, t)
    b = np.searchsorted(mesh.boundaries, t)
    near = np.minimum(b, len(mesh.boundaries) - 1)
    at = np.isclose(mesh.boundaries[near], t, rtol=0, atol=atol)
    y[at] = np.where((side[at] > 0)[:, None], post[near[at]], pre[near[at]])
    return y


@numba.njit(nogil=True)
def _law_values(f, p, t, y, out):  # pragma: no cover - compiled
    """f(t[i], y[i], p) into ``out`` (n, n_y): the law at many points."""
    for i in range(t.shape[0]):
        out[i] = f(t[i], y[i], p)


def field_jumps(problem: FirstOrderProblem, nodal: NDArray) -> NDArray:
    """The coarse-mesh indicator of each state component (n_y,), in the state's units: dG the largest
    jump between an element's start value (its polynomial at its start) and its upwind value (the end
    before, after a pulse with the pulse's increment), O(h^(k+1)) where the end values are O(h^(2k+1));
    cG, whose polynomials are continuous, the largest h |P'(t_end) - f(t_end, P(t_end))| at the element
    ends, the collocation's residual there times the element's length, O(h^(k+1)) likewise. Either is
    the size of the element polynomials' own error, not of the nodal values'."""
    mesh, form = problem.mesh, problem.formulation
    elements = slice(0, mesh.n_elements)
    if form.polynomial_slots.start == 0:  # cG: the law's residual at each element's end
        values, rates = form.motion(problem, nodal, elements, np.ones((mesh.n_elements, 1)))
        values, rates = values[:, 0], rates[:, 0]
        law = np.empty_like(values)
        _law_values(problem.law.f, problem.law.at_scale(1.0), np.ascontiguousarray(mesh.boundaries[1:]),
                    np.ascontiguousarray(values), law)  # fmt: skip
        return np.max(np.abs(rates - law) * mesh.lengths[:, None], axis=0)
    start = form.motion(problem, nodal, elements, np.zeros((mesh.n_elements, 1)))[0][:, 0]
    _, upwind = end_values(problem, nodal)
    return np.max(np.abs(start - upwind[:-1]), axis=0)


def guess(problem: FirstOrderProblem) -> NDArray:
    """The whole flight's first guess (n_s N,): the model's closed form interval by interval where it has
    one, else its law marched through the node times (:func:`march_nodes`)."""
    mesh = problem.mesh
    out = np.empty((mesh.n_nodes, mesh.node_size))
    starts = [*mesh.interval_first_element.tolist(), mesh.n_elements]
    law, p = problem.law, problem.law.at_scale(1.0)
    y = problem.y0
    for j in range(len(starts) - 1):  # one window per inter-pulse interval
        nodes = slice(starts[j] * mesh.stride, starts[j + 1] * mesh.stride + 1)
        out[nodes] = window_nodes(problem, y, mesh.node_times[nodes])
        y = out[nodes.stop - 1]
        if j < len(starts) - 2:
            y = y + law.jump(y, law.impulses[j], p)
    return out[1:].ravel()


def window_nodes(problem: FirstOrderProblem, y_start: NDArray, times: NDArray) -> NDArray:
    """One inter-pulse interval's nodes at ``times`` (from its start) from its start state (post-pulse)."""
    closed = problem.body.first_guess(times, y_start)
    if closed is not None:
        return np.asarray(closed, dtype=float)
    return march_nodes(problem, times, y_start, np.full(len(times), -1))


class FirstOrder:
    """The hooks of a generic first-order formulation (the module docstring); the capabilities are its
    family's (:class:`statetime.fem.cg.CGFamily`, :class:`statetime.fem.dg.DGFamily`), bound to the
    model's state by :meth:`bound`."""

    kinematics = ()
    backends = ("block",)  # the assembled storages are written for the rigid body's layouts
    banded = False
    shared_rows = False  # every element's rows are its own
    pulse_inside = False  # a pulse sits on an element boundary
    poisson_blocks = None
    indicator = "each field's jumps between an element's start value and the previous end "
    style = {"nodes": ":o", "interior": ":o"}
    polynomial_slots: slice  # the node slots that carry the element polynomial (slot 0: the start value)
    unknowns_words: str  # unknowns per element in words, of n the state's size

    @classmethod
    @functools.cache
    def bound(cls, model_cls) -> type:
        """This formulation for ``model_cls``'s state: its node size and unknowns in words."""
        n = model_cls.state.size
        return type(f"{cls.__name__}[{model_cls.name}]", (cls,),
                    {"node_size": n, "unknowns_formula": cls.unknowns_words.format(n=n)})  # fmt: skip

    @property
    def problem_type(self):
        return FirstOrderProblem

    @classmethod
    def check_settings(cls, settings, fail) -> None:
        super().check_settings(settings, fail)
        if settings.mesh_sequence:
            fail("mesh_sequence", "a model solved by the generic first-order kernels is not yet mesh-sequenced: "
                                  "leave mesh_sequence out")  # fmt: skip
        if settings.tolerance:
            fail("tolerance", "a model solved by the generic first-order kernels has no error estimate yet: "
                              "set elements_per_interval instead")  # fmt: skip

    def prepare(self, problem):
        return None

    def prescribed_node(self, problem) -> NDArray:
        return problem.y0.copy()

    def element_terms(self, problem, model, nodal, interval_points, elements: slice, *, jacobian: bool):
        return element_terms(problem, model, nodal, elements, jacobian=jacobian)

    def element_kernel(self, problem, model, elements: slice) -> None:
        """None: the march's chord steps stay on the Python path. The kernel takes the model's point law as
        values (its compiled functions), and numba would compile a chord loop on them again in every process
        (seconds per model), where the rigid body's specialisations are cached."""
        return None

    def natural_terms(self, problem, nodal, rows, elements: slice) -> None:
        return None  # the initial state and the pulses are inside the kernel (slot 0's start value)

    def impulse_jacobian(self, problem, sink, elements: slice | None = None) -> None:
        return None

    def end_rate_test(self, order: int, xi: NDArray) -> None:
        return None  # the reported states are the polynomials' own

    def scales(self, problem) -> tuple[NDArray, NDArray]:
        """Rows and unknowns each in their field's reference magnitude: relative imbalances and steps."""
        n = problem.mesh.n_nodes - 1
        inv = np.tile(1.0 / problem.y_ref, n)
        return inv, inv.copy()

    def expansion_points(self, problem, model, nodal):
        raise NotImplementedError("a generic model's law has no sliding expansion points")

    def sliding_rows(self, problem, model, nodal):
        return None

    def end_state(self, window) -> NDArray:
        """The state at the window's last node (pre-pulse), (n_y,)."""
        return window.nodal[window.hi * window.problem.mesh.stride].copy()

    def march_start(self, problem) -> NDArray:
        return problem.y0.copy()

    def window_guess(self, problem, state: NDArray, tau: NDArray) -> NDArray:
        """The window's unknown nodes from its start state: the model's closed form, or its law marched."""
        return window_nodes(problem, state, np.concatenate(([0.0], tau)))[1:]

    def window_end(self, window, pulse: int | None) -> NDArray:
        y = self.end_state(window)
        if pulse is None:
            return y
        law = window.problem.law
        return y + law.jump(y, law.impulses[pulse], window.model.parameters)

    def first_guess(self, scenario, problem, budget=None) -> NDArray:
        return guess(problem)

    def node_sides(self, mesh) -> NDArray:
        """-1 for every element's end node (the value before a pulse), +1 for the others."""
        side = np.ones(mesh.n_nodes, dtype=int)
        side[mesh.end_nodes[1:]] = -1
        return side

    def derive(self, solution):
        return None

    def sample(self, solution, t: NDArray, side: NDArray) -> States:
        """The model's states y at the rows (t, side): :func:`sample`."""
        problem = solution.problem
        return States(y=sample(problem, solution.nodal, t, side, BOUNDARY_MATCH * problem.mesh.boundaries[-1]))

    def mesh_indicators(self, solution, elements: slice | None = None) -> dict:
        """The largest jump of each field's components (:func:`field_jumps`), by field name."""
        found, layout = field_jumps(solution.problem, solution.nodal), solution.problem.body.state
        return {"field_jumps": {f.name: float(np.max(found[layout[f.name]])) for f in layout.fields}}

    def interpolate(self, problem, nodal: NDArray, times: NDArray) -> NDArray:
        return interpolate(problem, nodal, times)

    def indicators(self, solution, elements: slice | None = None) -> tuple[float, float]:
        raise NotImplementedError("a generic model's error indicators are not yet defined")

    def prolong(self, coarse, nodal: NDArray, fine) -> NDArray:
        raise NotImplementedError("mesh sequencing of a generic model needs its prolongation")

    def motion(self, problem, nodal: NDArray, elements: slice, xi: NDArray) -> tuple[NDArray, NDArray]:
        """The element polynomials and their time derivative at ``xi`` (n, s), each (n, s, n_y)."""
        mesh, tb = problem.mesh, problem.tables
        e = np.arange(elements.start, elements.stop)
        z = start_values(problem, nodal, e)
        nodes = tb.positions[self.polynomial_slots]
        h = mesh.lengths[elements][:, None, None]
        return (np.einsum("nsb,nbi->nsi", nodal_basis(nodes, xi), z),
                np.einsum("nsb,nbi->nsi", nodal_basis(nodes, xi, 1), z) / h)  # fmt: skip


class FirstOrderCG(FirstOrder, CGFamily):
    """cG(k), k = 1-4, on a model's first-order law: nodal order 2k (Gauss collocation)."""

    verify_where = ("nodes",)
    polynomial_slots = slice(0, None)  # the start value and the k own nodes
    unknowns_words = "{n} k"

    def tables(self, order: int, points: int, kinematics: str) -> FirstOrderTables:
        return cg_tables(order, points)

    @classmethod
    def describe(cls, settings) -> str:
        return f"continuous Galerkin cG({settings.order}) (first-order system, Legendre tests)"

    @classmethod
    def verify_label(cls, sweep) -> str:
        return f"cG k={sweep.order} {sweep.where}"

    @classmethod
    def expected_order(cls, sweep, quantity: str) -> float | None:
        return 2.0 * sweep.order if sweep.where == "nodes" else sweep.order + 1.0

    def node_times(self, boundaries: NDArray, lengths: NDArray, order: int) -> NDArray:
        own = boundaries[:-1, None] + lengths[:, None] * np.linspace(0.0, 1.0, order + 1)[None, 1:]
        own[:, -1] = boundaries[1:]
        return np.concatenate(([boundaries[0]], own.ravel()))


class FirstOrderDG(FirstOrder, DGFamily):
    """dG(k), k = 0-4, on a model's first-order law: nodal order 2k + 1 (Radau IIA)."""

    polynomial_slots = slice(1, None)  # the k + 1 own nodes; slot 0 is the upwind value
    unknowns_words = "{n} (k + 1)"

    def tables(self, order: int, points: int, kinematics: str) -> FirstOrderTables:
        return dg_tables(order, points)

    @classmethod
    def describe(cls, settings) -> str:
        return f"discontinuous Galerkin dG({settings.order}) (first-order system, upwind)"
