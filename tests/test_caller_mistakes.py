"""A caller's mistake in the Python API is raised to the caller (a TypeError or a UsageError that
names the argument), never recorded as a solver's crash after the whole solve; NumPy's scalars are
numbers like Python's."""

from __future__ import annotations

import numpy as np
import pytest

import statetime
from statetime.errors import UsageError

CASE = "torque-free-top"  # a flight of a few hundred ms


@pytest.mark.parametrize("solver", ["scipy", "statetime"])
@pytest.mark.parametrize("t_eval", [["a"], [[0.1], [0.1, 0.2]], {"t": 1}, ["0.1"]])
def test_t_eval_that_is_not_times_is_the_callers_mistake(solver, t_eval):
    with pytest.raises(TypeError, match="t_eval must be an array of times"):
        statetime.solve(CASE, solver, t_eval=t_eval)


def _raising(t, y):
    return 1.0 / 0.0


def _text(t, y):
    return "1.5"


@pytest.mark.parametrize("solver", ["scipy", "statetime"])
@pytest.mark.parametrize(("event", "said"), [(_raising, "event _raising raised ZeroDivisionError"),
                                             (_text, "event _text must return a real number")])  # fmt: skip
def test_an_event_that_raises_or_returns_no_number_is_the_callers_mistake(solver, event, said):
    with pytest.raises(TypeError, match=said):
        statetime.solve(CASE, solver, events=[event])


def test_numpy_scalars_are_numbers():
    def height(t, y):
        return np.float64(y[0] - 0.0)

    height.terminal = np.True_
    height.direction = np.int64(0)
    done = statetime.solve(CASE, "scipy", events=[height])
    assert done.ok, done.message
    frame = statetime.sweep(CASE, {"craft.spin_rate": np.arange(90, 110, 10, dtype=np.int64)}, solvers=["scipy"])
    assert list(frame["status"]) == ["converged", "converged"] and list(frame["craft.spin_rate"]) == [90, 100]


@pytest.mark.parametrize("grid", [{"craft.mass": np.linspace(0.04, 0.06, 1000), "craft.spin_rate": np.arange(1000)},
                                  {"craft.mass": range(10**12)}, {"craft.mass": iter(range(10**12))}])  # fmt: skip
def test_a_sweep_too_large_is_refused_at_once_naming_its_point_count(grid):
    with pytest.raises(UsageError, match=r"sweep: the grid has (1,000,000|1,000,000,000,000|more than 10,000) points"):
        statetime.sweep(CASE, grid)


def test_an_unknown_option_is_the_callers_mistake():
    with pytest.raises(TypeError, match="takes no option 'rtoll'"):
        statetime.solve(CASE, "scipy", rtoll=1e-9)
