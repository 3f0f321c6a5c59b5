"""Shared physics: aerodynamics and its derivatives, frames, closed forms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import scenario
from scipy.integrate import solve_ivp

from statetime.aero import AeroModel
from statetime.analytic import closed_form
from statetime.frames import dcm_from_tilt, orthogonality_defect, rotation_exp
from statetime.torque_free import elliptic_rates


def constants():
    sc = scenario("type200-3s")
    return AeroModel.from_scenario(sc), sc


def test_paper_model_values():
    ac, sc = constants()
    v, c = np.array([10.0, 1.0, -2.0]), 0.9
    q, _, _ = ac.exact(v, c)
    qs = 0.5 * 1.225 * 105.0 * 0.01169
    assert np.allclose(q, [qs * (0.6 - 0.6 * c), qs * (0.35 + 0.1 * c + 0.15 * c * c), qs * 0.122 * (0.05 - 0.05 * c)])
    force, moment = ac.force_and_moment(q)
    assert np.allclose(force, [-q[1], -q[0], 0.0]) and np.allclose(moment, [0.0, 0.0, q[2]])


def test_exact_derivatives_against_finite_differences():
    ac, _ = constants()
    rng = np.random.default_rng(3)
    v, c, eps = rng.normal(size=3) * 5, 0.95, 1e-6
    _, dq_dv, dq_dc = ac.exact(v, c)
    for j in range(3):
        dv = np.zeros(3)
        dv[j] = eps
        fd = (ac.exact(v + dv, c)[0] - ac.exact(v - dv, c)[0]) / (2 * eps)
        assert np.allclose(dq_dv[:, j], fd, rtol=1e-7, atol=1e-12)
    fd = (ac.exact(v, c + eps)[0] - ac.exact(v, c - eps)[0]) / (2 * eps)
    assert np.allclose(dq_dc, fd, rtol=1e-7, atol=1e-12)


def test_sliding_is_first_order_taylor_expansion():
    ac, _ = constants()
    v_h, c_h = np.array([8.0, 0.5, 0.1]), 0.97
    point = ac.expansion_values(v_h, c_h)
    q_h = ac.linearised(v_h, c_h, point)[0]
    assert np.allclose(q_h, ac.exact(v_h, c_h)[0])  # exact at the expansion point
    for delta in (1e-2, 1e-3):
        v = v_h * (1 + delta)
        err = np.abs(ac.linearised(v, c_h - delta, point)[0] - ac.exact(v, c_h - delta)[0]).max()
        assert err < 50 * delta**2 * np.abs(q_h).max() + 1e-15  # second-order remainder
    # sliding underestimates the quadratic drag away from the expansion point (the paper's remark)
    v = v_h * 0.8
    assert ac.linearised(v, c_h, point)[0][1] < ac.exact(v, c_h)[0][1]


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
        ac = AeroModel.from_scenario(sc).scaled(0.8)
        rhs = DespunRHS(sc, ac)
        v_h, c_h = np.array([5.0, 0.4, -0.1]), 0.98
        rhs.aero.set_expansion(v_h, c_h)
        for _ in range(5):
            y = rng.normal(size=18)
            y[6:15] = rotation_exp(rng.normal(size=3)).ravel()
            expected = state_derivative(y, sc, ac, (v_h, c_h) if linearization == "sliding" else None)
            assert np.allclose(rhs(0.0, y), expected, rtol=1e-13, atol=1e-13)


def test_aero_model_interface():
    model, sc = constants()
    assert model.active and not model.sliding and not model.scaled(0.0).active
    assert np.allclose(model.scaled(0.5).coeffs, 0.5 * model.coeffs)
    v, c = np.array([[12.0, 0.3, -0.4], [3.0, 1.0, 0.0]]), np.array([0.97, 0.9])
    q = model.quantities(v, c)
    force, moment = model.force_and_moment(q)
    point = model.point_evaluator()
    for i in range(2):
        f, m = point(*v[i], c[i])
        assert np.allclose(f, force[i], rtol=1e-15) and np.allclose(m, moment[i], rtol=1e-15)
    loads = model.loads(v, c)
    assert np.allclose(loads.force, force) and np.allclose(loads.moment, moment)
    # validity: near-axial ascent below the incompressible speed limit
    assert model.out_of_range(np.array([10.0, 10.0, 150.0]), np.array([0.99, 0.3, 0.99])).tolist() == [
        False, True, True,
    ]  # fmt: skip
    from statetime.aero import AeroModel

    inactive = AeroModel.from_scenario(scenario("ballistic-pulses"))
    assert not inactive.active and inactive.loads(v, c) is None and not inactive.out_of_range(1e9, -1.0)


@pytest.mark.parametrize("sliding", [False, True])
def test_compiled_loads_match_the_vectorised_model(sliding):
    """The state-time kernels evaluate the loads compiled, point by point (aero.loads_at);
    the vectorised AeroModel.loads is the statement they must agree with, derivatives too."""
    from statetime.aero import LOADS_AT_SIZE, loads_at

    model, _ = constants()
    model = dataclasses.replace(model.scaled(0.8), sliding=sliding)
    rng = np.random.default_rng(5)
    n = 40
    v, c = rng.normal(size=(n, 3)) * 8.0, rng.uniform(0.6, 1.0, size=n)
    point = model.expansion_values(rng.normal(size=(n, 3)) * 8.0, rng.uniform(0.6, 1.0, size=n)) if sliding else None
    expected = model.loads(v, c, point)
    f, df, packed = model.kernel_inputs(c[:, None], point)
    shapes = {"force": (3,), "moment": (3,), "dF_dv": (3, 3), "dF_dc": (3,), "dM_dv": (3, 3), "dM_dc": (3,),
              "dF_dext": (3, 2), "dM_dext": (3, 2)}  # the layout of LOADS_AT_SIZE, in order  # fmt: skip
    out = {name: np.zeros((n,) + shape) for name, shape in shapes.items()}
    for e in range(n):
        flat = np.zeros(LOADS_AT_SIZE)
        loads_at(*v[e], c[e], *f[e, 0], *df[e, 0], packed[e if sliding else 0], model.k, sliding, True,
                 np.zeros((7, 3)), flat)  # fmt: skip
        offset = 0
        for name, shape in shapes.items():
            size = int(np.prod(shape))
            out[name][e] = flat[offset : offset + size].reshape(shape)
            offset += size
    for name in out:
        want = getattr(expected, name)
        if want is None:
            assert not sliding and name.endswith("ext")
            continue
        assert np.allclose(out[name], want, rtol=1e-14, atol=1e-14 * np.abs(want).max()), name
