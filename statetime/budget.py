"""Bounded work: every solver's step and wall-time budget (``[limits]``), and the progress
line of a long run.

A solver calls :meth:`Budget.spend` once per unit of work it takes (an integrator step, a
Newton iteration, a marched window): past ``limits.max_steps`` steps or ``limits.wall_time``
seconds it raises :class:`~statetime.errors.BudgetError`, which the solver template turns
into a failed run that says which limit was spent and where. A solver that cannot raise
from a callback (Exudyn's pre-step function) asks :meth:`Budget.spent` instead and stops.
With a ``progress`` stream, a line that says where the run is goes to it every
PROGRESS_PERIOD seconds.
"""

from __future__ import annotations

import time
from typing import TextIO

from statetime.errors import BudgetError

PROGRESS_PERIOD = 10.0  # s between progress lines of one run


class Budget:
    """Step and wall-time budget of one solver run.

    Parameters
    ----------
    limits : statetime.scenario_model.Limits
        ``max_steps`` (count) and ``wall_time`` (s).
    solver : str
        Solver name, for messages.
    duration : float
        Final time of the flight, s (for "t = ... of ..." in messages).
    progress : text stream, optional
        Where progress lines go (None: silent).
    """

    def __init__(self, limits, solver: str, duration: float, progress: TextIO | None = None) -> None:
        self.max_steps = limits.max_steps
        self.wall_time = limits.wall_time
        self.solver = solver
        self.duration = duration
        self.progress = progress
        self.steps = 0
        self.started = time.perf_counter()
        self._reported = self.started

    def restart(self) -> None:
        """Start the wall-time budget (and the progress lines) now."""
        self.started = self._reported = time.perf_counter()

    def spent(self, t: float | None = None, where: str = "") -> str | None:
        """The message of a spent budget, or None (and a progress line when one is due).
        Called once per step: the common path is two comparisons."""
        now = time.perf_counter()
        if self.steps > self.max_steps:
            return (f"{self.solver} spent its step budget (limits.max_steps = {self.max_steps}; "
                    f"{self._place(t, where)}); raise [limits] max_steps, or coarsen the steps/mesh, or shorten "
                    "the flight")  # fmt: skip
        if now - self.started > self.wall_time:
            return (f"{self.solver} spent its wall-time budget (limits.wall_time = {self.wall_time:g} s; after "
                    f"{self.steps} steps, {self._place(t, where)}); raise [limits] wall_time, or shorten the "
                    "flight")  # fmt: skip
        if self.progress is not None and now - self._reported >= PROGRESS_PERIOD:
            self._reported = now
            print(f"statetime: {self.solver} {now - self.started:.0f} s, {self.steps} steps, {self._place(t, where)}",
                  file=self.progress, flush=True)  # fmt: skip
        return None

    def tick(self, steps: int = 1, t: float | None = None, where: str = "") -> str | None:
        """Count ``steps``; return the message of a spent budget (for callbacks that must
        not raise), else None."""
        self.steps += steps
        return self.spent(t, where)

    def spend(self, steps: int = 1, t: float | None = None, where: str = "") -> None:
        """Count ``steps`` units of work; raise BudgetError once a limit is passed."""
        self.steps += steps
        message = self.spent(t, where)
        if message:
            raise BudgetError(message)

    def _place(self, t: float | None, where: str) -> str:
        at = f"at t = {t:.6g} s of {self.duration:g} s" if t is not None else ""
        return ", ".join(p for p in (where, at) if p) or "before the final time"


def unlimited(solver: str = "solver", duration: float = 0.0) -> Budget:
    """A budget that never runs out (for internal solves that are bounded otherwise)."""

    class _Limits:
        max_steps = float("inf")
        wall_time = float("inf")

    return Budget(_Limits, solver, duration)
