"""The dual-spin spacecraft (statetime.models.gyrostat): its law's exact Jacobian, the physics it must
keep (momentum and energy between the firings, the momentum's jump at one), the torque-free nutation of
the axisymmetric case in closed form, and every solver that flies it agreeing on its bundled scenario."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scenario
from scipy.integrate import solve_ivp

from statetime.models.gyrostat.model import (
    C_,
    W_,
    Gyrostat,
    S,
    energy,
    gyrostat_jacobian,
    gyrostat_law,
    momentum,
    thruster_increment,
)
from statetime.solvers import run_solver


@pytest.fixture(scope="module")
def nutation():
    return scenario("gyrostat-nutation")


def law_parameters(sc, **changes):
    return Gyrostat(sc.replace({f"parameters.{k}": v for k, v in changes.items()})).law_parameters()


@pytest.mark.parametrize("changes", [{}, {"rotor_axis": [0.3, 0.1, 1.0], "motor_torque": 0.7}])
def test_the_jacobian_is_the_laws_derivative(nutation, changes):
    p = law_parameters(nutation, **changes)
    rng = np.random.default_rng(2)
    for _ in range(5):
        y = rng.standard_normal(14)
        step = 1e-6 * np.eye(14)
        numeric = np.array([(gyrostat_law(0.0, y + e, p) - gyrostat_law(0.0, y - e, p)) / 2e-6 for e in step]).T
        assert np.allclose(gyrostat_jacobian(0.0, y, p), numeric, rtol=1e-7, atol=1e-8)


def test_between_firings_momentum_and_energy_are_kept_and_the_axisymmetric_nutation_is_the_closed_form(nutation):
    body = Gyrostat(nutation)
    p, y0 = body.law_parameters(), body.initial_state()
    t = np.linspace(0.0, 10.0, 41)
    ys = solve_ivp(lambda t, y: gyrostat_law(t, y, p), (0.0, 10.0), y0, method="DOP853", rtol=1e-13, atol=1e-15,
                   t_eval=t).y.T  # fmt: skip
    h = momentum(ys, p)
    assert np.max(np.abs(h - h[0])) <= 1e-12 * np.linalg.norm(h[0])  # measured 8e-16
    e = energy(ys, p)
    assert np.max(np.abs(e - e[0])) <= 1e-12 * e[0]
    # I1 = I2: the transverse rates turn at lambda = (h3 - I1 w3) / I1 in B, h3 = I3 w3 + J s
    inertia, jr = p[:3], p[3]
    w0 = y0[W_]
    lam = (inertia[2] * w0[2] + jr * y0[S] - inertia[0] * w0[2]) / inertia[0]
    transverse = (w0[0] + 1j * w0[1]) * np.exp(1j * lam * t)
    assert np.max(np.abs(ys[:, W_.start] + 1j * ys[:, W_.start + 1] - transverse)) <= 1e-11
    assert np.allclose(ys[:, W_.start + 2], w0[2], rtol=0, atol=1e-13) and np.allclose(ys[:, S], y0[S], atol=1e-11)


def test_a_firing_moves_the_momentum_by_its_impulse_and_keeps_the_rotors_axial_momentum(nutation):
    p = law_parameters(nutation, rotor_axis=[0.3, 0.1, 1.0])
    rng = np.random.default_rng(4)
    y = rng.standard_normal(14)
    y[C_] = np.linalg.qr(rng.standard_normal((3, 3)))[0].ravel()
    impulse = np.array([0.4, -0.2, 0.1])
    after = y + thruster_increment(y, impulse, p)
    jump = momentum(after[None], p)[0] - momentum(y[None], p)[0]
    scale = np.linalg.norm(momentum(y[None], p)[0])  # the jump is a difference of momenta of this size
    assert np.allclose(jump, y[C_].reshape(3, 3) @ impulse, rtol=0, atol=1e-14 * scale)  # C dH, in N
    a, jr = p[4:7], p[3]
    assert jr * (a @ after[W_] + after[S]) == pytest.approx(jr * (a @ y[W_] + y[S]), rel=1e-14)


def test_every_solver_that_flies_it_agrees_and_the_momentum_jumps_by_the_impulses(nutation):
    runs = {name: run_solver(name, nutation) for name in ("statetime", "scipy", "dop853")}
    assert all(r.ok for r in runs.values()), {k: r.message for k, r in runs.items()}
    ref = runs["scipy"]
    gates = dict(nutation.gates.items())
    for field in ("C", "w"):  # measured: C 1.6e-8, w 4.0e-8 rad/s (dG(3) 16 per interval)
        assert np.max(np.abs(runs["statetime"].field(field) - ref.field(field))) <= gates[field], field
    # the compiled DOP853 at the same tolerance: measured 7e-12 rad/s (the step sequences part by round-off)
    assert np.max(np.abs(runs["dop853"].field("w") - ref.field("w"))) <= 1e-9 * np.max(np.abs(ref.field("w")))
    p = Gyrostat(nutation).law_parameters()
    h = momentum(ref.y, p)
    pre, post = np.flatnonzero(ref.side < 0), np.flatnonzero(ref.side > 0)
    _, _, angular = nutation.pulses.arrays()
    kicks = np.einsum("nij,nj->ni", ref.y[pre][:, C_].reshape(-1, 3, 3), angular)
    assert np.max(np.abs(h[post] - h[pre] - kicks)) <= 1e-12 * np.max(np.linalg.norm(h, axis=1))
    between = np.diff(h, axis=0)[ref.side[1:] <= 0]  # consecutive rows inside an interval
    assert np.max(np.abs(between)) <= 1e-10 * np.max(np.linalg.norm(h, axis=1))


def test_cg_keeps_the_quadratic_invariants_between_firings(nutation):
    """Gauss collocation (cG at its nodes) keeps every quadratic invariant: the momentum in N, C h, and
    the energy; measured 6e-12 and 4e-16 relative per element at cG(3) 8 per interval."""
    run = run_solver("statetime", nutation.with_statetime(formulation="cg", order=3, elements_per_interval=8))
    assert run.ok, run.message
    p = Gyrostat(nutation).law_parameters()
    h, e = momentum(run.y, p), energy(run.y, p)
    inside = run.side[1:] <= 0
    assert np.max(np.abs(np.diff(h, axis=0)[inside])) <= 1e-10 * np.max(np.linalg.norm(h, axis=1))
    assert np.max(np.abs(np.diff(e)[inside])) <= 1e-12 * np.max(e)


@pytest.mark.parametrize(
    ("change", "key", "says"),
    [({"parameters": {"inertia": [1.0, 1.0, 3.0]}}, "parameters.inertia", "triangle inequality"),
     ({"parameters": {"spin": 3.0}}, "parameters.spin", "unknown parameter of model 'gyrostat'"),
     ({"craft": {"mass": 1.0, "inertia": [1.0, 1.0, 1.0]}}, "craft", "model 'gyrostat' reads no [craft]"),
     ({"gates": {"height": 1e-3}}, "gates.height", "model 'gyrostat' has no field 'height'"),
     ({"gates": {"w": 0.0}}, "gates.w", "must be > 0")],
)  # fmt: skip
def test_what_a_gyrostat_scenario_cannot_say_is_refused_naming_the_key(nutation, change, key, says):
    from statetime.errors import ScenarioError
    from statetime.scenario.load import scenario_from_dict

    document = nutation.to_document()
    for section, values in change.items():
        document[section] = {**document.get(section, {}), **values} if section != "gates" else values
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(document, source="g.toml")
    assert info.value.key == key and says in str(info.value), str(info.value)


def test_a_rigid_body_scenario_needs_its_craft_and_takes_no_parameters():
    from statetime.errors import ScenarioError
    from statetime.scenario.load import scenario_from_dict

    document = scenario("torque-free-top").to_document()
    with pytest.raises(ScenarioError, match="parameters.mass.*declares no parameters"):
        scenario_from_dict({**document, "parameters": {"mass": 1.0}}, source="r.toml")
    with pytest.raises(ScenarioError, match="craft"):
        scenario_from_dict({k: v for k, v in document.items() if k != "craft"}, source="r.toml")


def test_exudyns_two_bodies_and_revolute_joint_agree_with_the_gyrostats_equations(nutation):
    """Exudyn's multibody model (the platform and the rotor joined by its revolute joint, the firings as
    jumps by its own mass matrix) against SciPy on the gyrostat's equations at rtol 1e-13: the platform
    rates within 1e-8 of their size (measured 3.9e-11)."""
    exudyn = run_solver("exudyn", nutation)
    assert exudyn.ok, exudyn.message
    tight = run_solver("scipy", nutation.replace({"reference.scipy_rtol": 1e-13}))
    w = tight.field("w")
    assert np.max(np.abs(exudyn.field("w") - w)) <= 1e-8 * np.max(np.abs(w))
    assert np.max(np.abs(exudyn.field("C") - tight.field("C"))) <= 1e-8
