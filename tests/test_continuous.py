"""Continuous solutions, t_eval and events (issue 28, items 1 and 2): a run is a function of time,
whatever solver made it, and any two runs of one scenario compare."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from conftest import scenario

import statetime
from statetime.errors import RunDataError, UsageError
from statetime.models.rigid_body import events
from statetime.reports.compare.metrics import error_statistics
from statetime.results.trajectory import Trajectory
from statetime.solvers import get_solver

SOLVERS = ("statetime", "scipy", "exudyn", "parareal")


@pytest.fixture(scope="module")
def top():
    """The torque-free top thrown up at 3 m/s: a parabola in x1, so apogee and touchdown are exact."""
    return scenario("torque-free-top")


@pytest.fixture(scope="module")
def flight():
    return scenario("type200-reduced-spin")


@pytest.fixture(scope="module")
def statetime_run(flight):
    return get_solver("statetime").solve(flight, throw=True)


def test_a_state_time_run_is_its_element_polynomials(flight, statetime_run):
    run = statetime_run
    assert run.sol_kind == "element polynomials"
    again = run.at(run.t, run.side)  # at the sample rows: the sampled states themselves
    for field in ("x", "v", "omega", "dcm", "aero"):
        np.testing.assert_array_equal(getattr(again, field), getattr(run, field))
    pulse = flight.pulses.times[0]
    before, after = run.at(pulse, -1), run.at(pulse, +1)
    assert before.side[0] == -1 and after.side[0] == 1
    assert after.v[0, 0] - before.v[0, 0] > 0.1  # the pulse's jump, not an average
    middle = 0.5 * (run.t[1] + run.t[2])  # between two element boundaries
    reference = get_solver("scipy").solve(flight, throw=True, dense_output=True)
    assert reference.sol_kind == "dense output"
    gap = abs(run.at(middle).x[0, 0] - reference.at(middle).x[0, 0])
    assert gap < 1e-6, gap  # the mesh's accuracy between nodes, not a sample's neighbour


@pytest.mark.parametrize("name", SOLVERS)
def test_t_eval_reports_those_times_for_every_solver(flight, name):
    pulse = flight.pulses.times[0]
    wanted = np.unique([0.0, 0.5 * pulse, pulse, 0.123456, flight.duration])
    run = get_solver(name).solve(flight, throw=True, t_eval=wanted)
    np.testing.assert_array_equal(run.t, wanted)  # one row per time, as solve_ivp's
    assert list(run.side[run.t == pulse]) == [1] and not run.side[run.t != pulse].any()  # after the pulse
    both = get_solver(name).solve(flight, throw=True, t_eval=np.sort([*wanted, pulse]))  # a pulse time twice
    assert list(both.side[both.t == pulse]) == [-1, 1] and len(both.t) == len(wanted) + 1
    np.testing.assert_array_equal(both.x[both.side == 1], run.x[run.side == 1])
    full = get_solver(name).solve(flight, throw=True)
    final = full.x[-1, 0]
    assert abs(run.x[-1, 0] - final) <= 1e-9 * abs(final)  # the same flight, reported at other times


def test_t_eval_as_solve_ivp_refuses_it(flight):
    pulse = flight.pulses.times[0]
    with pytest.raises(UsageError, match=r"t_eval must be in increasing order: t_eval\[1\]"):
        get_solver("scipy").solve(flight, t_eval=[0.2, 0.1])
    with pytest.raises(UsageError, match="more than twice"):
        get_solver("scipy").solve(flight, t_eval=[pulse] * 3)


def test_a_refined_mesh_compares_with_a_default_scipy_run(flight, statetime_run):
    reference = get_solver("scipy").solve(flight, throw=True)
    fine = get_solver("statetime").solve(
        flight, throw=True, elements_per_interval=2 * flight.statetime.elements_per_interval
    )
    assert len(fine.t) != len(reference.t)
    coarse_error = error_statistics(statetime_run, reference)["height"]["max_abs"]
    fine_error = error_statistics(fine, reference)["height"]["max_abs"]
    assert fine_error < coarse_error / 8  # k = 2: fourth order at the nodes, so 16x for half the elements


def test_runs_without_continuous_solutions_on_other_rows_are_refused(flight, tmp_path):
    a = get_solver("scipy").solve(flight, throw=True)
    b = get_solver("scipy").solve(flight, throw=True, t_eval=np.linspace(0, flight.duration, 11))
    with pytest.raises(RunDataError, match="neither carries its continuous solution"):
        error_statistics(a, b)


def test_a_run_read_back_or_sent_elsewhere_interpolates_its_samples(flight, statetime_run, tmp_path):
    statetime_run.write(tmp_path / "run")
    read = Trajectory.read(tmp_path / "run")
    sent = pickle.loads(pickle.dumps(statetime_run))
    for run in (read, sent):
        assert run.sol is None and run.sol_kind == "interpolated samples"
    middle = 0.5 * (statetime_run.t[10] + statetime_run.t[11])
    exact = statetime_run.at(middle)
    approx = read.at(middle)
    assert abs(approx.x[0, 0] - exact.x[0, 0]) < 1e-8  # O(dt^4) Hermite with the sampled v
    np.testing.assert_allclose(read.at(read.t, read.side).x, read.x, rtol=0, atol=1e-12)


def test_times_outside_the_flight_are_refused(flight, statetime_run):
    with pytest.raises(UsageError, match=r"inside the flight"):
        statetime_run.at(flight.duration + 1)
    with pytest.raises(UsageError, match=r"t_eval must be finite times inside the flight"):
        get_solver("scipy").solve(flight, t_eval=[0.0, np.nan])
    with pytest.raises(UsageError, match=r"t_eval must be a non-empty 1-D array"):
        get_solver("scipy").solve(flight, t_eval=[])


@pytest.mark.parametrize("name", SOLVERS)
def test_apogee_and_touchdown_of_a_parabola(top, name):
    g, v0 = top.environment.gravity, top.initial.velocity[0]
    run = get_solver(name).solve(top, throw=True, events=["apogee", "touchdown", events.height_crossing(0.2)])
    (apogee,), (touchdown,), rises_and_falls = run.t_events
    assert abs(apogee - v0 / g) < 1e-9 and abs(touchdown - 2 * v0 / g) < 1e-9
    assert len(rises_and_falls) == 2  # up through 0.2 m and down through it
    np.testing.assert_allclose(run.y_events[0][0, 3], 0.0, atol=1e-9)  # v1 = 0 at the top
    assert run.t[-1] == touchdown and abs(run.x[-1, 0]) < 1e-9  # the terminal event ends the flight
    assert "terminal event touchdown" in run.message and run.info["terminated"]["event"] == "touchdown"


def test_events_are_written_and_read_back(top, tmp_path):
    run = statetime.solve(top, events=[events.apogee])
    run.write(tmp_path / "run")
    read = Trajectory.read(tmp_path / "run")
    np.testing.assert_array_equal(read.t_events[0], run.t_events[0])
    assert read.info["events"][0]["name"] == "apogee"


def test_a_tilt_threshold_and_a_direction(top):
    rising = events.height_crossing(0.2, direction=+1)
    run = statetime.solve(top, events=[rising, events.tilt_threshold(-2.0)])
    assert len(run.t_events[0]) == 1 and len(run.t_events[1]) == 0  # C11 >= -1 > -2: never


def test_bad_events_are_refused(top):
    with pytest.raises(UsageError, match=r"no event named 'apogea'; named events: apogee, touchdown"):
        statetime.solve(top, events="apogea")
    with pytest.raises(UsageError, match=r"an event is a function"):
        statetime.solve(top, events=[3])
