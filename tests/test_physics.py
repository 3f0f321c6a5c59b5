"""Shared physics: frames and closed forms (the aerodynamic models: test_aero.py)."""

from __future__ import annotations

import numpy as np
from conftest import scenario
from scipy.integrate import solve_ivp

from statetime.models.frames import dcm_from_tilt, orthogonality_defect, rotation_exp
from statetime.models.rigid_body.analytic import closed_form
from statetime.models.rigid_body.torque_free import elliptic_rates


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


def test_compiled_rotation_and_closed_form_are_the_numpy_ones():
    """The closed form's compiled loop (one row at a time) against frames.rotation_exp and the
    vectorised statement of the same formula, across the small-angle series' threshold."""
    from statetime.models.rigid_body.analytic import _product, _rodrigues, free_motion, transverse_rate

    rng = np.random.default_rng(3)
    for scale in (1e-9, 1e-7, 1e-6, 1e-3, 1.0, 30.0):
        phi = scale * rng.standard_normal(3)
        out = np.empty((3, 3))
        _rodrigues(*phi, out)
        assert np.allclose(out, rotation_exp(phi), rtol=0, atol=2e-16 * max(1.0, scale)), scale
    a, b, out = rng.standard_normal((3, 3)), rng.standard_normal((3, 3)), np.empty((3, 3))
    _product(a, b, out)
    assert np.allclose(out, a @ b, rtol=0, atol=1e-15)
    inertia, spin = np.array([1.3e-4, 8.5e-5, 8.5e-5]), 1047.2
    tau = np.linspace(0.0, 0.04, 97)
    x_s, v_s, q_s = rng.standard_normal((3, 3))
    w_s, c_s, g = np.array([0.3, 2.0, -1.0]), dcm_from_tilt(1.0), np.array([-9.8, 0.0, 0.0])
    x, v, q, omega, dcm = free_motion(tau, x_s, v_s, q_s, w_s, c_s, g, inertia, spin)
    lam = transverse_rate(w_s[0], inertia, spin)
    z = (w_s[1] + 1j * w_s[2]) * np.exp(1j * lam * tau)
    zq = (w_s[1] + 1j * w_s[2]) * (np.exp(1j * lam * tau) - 1.0) / (1j * lam)
    turn = rotation_exp(tau[:, None] * (w_s + [lam, 0.0, 0.0])) @ rotation_exp(np.outer(-lam * tau, [1.0, 0.0, 0.0]))
    assert np.allclose(x, x_s + np.outer(tau, v_s) + 0.5 * np.outer(tau**2, g), rtol=0, atol=1e-15)
    assert np.allclose(v, v_s + np.outer(tau, g), rtol=0, atol=1e-15)
    assert np.allclose(omega, np.column_stack((np.full_like(tau, w_s[0]), z.real, z.imag)), rtol=0, atol=1e-14)
    assert np.allclose(q, q_s + np.column_stack((w_s[0] * tau, zq.real, zq.imag)), rtol=0, atol=1e-14)
    assert np.allclose(dcm, c_s @ turn, rtol=0, atol=1e-14)
