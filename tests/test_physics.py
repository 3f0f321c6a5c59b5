"""Shared physics: frames and closed forms (the aerodynamic models: test_aero.py)."""

from __future__ import annotations

import numpy as np
from conftest import scenario
from scipy.integrate import solve_ivp

from statetime.analytic import closed_form
from statetime.frames import dcm_from_tilt, orthogonality_defect, rotation_exp
from statetime.torque_free import elliptic_rates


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
