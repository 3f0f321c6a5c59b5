"""Closed-form motion of a rigid body without aerodynamics, pulses included.

For a triaxial body without spin the rates are Jacobi elliptic functions and the attitude
is built from them (see :mod:`statetime.models.rigid_body.torque_free`); the rest of this page is about the
axisymmetric body.

Between pulses the despun rates of a torque-free axisymmetric body keep omega1 and turn
the transverse part at lambda = ((I1 - I2) omega1 + I1 spin_rate) / I2 (formulation.md,
section 4). With Omega = omega(t_s+) + lambda d1 the attitude over a segment is

    C(t_s + tau) = C(t_s) exp(tau [Omega x]) exp(-tau lambda [d1 x]),

which satisfies C' = C [omega x] exactly. The mass centre flies a straight line (no gravity,
the state-time solver's initial guess) or a parabola (``gravity=True``, the exact solution
of the ``ballistic-pulses`` case). q is the integral of omega (the state-time angle
unknowns), zero at t = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.models.rigid_body.dynamics import gravity_vector
from statetime.models.rigid_body.pulses import rate_jump, velocity_jump
from statetime.models.rigid_body.torque_free import attitude_from_rates, elliptic_rates
from statetime.quadrature import gauss_legendre
from statetime.sampling import breakpoints, interval_index

QUADRATURE_POINTS = 8  # Gauss points per interval for q = INT omega of the elliptic rates

BUDGET_SEGMENTS = 1000  # segments between two looks at the wall-time budget (a 10^5-pulse guess)


@dataclass(frozen=True)
class ClosedForm:
    """States at the requested rows: x, v, q, omega (n, 3) and dcm (n, 3, 3)."""

    x: NDArray
    v: NDArray
    q: NDArray
    omega: NDArray
    dcm: NDArray


@numba.njit(cache=True, nogil=True)
def transverse_rate(omega1: float, inertia: NDArray, spin_rate: float) -> float:  # pragma: no cover - compiled
    """lambda, rad/s: turning rate of (omega2, omega3) in D for a torque-free axisymmetric body."""
    i1, i2 = inertia[0], inertia[1]
    return ((i1 - i2) * omega1 + i1 * spin_rate) / i2


def closed_form(scenario, t: NDArray, side: NDArray | None = None, *, gravity: bool = False,
                inertia: NDArray | None = None, budget=None) -> ClosedForm:  # fmt: skip
    """Evaluate the closed form at times ``t`` (post-pulse where ``side`` > 0).

    Parameters
    ----------
    scenario : Scenario - aerodynamics are ignored.
    t : ndarray, shape (n,) - s, inside [0, duration].
    side : ndarray, shape (n,), optional - pulse-side flags as in trajectory.csv; rows at a
        pulse time without a flag are taken as post-pulse (x, q and C are continuous there).
    gravity : include -g n1 in the translation.
    inertia : (3,) principal inertia to use; default the scenario's.
    budget : statetime.running.budget.Budget or None - checked every BUDGET_SEGMENTS segments (its
        wall time, and a progress line when one is due); BudgetError once it is spent.
    """
    craft = scenario.craft
    inertia = np.asarray(craft.inertia if inertia is None else inertia, dtype=float)
    t = np.asarray(t, dtype=float)
    pulse_times, linear, angular = scenario.pulses.arrays()
    if side is None:
        side = np.where(np.isin(t, pulse_times), 1, 0)
    segment = interval_index(t, side, pulse_times)
    g = gravity_vector(scenario.environment.gravity) if gravity else np.zeros(3)
    init = scenario.initial
    x_s, v_s = np.array(init.position, float), np.array(init.velocity, float)
    q_s, w_s, c_s = np.zeros(3), np.array(init.angular_velocity, float), np.array(init.dcm, float)
    bounds = breakpoints(scenario)
    out = {name: np.empty((len(t), 3)) for name in ("x", "v", "q", "omega")}
    out["dcm"] = np.empty((len(t), 3, 3))
    # the rows of each segment, found once (linear in rows and pulses; a mask per segment was O(rows x pulses))
    order = np.argsort(segment, kind="stable")
    starts = np.searchsorted(segment[order], np.arange(len(bounds)))
    for s in range(len(bounds) - 1):
        if budget is not None and s and s % BUDGET_SEGMENTS == 0:
            budget.spend(steps=0, t=float(bounds[s]), where="the closed-form initial guess")
        rows = order[starts[s] : starts[s + 1]]
        tau = t[rows] - bounds[s]
        _segment(out, rows, tau, x_s, v_s, q_s, w_s, c_s, g, inertia, craft.spin_rate)
        end = _segment_end(bounds[s + 1] - bounds[s], x_s, v_s, q_s, w_s, c_s, g, inertia, craft.spin_rate)
        x_s, v_s, q_s, w_s, c_s = end
        if s < len(pulse_times):
            v_s = v_s + velocity_jump(c_s, linear[s], craft.mass)
            w_s = w_s + rate_jump(angular[s], inertia)
    return ClosedForm(**out)


def free_motion(tau: NDArray, x_s, v_s, q_s, w_s, c_s, g, inertia, spin_rate) -> tuple[NDArray, ...]:
    """The closed form over one segment from the state (x, v, q, omega, C) at its start.

    ``tau`` (n,) s after the start; g (3,) the gravity vector (zeros for none). Returns x,
    v, q, omega (n, 3) and C (n, 3, 3). The state-time march uses it as each window's
    predictor.
    """
    return _motion(tau, x_s, v_s, q_s, w_s, c_s, g, inertia, spin_rate)


def _motion(tau, x_s, v_s, q_s, w_s, c_s, g, inertia, spin_rate):
    tau = np.ascontiguousarray(np.atleast_1d(tau), dtype=float)
    if inertia[1] != inertia[2]:
        return _motion_triaxial(tau, x_s, v_s, q_s, w_s, c_s, g, inertia)
    state = [np.ascontiguousarray(a, dtype=float) for a in (x_s, v_s, q_s, w_s, c_s, g, inertia)]
    return axisymmetric_motion(tau, *state, float(spin_rate))


@numba.njit(cache=True, nogil=True)
def axisymmetric_motion(tau, x_s, v_s, q_s, w_s, c_s, g, inertia, spin_rate):  # pragma: no cover - compiled
    """The axisymmetric body's closed form over one segment (:func:`free_motion`'s, I2 = I3), compiled: the
    march's compiled windows take it as their guess (:mod:`statetime.fem.rigid_body.window`)."""
    lam = transverse_rate(w_s[0], inertia, spin_rate)
    largest = 0.0
    for i in range(tau.shape[0]):
        largest = max(largest, abs(tau[i]))
    # below this phase the exact (e^{i lam tau} - 1) / (i lam) loses digits: its series instead
    series = abs(lam) * max(largest, 1e-300) < 1e-8
    return _axisymmetric(tau, x_s, v_s, q_s, w_s, c_s, g, lam, series)


@numba.njit(cache=True, nogil=True)
def _axisymmetric(tau, x_s, v_s, q_s, w_s, c_s, g, lam, series):  # pragma: no cover
    """The axisymmetric closed form (module docstring) at every tau, in one compiled loop (the
    march takes it once per window, the whole-flight guess once per pulse interval); no
    allocation per row."""
    n = len(tau)
    x, v, q, omega = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    dcm = np.empty((n, 3, 3))
    z0 = w_s[1] + 1j * w_s[2]
    turn, back, both = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    for i in range(n):
        t = tau[i]
        for c in range(3):
            x[i, c] = x_s[c] + v_s[c] * t + 0.5 * g[c] * t * t
            v[i, c] = v_s[c] + g[c] * t
        phase = np.exp(1j * lam * t)
        z = z0 * phase
        zq = z0 * t * (1 + 0.5j * lam * t) if series else z0 * (phase - 1.0) / (1j * lam)
        omega[i, 0], omega[i, 1], omega[i, 2] = w_s[0], z.real, z.imag
        q[i, 0], q[i, 1], q[i, 2] = q_s[0] + w_s[0] * t, q_s[1] + zq.real, q_s[2] + zq.imag
        _rodrigues(t * (w_s[0] + lam), t * w_s[1], t * w_s[2], turn)
        _rodrigues(-lam * t, 0.0, 0.0, back)
        _product(turn, back, both)
        _product(c_s, both, dcm[i])
    return x, v, q, omega, dcm


@numba.njit(cache=True, nogil=True)
def _rodrigues(p0, p1, p2, out):  # pragma: no cover
    """out <- exp([phi x]) for phi = (p0, p1, p2): :func:`statetime.models.frames.rotation_exp` for one
    vector (the tests hold them equal), with the same small-angle series."""
    angle = np.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    if angle < 1e-6:
        a, b = 1.0 - angle**2 / 6.0, 0.5 - angle**2 / 24.0
    else:
        a, b = np.sin(angle) / angle, (1.0 - np.cos(angle)) / angle**2
    # I + a [phi x] + b [phi x]^2, with [phi x]^2 = phi phi^T - |phi|^2 I
    out[0, 0] = 1.0 + b * (p0 * p0 - angle * angle)
    out[1, 1] = 1.0 + b * (p1 * p1 - angle * angle)
    out[2, 2] = 1.0 + b * (p2 * p2 - angle * angle)
    out[0, 1], out[1, 0] = -a * p2 + b * p0 * p1, a * p2 + b * p0 * p1
    out[0, 2], out[2, 0] = a * p1 + b * p0 * p2, -a * p1 + b * p0 * p2
    out[1, 2], out[2, 1] = -a * p0 + b * p1 * p2, a * p0 + b * p1 * p2


@numba.njit(cache=True, nogil=True)
def _product(a, b, out):  # pragma: no cover
    """out <- a @ b for 3 x 3 matrices (a BLAS call per product would cost more than the product)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


def _motion_triaxial(tau, x_s, v_s, q_s, w_s, c_s, g, inertia):
    """Torque-free triaxial body (no spin): exact elliptic rates, q by Gauss quadrature of
    the rates, C from the rates (``attitude_from_rates``)."""
    x = x_s + v_s * tau[:, None] + 0.5 * g * tau[:, None] ** 2
    v = v_s + g * tau[:, None]
    omega = elliptic_rates(inertia, w_s, tau)
    grid, inverse = np.unique(np.concatenate(([0.0], tau)), return_inverse=True)
    xi, wq = gauss_legendre(QUADRATURE_POINTS)
    lengths = np.diff(grid)
    points = grid[:-1, None] + lengths[:, None] * xi[None, :]
    rates = elliptic_rates(inertia, w_s, points.ravel()).reshape(points.shape + (3,))
    increments = np.einsum("g,ngi->ni", wq, rates) * lengths[:, None]
    q_grid = np.vstack((np.zeros(3), np.cumsum(increments, axis=0)))
    c_grid = attitude_from_rates(c_s, grid, lambda t: elliptic_rates(inertia, w_s, t))
    rows = inverse[1:]
    return x, v, q_s + q_grid[rows], omega, c_grid[rows]


def _segment(out, rows, tau, *state):
    if not len(rows):
        return
    x, v, q, omega, dcm = _motion(tau, *state)
    out["x"][rows], out["v"][rows], out["q"][rows], out["omega"][rows], out["dcm"][rows] = x, v, q, omega, dcm


def _segment_end(length, x_s, v_s, q_s, w_s, c_s, g, inertia, spin_rate):
    x, v, q, omega, dcm = _motion(np.array([length]), x_s, v_s, q_s, w_s, c_s, g, inertia, spin_rate)
    return x[0], v[0], q[0], omega[0], dcm[0]
