"""Trajectory files: exact columns, pulse sides, round trip, failed runs."""

from __future__ import annotations

import json

import numpy as np
from conftest import scenario, solved

from statetime import Trajectory
from statetime.results.trajectory import COLUMNS
from statetime.sampling import sample_grid


def test_round_trip_and_columns(tmp_path):
    sc = scenario("ballistic-pulses")
    traj = solved("ballistic-pulses", "scipy")
    traj.write(tmp_path, sc)
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0]
    assert header == ",".join(COLUMNS)
    back = Trajectory.read(tmp_path)
    assert np.array_equal(back.t, traj.t) and np.array_equal(back.side, traj.side)
    assert np.allclose(back.x, traj.x, rtol=0, atol=0) and np.allclose(back.dcm, traj.dcm, rtol=0, atol=0)
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["status"] == "converged" and record["scenario"]["content_hash"] == sc.content_hash
    assert "wall_time_s" in record and "numpy" in record["versions"]


def test_both_limits_at_pulses():
    sc = scenario("type200-reduced-spin")
    t, side = sample_grid(sc)
    for tp in sc.pulses.times:
        rows = np.flatnonzero(t == tp)
        assert side[rows].tolist() == [-1, 1]
    assert np.all(np.diff(t) >= 0) and side[0] == 0 and side[-1] == 0
    traj = solved("ballistic-pulses", "scipy")
    pre, post = traj.side == -1, traj.side == 1
    g = np.asarray(scenario("ballistic-pulses").pulses.linear_impulse)
    jump = np.einsum("nij,nj->ni", traj.dcm[post], g) / 0.051
    assert np.allclose(traj.v[post] - traj.v[pre], jump, atol=1e-12)


def test_failed_run_writes_no_trajectory(tmp_path):
    (tmp_path / "trajectory.csv").write_text("stale")
    Trajectory.failed("statetime", "Newton did not converge").write(tmp_path)
    assert not (tmp_path / "trajectory.csv").exists()
    back = Trajectory.read(tmp_path)
    assert back.status == "failed" and "Newton" in back.message


def test_spacing_grid_snaps_to_pulse_times():
    from statetime.scenario.load import OutputSettings

    sc = scenario("type200-reduced-spin").replace(output=OutputSettings(sample=0.005))
    t, side = sample_grid(sc)
    gaps = np.diff(t)
    assert np.all((gaps > 0) | ((gaps == 0) & (side[:-1] == -1) & (side[1:] == 1)))  # repeats: (-1, +1) pairs
    for tp in sc.pulses.times:
        close = np.abs(t - tp) < 1e-9
        assert side[close].tolist() == [-1, 1]
    assert t[0] == 0.0 and t[-1] == sc.duration and len(t) == 101 + 12


def test_spacing_sampled_solvers_agree():
    from statetime.scenario.load import OutputSettings
    from statetime.solvers import run_solver

    sc = scenario("type200-reduced-spin").replace(output=OutputSettings(sample=0.005))
    st, ref = run_solver("statetime", sc), run_solver("scipy", sc)
    assert np.array_equal(st.t, ref.t) and np.array_equal(st.side, ref.side)
    # between nodes the interpolant is used: O(h^(k+1)) values, O(h^k) derivatives
    assert np.abs(st.x - ref.x).max() < 1e-6 and np.abs(st.v - ref.v).max() < 1e-4
