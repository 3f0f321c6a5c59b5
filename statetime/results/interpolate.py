"""Rows of a run at any time from its samples alone: the "interpolated samples" kind of
:mod:`statetime.results.continuous`, and the normalisation of the rows every kind is asked for."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime.errors import UsageError

T = 0  # the time column of trajectory.csv's table (t, side, the model's state, its derived columns)


def evaluation_rows(t, side, pulse_times: NDArray, duration: float) -> tuple[NDArray, NDArray]:
    """``t`` (a time or an array, s) and ``side`` (one for all, or one per time) as rows (n,), (n,):
    finite times inside [0, duration]; at a pulse time side -1 or +1 (0 read as +1, the state the
    next interval starts from), elsewhere 0. Raises UsageError for anything else."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise UsageError(f"times must be a number or a 1-D array, got shape {t.shape}")
    if not np.all(np.isfinite(t)) or (len(t) and (t.min() < 0 or t.max() > duration * (1 + 1e-12))):
        raise UsageError(f"times must be finite and inside the flight, [0, {duration:g}] s")
    side = np.broadcast_to(np.asarray(side, dtype=int), t.shape).copy()
    if np.any(np.abs(side) > 1):
        raise UsageError("side must be -1 (before a pulse), +1 (after it) or 0")
    at_pulse = np.isin(t, pulse_times)
    side[~at_pulse] = 0
    side[at_pulse & (side == 0)] = 1
    return t, side


def sampled_table(t_rows: NDArray, side_rows: NDArray, table: NDArray, t: NDArray, side: NDArray,
                  hermite: tuple[tuple[slice, slice], ...] = ()) -> NDArray:  # fmt: skip
    """The table's columns (n, m) at rows (t, side), from the sampled rows (t_rows, side_rows,
    table) by cubic interpolation between pulses (a pulse: the times of rows of side +-1): each
    ``hermite`` pair (the columns of a value, the columns of its derivative: the rigid body's x and v)
    a Hermite cubic, the other columns not-a-knot cubic splines; every interval needs two samples.
    ``t``, ``side`` come from :func:`evaluation_rows`."""
    from scipy.interpolate import CubicHermiteSpline, make_interp_spline

    pulse_times = np.unique(t_rows[side_rows != 0])
    bounds = np.concatenate(([t_rows[0]], pulse_times, [t_rows[-1]]))
    piece_of_row = np.searchsorted(pulse_times, t_rows, side="left") + (side_rows > 0)
    piece_of_t = np.searchsorted(pulse_times, t, side="left") + (side > 0)
    out = np.empty((len(t), table.shape[1]))
    for piece in np.unique(piece_of_t):  # one interpolant per inter-pulse interval: a loop over pulses
        rows, wanted = piece_of_row == piece, piece_of_t == piece
        times, values = t_rows[rows], table[rows]
        if len(times) < 2:
            raise UsageError(f"the interval [{bounds[piece]:g}, {bounds[piece + 1]:g}] s has fewer than two samples "
                             "to interpolate between")  # fmt: skip
        out[wanted] = make_interp_spline(times, values, k=min(3, len(times) - 1))(t[wanted])
        for value, derivative in hermite:
            out[wanted, value] = CubicHermiteSpline(times, values[:, value], values[:, derivative])(t[wanted])
    out[:, T], out[:, 1] = t, side
    return out
