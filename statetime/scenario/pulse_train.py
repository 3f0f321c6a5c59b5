"""Reading the ``[pulses]`` table of a scenario: a regular train, an explicit list or a
CSV table (contract.md). The jumps a pulse causes are in :mod:`statetime.models.rigid_body.pulses`."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

from statetime.errors import ScenarioError
from statetime.scenario.model import Pulses
from statetime.scenario.parse import read_number_table

if TYPE_CHECKING:
    from statetime.scenario.parse import Table

TABLE_COLUMNS = ("t", "G1", "G2", "G3", "H1", "H2", "H3")
# A regular train counts its pulses this many periods below the quotient (duration - start)
# * rate, so that a pulse that would fall on the final time (0.02 + 12 / 25 = 0.5 s) is not
# counted; the check after it catches the case where rounding goes the other way.
TRAIN_ROUNDING = 1e-9
# At most this many pulses: one pulse interval holds at least one element of 15 k unknowns, and
# the 15 s headline flight has 375; 10^6 pulses is a 10-hour flight at 25 Hz.
MAX_PULSES = 1_000_000
# Pulses (and the first and last one from 0 and the duration) at least this fraction of the
# duration apart: element times are sums of the breakpoints, exact to about 1e-16 of the
# duration, so an interval of 1e-9 of the duration still carries its elements' lengths to 1e-7.
MIN_PULSE_SPACING = 1e-9


def parse_pulses(t: Table, duration: float, base_dir: Path) -> Pulses:
    """Read ``[pulses]`` given as a regular train, an explicit list or a CSV table."""
    forms = [name for name in ("start", "times", "table") if t.has(name)]
    if not t.data:
        return Pulses()
    if len(forms) != 1:
        t.fail(forms[1] if len(forms) > 1 else "start", "give exactly one of start (with rate), times or table")
    form = forms[0]
    if form == "table":
        times, linear, angular = _read_table(t, base_dir)
    else:
        if form == "start":
            times = _regular_train(t, duration)
        else:
            times = t.number_list("times")
            if not times:
                t.fail("times", "must list at least one pulse time")
        linear = _per_pulse(t, "linear_impulse", len(times))
        angular = _per_pulse(t, "angular_impulse", len(times))
    t.finish()
    key = "table" if form == "table" else ("times" if form == "times" else "start")
    for i, th in enumerate(times):
        if not 0.0 < th < duration:
            where = f"{key}[{i}]" if form != "start" else key
            t.fail(where, f"pulse at t = {th} s is not inside (0, duration = {duration})")
    if len(times) > MAX_PULSES:
        t.fail(key, f"lists {len(times)} pulses; at most {MAX_PULSES}")
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            t.fail(f"{key}[{i}]", "pulse times must be strictly increasing")
    gap = MIN_PULSE_SPACING * duration
    marks = [0.0, *times, duration]
    for i in range(1, len(marks)):
        if marks[i] - marks[i - 1] < gap:
            where = f"{key}[{min(i, len(times)) - 1}]" if form != "start" else key
            t.fail(where, f"pulses (and the ends of the flight) must be at least {MIN_PULSE_SPACING:g} x duration "
                          f"= {gap:.3g} s apart; {marks[i] - marks[i - 1]:.3g} s at t = {marks[i]:.9g} s")  # fmt: skip
    return Pulses(
        times=tuple(float(v) for v in times),
        linear_impulse=tuple(tuple(float(c) for c in g) for g in linear),
        angular_impulse=tuple(tuple(float(c) for c in h) for h in angular),
    )


def _regular_train(t: Table, duration: float) -> list[float]:
    start = t.number("start", positive=True)
    rate = t.number("rate", required=True, positive=True)
    if start >= duration:
        t.fail("start", f"must be < duration = {duration}")
    quotient = (duration - start) * rate
    if not quotient <= MAX_PULSES:  # also inf: 1e308 s at 25 Hz
        t.fail(
            "rate", f"{rate:g} Hz from {start:g} s to {duration:g} s gives {quotient:.3g} pulses; at most {MAX_PULSES}"
        )
    available = int(math.floor(quotient - TRAIN_ROUNDING)) + 1
    if (start + (available - 1) / rate) >= duration:
        available -= 1
    count = t.integer("count", default=available, minimum=1, maximum=MAX_PULSES)
    if count > available:
        t.fail("count", f"{count} pulses at {rate} Hz from {start} s do not fit before duration = {duration}")
    return [start + i / rate for i in range(count)]


def _per_pulse(t: Table, name: str, count: int) -> list[list[float]]:
    value = t.raw(name, [0.0, 0.0, 0.0])
    if isinstance(value, list) and value and all(isinstance(v, list) for v in value):
        if len(value) != count:
            t.fail(name, f"has {len(value)} triples for {count} pulses")
        out = []
        for i, row in enumerate(value):
            key = f"{t.key(name)}[{i}]"
            if len(row) != 3:
                raise ScenarioError(t.source, key, "must have 3 entries")
            out.append([t._check_number(f"{key}[{j}]", v, False, False) for j, v in enumerate(row)])
        return out
    triple = t.vector(name, 3, [0.0, 0.0, 0.0])
    return [triple] * count


def _read_table(t: Table, base_dir: Path) -> tuple[list[float], list[list[float]], list[list[float]]]:
    rows = read_number_table(t, "table", base_dir / t.string("table"), TABLE_COLUMNS, MAX_PULSES, "pulse table")
    if not rows:
        t.fail("table", f"{base_dir / t.string('table')}: no pulses")
    return [r[0] for r in rows], [list(r[1:4]) for r in rows], [list(r[4:7]) for r in rows]
