"""Events as SciPy's ``solve_ivp`` has them, located on a run's continuous solution.

An event is a function ``g(t, y) -> float`` of the time (s) and the model's state y (n_y,), in its
fields' order (:attr:`Trajectory.y`; the rigid body's: x, v, C row-major, omega, 18 values), or the
name of one of its model's (:attr:`statetime.models.Model.events`; the lightcraft's are
:mod:`statetime.models.rigid_body.events`), with
optional attributes ``terminal`` (bool, or the number of occurrences after which the flight
ends) and ``direction`` (> 0: only g rising through zero, < 0: only falling, 0: both). An
occurrence is a root of g along the flight between pulses: g is evaluated at the continuous
solution's breaks (element boundaries, steps, samples) and each sign change between two of
them in one inter-pulse interval is refined by Brent's method on the continuous solution
(:meth:`Trajectory.at`), so for a state-time run it is a root of the element polynomials. As in
``solve_ivp``, two roots between two breaks cancel and are not seen, a root at the start of the
flight is not an event, and a jump of g at a pulse is not a crossing.

Every solver locates events the same way after its solve, so a terminal event ends the reported
flight at the event (a whole-flight method solves the whole flight first).
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from statetime.errors import CallerError, UsageError
from statetime.sampling import with_pulse_sides

EPS = np.finfo(float).eps


def as_events(events, named: dict[str, Callable] | None = None) -> list[Callable]:
    """``events`` (one function, a name of ``named``: the model's :attr:`statetime.models.Model.events`, or
    a sequence of them) as functions; UsageError for anything else."""
    if events is None:
        return []
    named = named or {}
    items = [events] if callable(events) or isinstance(events, str) else list(events)
    out = []
    for item in items:
        if isinstance(item, str):
            if item not in named:
                words = f"named events: {', '.join(named)}" if named else "its model names none"
                raise UsageError(f"no event named {item!r}; {words}")
            item = named[item]
        if not callable(item):
            raise UsageError(f"an event is a function g(t, y) or the name of one, got {type(item).__name__}")
        out.append(item)
    return out


def name_of(event: Callable) -> str:
    return getattr(event, "__name__", type(event).__name__)


def value_of(event: Callable, t: float, y: NDArray) -> float:
    """g(t, y) of a caller's event function as a float; CallerError (the caller's mistake, raised to
    the caller) when it raises or returns no real number."""
    try:
        value = event(t, y)
    except Exception as exc:
        raise CallerError(f"event {name_of(event)} raised {type(exc).__name__} at t = {t:g} s: {exc}") from exc
    if isinstance(value, np.ndarray) and value.size == 1:
        value = value.reshape(()).item()
    if not isinstance(value, (numbers.Real, np.bool_)):
        raise CallerError(f"event {name_of(event)} must return a real number g(t, y), got {type(value).__name__}")
    return float(value)


def _terminal_count(event: Callable) -> int:
    """How many occurrences end the flight (0: never), from ``terminal`` as solve_ivp reads it."""
    terminal = getattr(event, "terminal", False)
    if isinstance(terminal, (bool, np.bool_)) or terminal is None:
        return int(bool(terminal))
    if not isinstance(terminal, (int, np.integer)) or terminal < 0:
        raise UsageError(f"event {name_of(event)}: terminal must be a bool or a count >= 0, got {terminal!r}")
    return int(terminal)


def locate(trajectory, events: Sequence[Callable]) -> tuple[list[dict], dict | None]:
    """Every occurrence of each event on ``trajectory``'s continuous solution, up to the first
    terminal one.

    Returns
    -------
    records : per event, {"name", "direction", "terminal", "t" (k,), "side" (k,), "y" (k, n_y)}.
    stop : None, or the terminal occurrence that ends the flight {"event", "t", "side"}.
    """
    t_rows, side_rows = trajectory.t, trajectory.side
    pulse_times = np.unique(t_rows[side_rows != 0])
    breaks = trajectory.sol.breaks if trajectory.sol is not None else t_rows
    times = np.union1d(np.unique(t_rows), np.clip(breaks, t_rows[0], t_rows[-1]))
    grid = trajectory.at(*with_pulse_sides(times, pulse_times))
    piece = np.searchsorted(pulse_times, grid.t, side="left") + (grid.side > 0)
    y = grid.y
    found = []
    for event in events:
        g = np.array([value_of(event, t, row) for t, row in zip(grid.t, y, strict=True)])
        if not np.all(np.isfinite(g)):
            raise UsageError(f"event {name_of(event)} is not finite at t = {grid.t[~np.isfinite(g)][0]:g} s")
        direction = float(getattr(event, "direction", 0) or 0)
        same = piece[1:] == piece[:-1]
        up = (g[:-1] < 0) & (g[1:] >= 0)
        down = (g[:-1] > 0) & (g[1:] <= 0)
        mask = same & (up if direction > 0 else down if direction < 0 else up | down)
        roots = [_root(event, trajectory, grid.t, grid.side, g, i) for i in np.flatnonzero(mask)]
        found.append((event, roots))
    stop = None
    for event, roots in found:
        count = _terminal_count(event)
        if count and len(roots) >= count and (stop is None or roots[count - 1][0] < stop["t"]):
            stop = {"event": name_of(event), "t": roots[count - 1][0], "side": roots[count - 1][1]}
    records = []
    for event, roots in found:
        kept = [r for r in roots if stop is None or r[0] <= stop["t"]]
        states = (trajectory.at([r[0] for r in kept], [r[1] for r in kept]).y if kept
                  else np.zeros((0, trajectory.layout.size)))  # fmt: skip
        records.append({"name": name_of(event), "direction": float(getattr(event, "direction", 0) or 0),
                        "terminal": _terminal_count(event), "t": [r[0] for r in kept],
                        "side": [r[1] for r in kept], "y": states})  # fmt: skip
    return records, stop


def _root(event: Callable, trajectory, t: NDArray, side: NDArray, g: NDArray, i: int) -> tuple[float, int]:
    """The root of ``event`` between grid rows i and i + 1 (one inter-pulse interval; ``g`` its values
    on the grid), and the side it is on (-1 if it is the interval's end at a pulse, +1 its start,
    else 0)."""
    a, b, side_a, side_b = t[i], t[i + 1], side[i], side[i + 1]
    if g[i + 1] == 0.0:
        return float(b), int(side_b)

    def at(tau: float) -> float:
        if tau == a or tau == b:  # the grid's own values: no second evaluation
            return float(g[i] if tau == a else g[i + 1])
        return value_of(event, tau, trajectory.at(tau, 0).y[0])

    from scipy.optimize import brentq  # here: scipy.optimize is half of `import statetime`'s time

    root = brentq(at, a, b, xtol=4 * EPS, rtol=4 * EPS)
    return float(root), int(side_a if root == a else side_b if root == b else 0)


def truncated(trajectory, stop: dict):
    """``trajectory``'s rows before a terminal event's time, then the state at the event."""
    import dataclasses

    keep = trajectory.t < stop["t"]
    last = trajectory.at(stop["t"], stop["side"])
    fields = ("t", "side", "y", "derived")
    return dataclasses.replace(trajectory, **{f: np.concatenate((getattr(trajectory, f)[keep], getattr(last, f)))
                                              for f in fields})  # fmt: skip
