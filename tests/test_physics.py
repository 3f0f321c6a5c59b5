"""Shared physics: aerodynamics and its derivatives, frames, closed forms."""

from __future__ import annotations

import numpy as np
from conftest import scenario
from scipy.integrate import solve_ivp

from statetime import aero
from statetime.analytic import closed_form
from statetime.frames import dcm_from_tilt, orthogonality_defect, rotation_exp
from statetime.torque_free import elliptic_rates


def constants(sliding=False):
    sc = scenario("type200-3s")
    return aero.AeroConstants.from_scenario(sc), sc


def test_paper_model_values():
    ac, sc = constants()
    v, c = np.array([10.0, 1.0, -2.0]), 0.9
    q, _, _ = aero.exact(v, c, ac)
    qs = 0.5 * 1.225 * 105.0 * 0.01169
    assert np.allclose(q, [qs * (0.6 - 0.6 * c), qs * (0.35 + 0.1 * c + 0.15 * c * c), qs * 0.122 * (0.05 - 0.05 * c)])
    force, moment = aero.force_and_moment(q)
    assert np.allclose(force, [-q[1], -q[0], 0.0]) and np.allclose(moment, [0.0, 0.0, q[2]])


def test_exact_derivatives_against_finite_differences():
    ac, _ = constants()
    rng = np.random.default_rng(3)
    v, c, eps = rng.normal(size=3) * 5, 0.95, 1e-6
    _, dq_dv, dq_dc = aero.exact(v, c, ac)
    for j in range(3):
        dv = np.zeros(3)
        dv[j] = eps
        fd = (aero.exact(v + dv, c, ac)[0] - aero.exact(v - dv, c, ac)[0]) / (2 * eps)
        assert np.allclose(dq_dv[:, j], fd, rtol=1e-7, atol=1e-12)
    fd = (aero.exact(v, c + eps, ac)[0] - aero.exact(v, c - eps, ac)[0]) / (2 * eps)
    assert np.allclose(dq_dc, fd, rtol=1e-7, atol=1e-12)


def test_sliding_is_first_order_taylor_expansion():
    ac, _ = constants()
    v_h, c_h = np.array([8.0, 0.5, 0.1]), 0.97
    point = aero.expansion_values(v_h, c_h, ac)
    q_h = aero.sliding(v_h, c_h, point)[0]
    assert np.allclose(q_h, aero.exact(v_h, c_h, ac)[0])  # exact at the expansion point
    for delta in (1e-2, 1e-3):
        v = v_h * (1 + delta)
        err = np.abs(aero.sliding(v, c_h - delta, point)[0] - aero.exact(v, c_h - delta, ac)[0]).max()
        assert err < 50 * delta**2 * np.abs(q_h).max() + 1e-15  # second-order remainder
    # sliding underestimates the quadratic drag away from the expansion point (the paper's remark)
    v = v_h * 0.8
    assert aero.sliding(v, c_h, point)[0][1] < aero.exact(v, c_h, ac)[0][1]


def test_frames():
    c = dcm_from_tilt(30.0)
    assert np.isclose(c[0, 0], np.cos(np.radians(30))) and np.isclose(c[1, 0], np.sin(np.radians(30)))
    r = rotation_exp(np.array([[0.3, -0.2, 1.1], [1e-9, 0.0, 0.0]]))
    assert orthogonality_defect(r).max() < 1e-14
    assert np.allclose(np.linalg.det(r), 1.0)


def test_closed_form_satisfies_the_despun_equations():
    sc = scenario("torque-free-top")
    t = np.linspace(0, sc.duration, 50)
    cf = closed_form(sc, t, gravity=True)
    inertia, spin = np.array(sc.craft.inertia), sc.craft.spin_rate

    def rhs(_t, y):
        w, c = y[:3], y[3:].reshape(3, 3)
        h = inertia * w + np.array([inertia[0] * spin, 0, 0])
        cross = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return np.concatenate((-np.cross(w, h) / inertia, (c @ cross).ravel()))

    y0 = np.concatenate((sc.initial.angular_velocity, np.ravel(sc.initial.dcm)))
    sol = solve_ivp(rhs, (0, sc.duration), y0, rtol=1e-12, atol=1e-14, t_eval=t)
    assert np.abs(sol.y[:3].T - cf.omega).max() < 1e-9
    assert np.abs(sol.y[3:].T.reshape(-1, 3, 3) - cf.dcm).max() < 1e-9


def test_elliptic_rates_for_random_triaxial_bodies():
    rng = np.random.default_rng(7)
    t = np.linspace(0, 15, 120)
    for _ in range(12):
        inertia, w0 = rng.uniform(1, 3, 3), rng.normal(size=3)
        sol = solve_ivp(lambda _t, w, i=inertia: -np.cross(w, i * w) / i, (0, 15), w0, rtol=1e-12, atol=1e-14,
                        t_eval=t)  # fmt: skip
        assert np.abs(elliptic_rates(inertia, w0, t) - sol.y.T).max() < 1e-9


def test_pointwise_rhs_matches_vectorised_physics():
    import dataclasses

    from statetime.dynamics import state_derivative
    from statetime.pointwise import DespunRHS

    rng = np.random.default_rng(5)
    base = scenario("type200-3s")
    for linearization in ("exact", "sliding"):
        sc = base.replace(aero=dataclasses.replace(base.aero, linearization=linearization))
        ac = aero.AeroConstants.from_scenario(sc, 0.8)
        rhs = DespunRHS(sc, ac)
        v_h, c_h = np.array([5.0, 0.4, -0.1]), 0.98
        rhs.aero.set_expansion(v_h, c_h)
        for _ in range(5):
            y = rng.normal(size=18)
            y[6:15] = rotation_exp(rng.normal(size=3)).ravel()
            expected = state_derivative(y, sc, ac, (v_h, c_h) if linearization == "sliding" else None)
            assert np.allclose(rhs(0.0, y), expected, rtol=1e-13, atol=1e-13)
