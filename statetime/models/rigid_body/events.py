"""The lightcraft's events (:mod:`statetime.results.events` locates them on any run's continuous
solution): functions g(t, y) of the rigid body's state y = (x, v, C, w) (:mod:`.state`), and the named ones
its runs take by name (``events=["apogee"]``: :attr:`statetime.models.rigid_body.model.RigidBody.events`)."""

from __future__ import annotations

from collections.abc import Callable

from statetime.models.rigid_body.state import Y_V, Y_X, C


def apogee(t: float, y) -> float:
    """The vertical velocity v1 falling through zero: the top of a climb."""
    return y[Y_V.start]


apogee.direction = -1


def touchdown(t: float, y) -> float:
    """The height x1 falling through zero: the craft back on the ground; ends the flight."""
    return y[Y_X.start]


touchdown.direction, touchdown.terminal = -1, True


def height_crossing(height: float, direction: int = 0, terminal: bool | int = False) -> Callable:
    """An event at the height x1 = ``height`` (m)."""

    def crossing(t: float, y) -> float:
        return y[Y_X.start] - height

    crossing.__name__ = f"height_{height:g}m"
    crossing.direction, crossing.terminal = direction, terminal
    return crossing


def tilt_threshold(c11: float, terminal: bool | int = False) -> Callable:
    """An event when the tilt's cosine C11 = n1 . d1 falls through ``c11`` (the symmetry axis
    tilting past arccos(c11) from the vertical)."""

    def tilt(t: float, y) -> float:
        return y[C.start] - c11

    tilt.__name__ = f"tilt_c11_{c11:g}"
    tilt.direction, tilt.terminal = -1, terminal
    return tilt


NAMED = {"apogee": apogee, "touchdown": touchdown}
