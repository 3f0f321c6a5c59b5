"""The model as a unit (statetime.models): its state declared once as fields, and the marching
references reading the scenario's model through the interface, not the rigid body's modules."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scenario

from statetime.errors import UsageError
from statetime.models import MODELS, Field, Model, StateLayout, model_class, model_of
from statetime.models.rigid_body import state
from statetime.models.rigid_body.model import RigidBody
from statetime.models.rigid_body.pulses import rate_jump, velocity_jump
from statetime.results.checks import predicted_out_of_model
from statetime.results.trajectory import COLUMNS
from statetime.solvers import run_solver


def test_the_rigid_bodys_slots_and_columns_are_its_fields():
    layout = RigidBody.state
    assert layout.size == state.Y_SIZE == 18 and state.NODE_SIZE == state.CG_NODE.size == 15
    assert [layout[f.name] for f in layout.fields] == [state.Y_X, state.Y_V, state.Y_C, state.Y_W]
    assert COLUMNS[2 : 2 + layout.size] == layout.columns and COLUMNS[2 + layout.size :] == RigidBody.derived_columns
    assert layout.units[layout["w"]] == ("rad/s",) * 3 and layout.of_role("attitude")[0].components[0] == "C11"
    assert state.C11 == state.CG_NODE["C"].start == state.MARCHING["C"].start


@pytest.mark.parametrize(
    ("fields", "says"),
    [
        (lambda: (Field("x", 2, "m", "position", "a"), Field("x", 1, "m", "position", "b")), "declared twice"),
        (lambda: (Field("x", 2, "m", "place", "a"),), "role 'place'"),
        (lambda: (Field("x", 2, "m", "position", "a", components=("x",)),), "1 component names for 2 values"),
    ],
)
def test_a_layout_refuses_what_cannot_be_a_state(fields, says):
    with pytest.raises(ValueError, match=says):
        StateLayout(fields())


def test_a_model_is_found_by_name_and_an_unknown_one_is_refused():
    assert model_class("rigid_body") is RigidBody and isinstance(model_of(scenario("type200-3s")), Model)
    with pytest.raises(UsageError, match="no model named 'gyro'; known: gyrostat, rigid_body"):
        model_class("gyro")


def test_the_pulse_map_is_the_pulses_jumps_one_by_one_and_in_a_batch():
    sc = scenario("type200-reduced-spin")
    body = model_of(sc)
    times, linear, angular = sc.pulses.arrays()
    rng = np.random.default_rng(3)
    y = rng.normal(size=(len(times), body.state.size))
    after = body.jump(y, np.arange(len(times)))
    for h in range(len(times)):
        one = body.jump(y[h : h + 1], np.array([h]))[0]
        assert np.array_equal(one, after[h])  # a batch gives each row the single pulse's bits
        dcm = y[h, state.Y_C].reshape(3, 3)
        assert np.array_equal(one[state.Y_V], y[h, state.Y_V] + velocity_jump(dcm, linear[h], sc.craft.mass))
        assert np.array_equal(one[state.Y_W], y[h, state.Y_W] + rate_jump(angular[h], sc.craft.inertia))
    assert np.array_equal(after[:, state.Y_X], y[:, state.Y_X]) and np.array_equal(after[:, state.Y_C], y[:, state.Y_C])


def test_the_models_range_is_what_check_predicts():
    sc = scenario("type200-3s")
    body = model_of(sc)
    y0 = body.initial_state()
    assert body.outside(0.0, y0) is None and predicted_out_of_model(sc) is None
    tilted = sc.replace({"initial.tilt_deg": 140.0})
    said = model_of(tilted).outside(0.0, model_of(tilted).initial_state())
    assert "leaves the aerodynamic model's range at t = 0 s (C11 = -0.766" in said
    assert "C11 in [0.5, 1]" in predicted_out_of_model(tilted)


class DoubledSpinPulses(RigidBody):
    """The rigid body with each pulse's angular impulse applied twice: a model of its own, to see that
    the marching references take the pulse map from the scenario's model."""

    def jump(self, y, pulses):
        once = super().jump(y, pulses)
        once[:, state.Y_W] += rate_jump(self.angular_impulse[np.asarray(pulses)], self.inertia)
        return once


@pytest.mark.parametrize("solver", ["scipy", "dop853", "parareal"])
def test_the_marchers_fly_the_scenarios_model(monkeypatch, solver):
    sc = scenario("type200-reduced-spin")
    doubled = sc.replace({"pulses.angular_impulse": (2.0 * np.asarray(sc.pulses.angular_impulse)).tolist()})
    expected = run_solver(solver, doubled)
    monkeypatch.setitem(MODELS, "rigid_body", f"{__name__}:DoubledSpinPulses")
    flown = run_solver(solver, sc)
    assert flown.status == expected.status == "converged"
    scale = np.max(np.abs(expected.omega))
    assert np.max(np.abs(flown.omega - expected.omega)) <= 1e-9 * scale
    monkeypatch.setitem(MODELS, "rigid_body", "statetime.models.rigid_body.model:RigidBody")
    assert np.max(np.abs(run_solver(solver, sc).omega - expected.omega)) > 1e-3 * scale


def test_a_plugin_model_is_checked_against_the_contract():
    from statetime.models.base import contract_problem

    class Unnamed(RigidBody):
        name = "other"

    assert "not a subclass of statetime.models.Model" in contract_problem(dict, "mine")
    assert "is named 'other', not its entry point's 'mine'" in contract_problem(Unnamed, "mine")
    assert contract_problem(RigidBody, "rigid_body") is None
    assert "leaves initial_state, pulse_times abstract" in contract_problem(
        type("Bare", (Model,), {"name": "bare", "state": RigidBody.state}), "bare"
    )
