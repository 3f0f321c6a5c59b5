"""The symbolic front end (statetime.models.symbolic): the rigid body written with sympy.physics.mechanics
(Kane's method) is the hand-written one: its compiled law and exact Jacobian on random states, and the
flight SciPy flies with it, to 1e-12."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import one_line_exit_2, scenario
from test_diffrax import random_states

from statetime.errors import ScenarioError
from statetime.models import model_of
from statetime.models.rigid_body.dynamics import despun_linearization
from statetime.models.rigid_body.symbolic import rigid_body_law
from statetime.solvers import get_solver, run_solver

STATES = 1000


@pytest.mark.parametrize("name", ["type200-reduced-spin", "ballistic-pulses"])
def test_the_kane_law_and_its_jacobian_are_the_hand_written_ones(name):
    sc = scenario(name)
    hand, kane = model_of(sc), model_of(sc.replace(model="rigid_body_sympy"))
    ys = random_states(np.random.default_rng(5), STATES)
    rhs = hand.rhs()
    craft, law, point, k, active, sliding, _, _ = rhs.kernel_args()
    ours, jacobians = np.empty((STATES, 18)), np.empty((STATES, 18, 18))
    despun_linearization(ys, craft, law, point[None, :], np.zeros(STATES, dtype=np.int64), k, active, sliding, ours,
                         jacobians)  # fmt: skip
    symbolic = rigid_body_law()
    theirs = np.array([symbolic.f(0.0, y, kane.law_parameters) for y in ys])
    their_jacobians = np.array([symbolic.jacobian(0.0, y, kane.law_parameters) for y in ys])
    for field in hand.state.fields:  # each field's derivative to 1e-13 of its largest (w1' is round-off: I2 = I3)
        part = hand.state[field.name]
        assert np.max(np.abs(theirs[:, part] - ours[:, part])) <= 1e-13 * np.max(np.abs(ours[:, part])), field.name
    assert np.max(np.abs(their_jacobians - jacobians)) <= 1e-13 * np.max(np.abs(jacobians))
    one, reference = kane.rhs()(0.0, ys[0]), rhs(0.0, ys[0])  # the model's own right-hand side, as the marchers call it
    assert np.max(np.abs(one - reference)) <= 1e-13 * np.max(np.abs(reference))


def test_the_kane_rigid_body_flies_the_hand_written_flight():
    sc = scenario("type200-reduced-spin").replace({"reference.scipy_rtol": 1e-13})
    hand = run_solver("scipy", sc, throw=True)
    kane = run_solver("scipy", sc.replace(model="rigid_body_sympy"), throw=True)
    assert kane.ok and len(kane.t) == len(hand.t)
    for field in ("x", "v", "omega", "dcm", "aero"):
        a, b = getattr(kane, field), getattr(hand, field)
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), field


def test_a_solver_that_cannot_fly_the_model_says_so_and_names_those_that_can():
    sc = scenario("type200-reduced-spin").replace(model="rigid_body_sympy")
    refusal = r"model: solver 'diffrax' flies 'rigid_body', not 'rigid_body_sympy'; "
    with pytest.raises(ScenarioError, match=refusal + r"the solvers that fly it: statetime, scipy, parareal, dop853"):
        get_solver("diffrax").check_resources(sc)


@pytest.mark.parametrize(
    ("settings", "key"),
    [({"aero.linearization": "sliding"}, "aero.linearization"),
     ({"aero.model": "table", "aero.table": [[0.5, 0.1, 0.3, 0.01], [0.8, 0.05, 0.25, 0.005],
                                             [0.95, 0.02, 0.22, 0.002], [1.0, 0.0, 0.2, 0.0]]}, "aero.model")],
)  # fmt: skip
def test_what_the_kane_rigid_body_cannot_state_is_refused_on_loading(settings, key):
    with pytest.raises(ScenarioError, match=key):
        scenario("type200-reduced-spin").replace({**settings, "model": "rigid_body_sympy"})


def test_the_command_line_runs_a_solver_that_flies_the_model_and_refuses_one_that_does_not(capsys, tmp_path):
    from statetime.reports.cli import main

    args = ["run", "type200-reduced-spin", "--set", "model=rigid_body_sympy", "--out"]
    assert main([*args, str(tmp_path / "scipy"), "--solver", "scipy"]) == 0
    assert main([*args, str(tmp_path / "statetime"), "--solver", "statetime"]) == 0  # the generic kernels
    capsys.readouterr()  # the runs' own lines (a compilation's among them)
    err = one_line_exit_2(capsys, [*args, str(tmp_path / "diffrax"), "--solver", "diffrax"])
    assert "model: solver 'diffrax' flies 'rigid_body', not 'rigid_body_sympy'" in err
    assert not (tmp_path / "diffrax").exists()


def test_lagranges_method_gives_the_law_and_jacobian_of_a_pendulum():
    import sympy
    import sympy.physics.mechanics as me

    from statetime.models.symbolic import first_order_law

    theta = me.dynamicsymbols("theta")
    g, length, mass = sympy.symbols("g l m")
    frame_n = me.ReferenceFrame("N")
    pivot, bob = me.Point("O"), me.Point("P")
    pivot.set_vel(frame_n, 0)
    bob.set_pos(pivot, length * (sympy.cos(theta) * frame_n.x + sympy.sin(theta) * frame_n.y))
    bob.set_vel(frame_n, bob.pos_from(pivot).dt(frame_n))
    particle = me.Particle("P", bob, mass)
    particle.potential_energy = -mass * g * length * sympy.cos(theta)
    lagrange = me.LagrangesMethod(me.Lagrangian(frame_n, particle), [theta])
    lagrange.form_lagranges_equations()
    rate = theta.diff()
    law = first_order_law(lagrange, [rate, theta], [g, length, mass])  # the state in an order of the user's
    p = np.array([9.81, 0.7, 0.3])
    for y in np.random.default_rng(2).uniform(-3.0, 3.0, (50, 2)):
        w, th = y
        assert np.allclose(law.f(0.0, y, p), [-p[0] / p[1] * np.sin(th), w], rtol=1e-14, atol=1e-14)
        assert np.allclose(law.jacobian(0.0, y, p), [[0.0, -p[0] / p[1] * np.cos(th)], [1.0, 0.0]], rtol=1e-14,
                           atol=1e-14)  # fmt: skip
    with pytest.raises(ValueError, match="must name each of"):
        first_order_law(lagrange, [theta], [g, length, mass])
