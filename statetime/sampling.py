"""The temporal mesh's breakpoints and the sample grid that every solver reports on.

Breakpoints are 0, every pulse time and the final time. The state-time mesh puts
``elements_per_interval`` equal elements between consecutive breakpoints; with
``[output] sample = "nodes"`` every solver reports at those element boundaries, so the
references can be compared with the state-time solution where it claims its accuracy.
At each pulse time two rows are reported: the pre-pulse limit (side -1), then the
post-pulse limit (side +1).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime.errors import CallerError, UsageError

# Relative distance (of the duration) under which a spacing-grid time is a pulse time or the
# final time: k * dt lands within a few ulps of them (60 * 0.005 = 0.30000000000000004).
SNAP = 1e-9
MAX_ROWS = 10**7  # the most sample rows a run reports (statetime.running.resources refuses more)


def breakpoints(scenario) -> NDArray:
    """0, the pulse times and the duration, shape (P + 2,), in s."""
    return np.concatenate(([0.0], np.asarray(scenario.pulses.times, dtype=float), [scenario.duration]))


def element_boundaries(scenario) -> NDArray:
    """Element boundary times, shape (n_e + 1,): each interval between breakpoints split
    into ``[statetime] elements_per_interval`` equal elements. With ``pulse_offset`` = theta > 0
    (dG only) every pulse's interval starts theta of an element before the pulse, so that the
    pulse falls inside its interval's first element."""
    m = scenario.statetime.elements_per_interval
    b = breakpoints(scenario)
    theta = scenario.statetime.pulse_offset
    if theta:
        b = b.copy()
        b[1:-1] -= theta * (b[2:] - b[1:-1]) / m
    frac = np.arange(m) / m
    inner = (b[:-1, None] + (b[1:] - b[:-1])[:, None] * frac[None, :]).ravel()
    return np.concatenate((inner, [b[-1]]))


def sample_grid(scenario) -> tuple[NDArray, NDArray]:
    """Sample times and sides for the scenario's ``[output] sample`` setting.

    Returns
    -------
    t : ndarray, shape (n,) - s, non-decreasing; pulse times appear twice.
    side : ndarray of int, shape (n,) - -1 pre-pulse, +1 post-pulse, 0 otherwise.
    """
    pulse_times = np.asarray(scenario.pulses.times, dtype=float)
    if scenario.output.sample == "nodes":
        base = element_boundaries(scenario)
    else:
        dt = float(scenario.output.sample)
        count = int(np.floor(scenario.duration / dt + SNAP))
        marks = np.concatenate((pulse_times, [scenario.duration]))
        grid = np.arange(count + 1) * dt
        # a grid point within rounding of a pulse (0.3 against 0.30000000000000004) is that pulse:
        # otherwise it would become an extra, two-valued "ordinary" row at the pulse time
        nearest = _nearest(marks, grid)
        grid = np.where(np.abs(grid - nearest) <= SNAP * scenario.duration, nearest, grid)
        base = np.union1d(grid, marks)
        base = base[base <= scenario.duration]
    return with_pulse_sides(base, pulse_times)


def requested_times(scenario, t_eval) -> NDArray:
    """``t_eval`` (solve_ivp's: the times to report, s, in increasing order) as given; a time within
    rounding of a pulse or of the final time is that time (as the spacing grid's). Raises
    UsageError for times that are not finite, not 1-D, not sorted, outside [0, duration] or more
    than MAX_ROWS."""
    try:
        given = np.asarray(t_eval)
    except (TypeError, ValueError):  # ragged
        given = np.asarray([None])
    if given.dtype.kind not in "biuf":  # text, objects: solve_ivp refuses them too
        raise CallerError(f"t_eval must be an array of times (s), got {_shown(t_eval)}")
    t = given.astype(float)
    duration = scenario.duration
    if t.ndim != 1 or not len(t):
        raise UsageError(f"t_eval must be a non-empty 1-D array of times, got shape {t.shape}")
    if len(t) > MAX_ROWS:
        raise UsageError(f"t_eval has {len(t)} times; at most {MAX_ROWS:.0e} sample rows are reported")
    if not np.all(np.isfinite(t)) or t.min() < 0 or t.max() > duration * (1 + SNAP):
        raise UsageError(f"t_eval must be finite times inside the flight, [0, {duration:g}] s")
    if np.any(np.diff(t) < 0):  # solve_ivp refuses them too: a sorted copy would answer another question
        first = int(np.argmax(np.diff(t) < 0))
        raise UsageError(f"t_eval must be in increasing order: t_eval[{first + 1}] = {t[first + 1]:g} s comes after "
                         f"{t[first]:g} s")  # fmt: skip
    marks = np.concatenate((np.asarray(scenario.pulses.times, dtype=float), [duration]))
    nearest = _nearest(marks, t)
    return np.where(np.abs(t - nearest) <= SNAP * duration, nearest, t)


def requested_rows(t: NDArray, wanted: NDArray, pulse_times: NDArray) -> NDArray:
    """The index, in the sorted sample rows ``t`` (:func:`with_pulse_sides`'s, which hold every time of
    ``wanted``), of each time of ``wanted`` (:func:`requested_times`): one row per time, as solve_ivp's.
    At a pulse time the post-pulse limit (the state the next interval starts from); a pulse time given
    twice, both limits (before, then after). UsageError for a pulse time given more than twice."""
    times, first, counts = np.unique(wanted, return_index=True, return_counts=True)
    at_pulse = np.isin(times, pulse_times)
    if np.any(at_pulse & (counts > 2)):
        raise UsageError(f"t_eval names the pulse time {times[at_pulse & (counts > 2)][0]:g} s more than twice: "
                         "once gives the state after the pulse, twice both limits (before, after)")  # fmt: skip
    row = np.searchsorted(t, wanted, side="left")  # a pulse time's first row is its pre-pulse limit
    repeat = np.arange(len(wanted)) - np.repeat(first, counts)  # 0 for a time's first mention, 1 for its second
    once = np.repeat(at_pulse & (counts == 1), counts)
    second = np.repeat(at_pulse & (counts == 2), counts) & (repeat == 1)
    return row + (once | second)


def _shown(value, width: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def _nearest(marks: NDArray, times: NDArray) -> NDArray:
    """The element of the sorted ``marks`` nearest to each of ``times`` (O(n log P))."""
    right = np.clip(np.searchsorted(marks, times), 1, len(marks) - 1) if len(marks) > 1 else np.zeros(len(times), int)
    left = np.maximum(right - 1, 0)
    pick = np.where(np.abs(times - marks[left]) <= np.abs(marks[right] - times), left, right)
    return marks[pick]


def with_pulse_sides(times: NDArray, pulse_times: NDArray) -> tuple[NDArray, NDArray]:
    """Duplicate every time that is a pulse time into a (-1, +1) pair of rows."""
    times = np.asarray(times, dtype=float)
    is_pulse = np.isin(times, pulse_times)
    repeat = np.where(is_pulse, 2, 1)
    t = np.repeat(times, repeat)
    side = np.zeros(t.shape, dtype=int)
    starts = np.cumsum(repeat) - repeat
    side[starts[is_pulse]] = -1
    side[starts[is_pulse] + 1] = 1
    return t, side


def interval_index(t: NDArray, side: NDArray, pulse_times: NDArray) -> NDArray:
    """Index h of the inter-pulse interval (t_h, t_h+1] each sample belongs to.

    Interval 0 runs from 0 to the first pulse; a post-pulse row belongs to the interval
    that the pulse opens, a pre-pulse row to the one it closes.
    """
    t = np.asarray(t, dtype=float)
    idx = np.searchsorted(pulse_times, t, side="left")
    at_pulse = np.isin(t, pulse_times) & (np.asarray(side) > 0)
    return idx + at_pulse.astype(int)
