"""Goal-oriented a-posteriori error estimates of a state-time solution: the dual-weighted residual.

Let Y(t) be the solution's element polynomials read as a marching state (x, v, C, w)
(:meth:`statetime.fem.formulation.Formulation.motion`: cG's v = x' and w = q', dG's own polynomials)
and y the exact flight. On each element the error e = y - Y obeys e' = A(t) e + r to first order,
with A = df/dy along Y (:func:`statetime.models.rigid_body.dynamics.despun_linearization`) and the strong residual
r = f(Y) - Y'; at each element boundary e jumps by -j, the defect j = Y(t+) - Y(t-) - Delta(Y(t-)) of
the polynomials against the pulse's jump Delta (zero on an ordinary boundary; at t = 0 against the
initial state). With the adjoint lambda' = -A^T lambda, lambda = g at the goal's time and
lambda(t-) = M^T lambda(t+) at a pulse (M the pulse map's derivative), the goal's error is

    g . e(T) = sum_e ( INT_e lambda . r dt - lambda(t_e+) . j_e )  =: sum_e eta_e

exactly for the linearised problem (Estep 1995; Eriksson, Estep, Hansbo & Johnson). The residual is
O(h^k) and the sum O(h^2k) (cG) or O(h^(2k+1)) (dG): the estimate lives in that cancellation, so it
is computed with the element's own polynomials at Gauss points, never from samples.

The adjoint is solved backward element by element by Gauss collocation at the same s points (order
2s at element ends): one batched factorisation of a (15 s)^2 system per element (lambda_x is constant:
nothing in the law depends on the position) gives its end-to-start
map T_e and the weighted residual rho_e, with which eta_e = rho_e . lambda(t_(e+1)-) - j_e . T_e
lambda(t_(e+1)-); then one compiled backward recurrence over the elements (the block sweep's transpose,
in the marching state's 18 values). The formulation only supplies its polynomials: the same code
estimates cG and dG, a whole-flight solution and a marched one.

The sliding linearisation's expansion points are held fixed in A (their dependence on the state at
each pulse is left out of the adjoint).
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.fem.adapt import GoalEstimate
from statetime.fem.assembly import resolve_threads
from statetime.models.rigid_body.dynamics import KernelCraft, despun_linearization
from statetime.models.rigid_body.pulses import velocity_jump
from statetime.models.rigid_body.state import Y_C, Y_SIZE, Y_V, Y_W, Y_X
from statetime.quadrature import gauss_legendre
from statetime.scenario.model import GOALS

# goal -> (what it measures, its unit)
CHUNK_ELEMENTS = 1024  # elements per batched collocation (about 30 MB of (15 s)^2 systems at s = 4), per thread
# Gauss points per element beyond the degree k: k + 1 points would integrate lambda . r exactly where
# the Galerkin residual is orthogonal to it (the estimate vanishes: measured 1e-4 of the error for cG(3)
# at 3 points); k + 2 gives effectivities within 0.4 % of those at 8 points on type200-3s (cG(2), cG(3),
# dG(1), dG(2); the adjoint's own collocation error enters multiplied by the residual). The adjoint needs
# as many: the residual is orthogonal to the polynomials of degree < k + 1, so the estimate lives in the
# adjoint's degree >= k + 1 part (measured: an adjoint of 1-3 collocation points interpolated to the
# k + 2 quadrature points gives 1e-5 .. 1e-3 of the error on type200-3s, cG(2), cG(3), dG(2)).
EXTRA_POINTS = 2
MIN_POINTS = 3
_C0, _V0 = Y_C.start, Y_V.start  # the compiled recurrence's offsets


def reported_error(goal: str, run, reference) -> float:
    """The true error of a final-time ``goal`` in what ``run`` reports (its last row: cG's recovered
    rates, not its polynomial's) against ``reference`` (a Trajectory each), in the goal's unit: what
    :func:`goal_error` estimates, measured."""
    if goal == "final_height":
        return float(abs(reference.x[-1, 0] - run.x[-1, 0]))
    if goal == "final_position":
        return float(np.linalg.norm(reference.x[-1] - run.x[-1]))
    if goal == "final_rates":
        return float(np.linalg.norm(reference.omega[-1] - run.omega[-1]))
    if goal == "final_attitude":  # the goal's weights: |dC|_F / sqrt(2)
        return float(np.linalg.norm(reference.dcm[-1] - run.dcm[-1]) / np.sqrt(2.0))
    raise ValueError(f"{goal!r} is not a goal at the final time")


def collocation_tables(points: int) -> tuple[NDArray, NDArray, NDArray]:
    """Gauss collocation on [0, 1]: nodes c (s,), weights b (s,) and a (s, s), a_ij = INT_0^c_i l_j."""
    c, b = gauss_legendre(points)
    coefficients = np.linalg.inv(np.vander(c, points, increasing=True))  # row p: xi^p of each l_j
    powers = np.arange(points)
    integrals = c[:, None] ** (powers + 1) / (powers + 1)  # (s, p)
    return c, b, integrals @ coefficients


def goal_error(problem, nodal: NDArray, goal: str = "final_height", *, model=None,
               points: int | None = None, threads: int | None = None) -> GoalEstimate:  # fmt: skip
    """The dual-weighted residual estimate of ``goal``'s error for the nodal solution ``nodal`` of
    ``problem`` (at full aerodynamics, or ``model``): the module docstring's sum. ``points``: Gauss points
    per element (default k + 2); ``threads``: as the assembly's (None: $STATETIME_THREADS, else every core)."""
    started = time.perf_counter()
    mesh, form = problem.mesh, problem.formulation
    model = model if model is not None else problem.aero(1.0)
    n_e = mesh.n_elements
    s = points or max(MIN_POINTS, mesh.order + EXTRA_POINTS)
    c, b, a = collocation_tables(s)
    weights, t_goal, last, extent = _goal(problem, nodal, goal)
    craft = KernelCraft(float(problem.mass), np.asarray(problem.inertia, dtype=float), float(problem.spin_rate),
                        np.asarray(problem.gravity, dtype=float))  # fmt: skip
    loads = model.point_loads()
    expansion = (np.atleast_2d(form.expansion_points(problem, model, nodal)[2]) if model.sliding_active
                 else np.atleast_2d(loads.point))  # fmt: skip
    point_of = mesh.element_interval if model.sliding_active else np.zeros(n_e, dtype=np.int64)
    maps, weighted = np.zeros((n_e, Y_SIZE, Y_SIZE)), np.zeros((n_e, Y_SIZE))

    def chunk(lo):  # the batched LAPACK solves and the compiled law release the GIL: chunks run in threads
        hi = min(lo + CHUNK_ELEMENTS, last + 1)
        maps[lo:hi], weighted[lo:hi] = _element_adjoint(problem, nodal, slice(lo, hi), extent[lo:hi], c, b, a,
                                                        craft, loads, expansion, point_of[lo:hi])  # fmt: skip

    with ThreadPoolExecutor(max_workers=resolve_threads(threads)) as pool:
        list(pool.map(chunk, range(0, last + 1, CHUNK_ELEMENTS)))
    jumps, pulse_g = _boundary_defects(problem, nodal)
    lam_end, lam_start = _backward(maps, pulse_g, weights, last, problem.mass)
    eta = np.einsum("ei,eiq->eq", weighted, lam_end) - np.einsum("ei,eiq->eq", jumps, lam_start)
    test = form.end_rate_test(mesh.order, c) if goal == "final_rates" else None
    if test is not None:  # the reported rates are recovered: the polynomial's plus INT psi_b r (its error less that)
        r, _ = _along(problem, nodal, slice(last, last + 1), c[None, :], craft, loads, expansion,
                      point_of[last : last + 1])  # fmt: skip
        eta[last] -= mesh.lengths[last] * np.einsum("s,s,si->i", b, test, r[0, :, Y_W])
    signed = eta.sum(axis=0)
    value = _goal_value(problem, nodal, goal, last, extent)
    indicators = np.abs(eta[:, 0]) if eta.shape[1] == 1 else np.linalg.norm(eta, axis=1)
    return GoalEstimate(goal=goal, value=value, estimate=float(np.linalg.norm(signed)), signed=signed,
                        indicators=indicators, shares=eta[:, 0], time=t_goal, points=s,
                        seconds=time.perf_counter() - started)  # fmt: skip


def _goal(problem, nodal: NDArray, goal: str) -> tuple[NDArray, float, int, NDArray]:
    """The goal's weights g (18, q), its time, the element that holds it and each element's extent
    (the fraction of it before the goal's time: 1, the holding element's share, then 0)."""
    mesh = problem.mesh
    extent = np.ones(mesh.n_elements)
    if goal == "final_position":
        weights = np.zeros((Y_SIZE, 3))
        weights[Y_X, :] = np.eye(3)
    elif goal == "final_rates":
        weights = np.zeros((Y_SIZE, 3))
        weights[Y_W, :] = np.eye(3)
    elif goal == "final_attitude":  # a small rotation error d of C: dC = C [d x], |dC|_F = sqrt(2) |d|
        weights = np.zeros((Y_SIZE, 9))
        weights[Y_C, :] = np.eye(9) / np.sqrt(2.0)
    elif goal in ("final_height", "apogee"):
        weights = np.zeros((Y_SIZE, 1))
        weights[Y_X.start, 0] = 1.0
    else:
        raise ValueError(f"unknown goal {goal!r}; one of {', '.join(GOALS)}")
    last, t_goal = mesh.n_elements - 1, float(mesh.boundaries[-1])
    if goal == "apogee":
        last, xi = apogee(problem, nodal)
        t_goal = float(mesh.boundaries[last] + xi * mesh.lengths[last])
        extent[last], extent[last + 1 :] = xi, 0.0
    return weights, t_goal, last, extent


def apogee(problem, nodal: NDArray) -> tuple[int, float]:
    """The element and local position (0, 1] of the greatest height of the element polynomials."""
    mesh, form = problem.mesh, problem.formulation
    probe = np.linspace(0.0, 1.0, 4 * mesh.order + 5)[1:]
    y, _ = form.motion(problem, nodal, slice(0, mesh.n_elements), np.broadcast_to(probe, (mesh.n_elements, len(probe))))
    e, i = np.unravel_index(int(np.argmax(y[:, :, Y_X.start])), y.shape[:2])
    if i == len(probe) - 1 and e == mesh.n_elements - 1:
        return int(e), 1.0
    lo, hi = probe[max(i - 1, 0)] if i else 0.0, probe[min(i + 1, len(probe) - 1)]
    for _ in range(60):  # golden-section search on the element's height polynomial (unimodal near its top)
        m1, m2 = lo + 0.382 * (hi - lo), lo + 0.618 * (hi - lo)
        h1, h2 = form.motion(problem, nodal, slice(e, e + 1), np.array([[m1, m2]]))[0][0, :, Y_X.start]
        lo, hi = (lo, m2) if h1 >= h2 else (m1, hi)
    return int(e), float(max(0.5 * (lo + hi), 1e-12))


def _goal_value(problem, nodal, goal, last, extent) -> float:
    y, _ = problem.formulation.motion(problem, nodal, slice(last, last + 1), extent[last : last + 1, None])
    if goal == "final_position":
        return float(np.linalg.norm(y[0, 0, Y_X]))
    if goal == "final_rates":  # the despun rates' norm (the body's adds the spin to the first)
        return float(np.linalg.norm(y[0, 0, Y_W]))
    if goal == "final_attitude":  # the tilt of d1 from n1, rad
        return float(np.arccos(np.clip(y[0, 0, Y_C.start], -1.0, 1.0)))
    return float(y[0, 0, Y_X.start])


# Nothing in the law depends on the position: lambda_x' = 0, and lambda_x (constant over an element, and
# across pulses) enters the rest only through x' = v. The collocation solves for the other 15 values.
_R = np.arange(Y_V.start, Y_SIZE)  # v, C, w: the adjoint values the collocation solves for
_NR = len(_R)


def _element_adjoint(problem, nodal, elements: slice, extent, c, b, a, craft, loads, expansion, point_of):
    """Per element of ``elements``: the adjoint's end-to-start map T_e (n, 18, 18) and the weighted
    residual rho_e (n, 18), from Gauss collocation of lambda' = -A^T lambda at the nodes c."""
    s, n = len(c), elements.stop - elements.start
    h = problem.mesh.lengths[elements] * extent  # the part of each element before the goal's time
    r, jac = _along(problem, nodal, elements, extent[:, None] * c[None, :], craft, loads, expansion, point_of)
    rr = jac[:, :, Y_V.start :, Y_V.start :]
    bt = np.swapaxes(rr, 2, 3)  # A_rr^T per node (n, s, 15, 15)
    # stages: K_i = lambda_r,end + h sum_j (b_j - a_ij) (A_rr,j^T K_j + E lambda_x), E lambda_x = lambda_x in v's
    # rows; sum_j (b_j - a_ij) = 1 - c_i. The system's rows (i, p), columns (j, q): A_rr^T laid out
    # (n, p, j, q) contiguous first, so that the broadcast product streams (a strided one took as long
    # as the solve)
    weight = (a - b[None, :])[None, :, :] * h[:, None, None]  # (n, i, j)
    system = np.multiply(weight[:, :, None, :, None], np.ascontiguousarray(rr.transpose(0, 3, 1, 2))[:, None])
    system.reshape(n, s * _NR, s * _NR)[:, np.arange(s * _NR), np.arange(s * _NR)] += 1.0
    rhs = np.zeros((n, s, _NR, Y_SIZE))  # columns: lambda_end's 18 values
    rhs[:, :, np.arange(_NR), _R] = 1.0
    rhs[:, :, np.arange(3), np.arange(3)] = h[:, None, None] * (1.0 - c)[None, :, None]  # v rows <- lambda_x
    stages = np.linalg.solve(system.reshape(n, s * _NR, s * _NR), rhs.reshape(n, s * _NR, Y_SIZE))
    stages = stages.reshape(n, s, _NR, Y_SIZE)  # lambda_r at node i = stages[:, i] @ lambda_end
    maps = np.zeros((n, Y_SIZE, Y_SIZE))
    maps[:, np.arange(3), np.arange(3)] = 1.0  # lambda_x
    maps[:, _R, _R] = 1.0
    maps[:, np.arange(Y_V.start, Y_V.stop), np.arange(3)] += h[:, None]  # h E lambda_x
    maps[:, _R] += h[:, None, None] * np.tensordot(b, np.matmul(bt, stages), axes=(0, 1))
    # rho_e = h sum_i b_i (K_i^T r_r,i + r_x,i on lambda_x)
    br = b[None, :, None] * r
    weighted = h[:, None] * np.matmul(br[:, :, None, _R], stages)[:, :, 0, :].sum(axis=1)
    weighted[:, :3] += h[:, None] * br[:, :, :3].sum(axis=1)
    return maps, weighted


def _along(problem, nodal, elements: slice, xi, craft, loads, expansion, point_of) -> tuple[NDArray, NDArray]:
    """The strong residual r = f(Y) - Y' (n, s, 18) and A = df/dy (n, s, 18, 18) of the n elements
    ``elements`` at their local positions ``xi`` (n, s)."""
    n, s = xi.shape
    y, dy = problem.formulation.motion(problem, nodal, elements, xi)
    f, jac = np.empty((n * s, Y_SIZE)), np.empty((n * s, Y_SIZE, Y_SIZE))
    despun_linearization(np.ascontiguousarray(y.reshape(n * s, Y_SIZE)), craft, loads.law, expansion,
                         np.repeat(point_of, s).astype(np.int64), loads.k, loads.active, loads.sliding, f,
                         jac)  # fmt: skip
    return f.reshape(n, s, Y_SIZE) - dy, jac.reshape(n, s, Y_SIZE, Y_SIZE)


def _boundary_defects(problem, nodal) -> tuple[NDArray, NDArray]:
    """The defect j_e (n_e, 18) at each element's start, and the linear impulse G (n_e, 3) (N s, D) of
    the pulse on each element's start boundary (zero where none)."""
    mesh, form = problem.mesh, problem.formulation
    n_e = mesh.n_elements
    ends = form.motion(problem, nodal, slice(0, n_e), np.broadcast_to([0.0, 1.0], (n_e, 2)))[0]
    start, end = ends[:, 0], ends[:, 1]
    before = np.empty_like(start)
    before[0, Y_X], before[0, Y_V], before[0, Y_W] = problem.x0, problem.v0, problem.w0
    before[0, Y_C] = problem.c0.ravel()
    before[1:] = end[:-1]
    pulse_g = np.zeros((n_e, 3))
    opens = mesh.interval_first_element[1:]  # pulse j opens interval j + 1
    pulse_g[opens] = problem.linear_impulse
    dcm = before[opens, Y_C].reshape(-1, 3, 3)
    before[opens, Y_V] += velocity_jump(dcm, problem.linear_impulse, problem.mass)
    before[opens, Y_W] += problem.angular_impulse / problem.inertia
    return start - before, pulse_g


@numba.njit(cache=True)
def _backward_kernel(maps, pulse_g, weights, last, mass, lam_end, lam_start):  # pragma: no cover
    q = weights.shape[1]
    for i in range(Y_SIZE):
        for col in range(q):
            lam_end[last, i, col] = weights[i, col]
    for e in range(last, -1, -1):
        for i in range(Y_SIZE):
            for col in range(q):
                acc = 0.0
                for j in range(Y_SIZE):
                    acc += maps[e, i, j] * lam_end[e, j, col]
                lam_start[e, i, col] = acc
        if e == 0:
            break
        for i in range(Y_SIZE):
            for col in range(q):
                lam_end[e - 1, i, col] = lam_start[e, i, col]
        # a pulse's velocity jump C G / m depends on C: lambda_C(ij)- += lambda_v(i)+ G_j / m
        for i in range(3):
            for j in range(3):
                g = pulse_g[e, j] / mass
                if g != 0.0:
                    for col in range(q):
                        lam_end[e - 1, _C0 + 3 * i + j, col] += lam_start[e, _V0 + i, col] * g


def _backward(maps, pulse_g, weights, last, mass) -> tuple[NDArray, NDArray]:
    """lambda at every element's end and start (n_e, 18, q): the backward recurrence from the goal."""
    n_e, q = len(maps), weights.shape[1]
    lam_end, lam_start = np.zeros((n_e, Y_SIZE, q)), np.zeros((n_e, Y_SIZE, q))
    _backward_kernel(maps, pulse_g, np.ascontiguousarray(weights), last, float(mass), lam_end, lam_start)
    return lam_end, lam_start


__all__ = ["GOALS", "GoalEstimate", "apogee", "collocation_tables", "goal_error", "reported_error"]
