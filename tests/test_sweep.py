"""Sweeps from Python (issue 28, item 3): every combination of some keys, on the suite's executors,
as one DataFrame of results and errors."""

from __future__ import annotations

import pytest
from conftest import scenario

import statetime
from statetime.errors import ScenarioError, UsageError
from statetime.scenario.load import with_settings


def test_a_sweep_solves_every_point_in_worker_processes():
    base = scenario("type200-reduced-spin")
    grid = {"statetime.order": [2, 3], "craft.mass": [0.05, 0.055]}
    frame = statetime.sweep(base, grid, jobs=2)
    assert list(frame.columns[:3]) == ["statetime.order", "craft.mass", "solver"]
    assert len(frame) == 8 and frame["success"].all()
    assert list(frame["solver"][:2]) == ["statetime", "scipy"]  # the gated solver, then its reference
    assert frame.attrs["units"]["height_error"] == "m"
    st = frame[frame["solver"] == "statetime"].set_index(["statetime.order", "craft.mass"])
    assert (st.loc[3]["height_error"] < st.loc[2]["height_error"] / 100).all()  # cG(3): 6th order at nodes
    assert frame[frame["solver"] == "scipy"]["height_error"].isna().all()  # the reference itself
    one = statetime.solve(with_settings(base, {"statetime.order": 3, "craft.mass": 0.055}))
    final = st.loc[(3, 0.055), "final_height"]
    assert abs(final - one.x[-1, 0]) <= 1e-9 * abs(final)  # a worker's point is that scenario's solve


def test_a_bad_point_is_refused_before_any_solve():
    base = scenario("type200-reduced-spin")
    with pytest.raises(ScenarioError, match=r"craft\.mass.*a sweep's value"):
        statetime.sweep(base, {"statetime.order": [2], "craft.mass": [0.05, -1.0]})
    with pytest.raises(ScenarioError, match=r"statetime\.ordr"):
        statetime.sweep(base, {"statetime.ordr": [2]})
    with pytest.raises(UsageError, match=r"no solver named 'scipi'"):
        statetime.sweep(base, {"statetime.order": [2]}, solvers=["scipi"])
    with pytest.raises(UsageError, match=r"non-empty dict"):
        statetime.sweep(base, {})
