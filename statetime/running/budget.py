"""Bounded work: every solver's step and wall-time budget (``[limits]``), and the progress
line of a long run.

A solver calls :meth:`Budget.spend` once per unit of work it takes (an integrator step, a
Newton iteration, a marched window): past ``limits.max_steps`` steps or ``limits.wall_time``
seconds it raises :class:`~statetime.errors.BudgetError`, which the solver template turns
into a failed run that says which limit was spent and where. A solver that cannot raise
from a callback (Exudyn's pre-step function) asks :meth:`Budget.spent` instead and stops.
With a ``progress`` stream, a line that says where the run is goes to it every
PROGRESS_PERIOD seconds.

Two things make the budget hold whatever a solver does:

- compilation never counts: the seconds numba spends compiling or loading kernels (its
  ``numba:compile`` events, wherever a first solve triggers them) are taken out of the
  budget's clock and of the run's ``wall_time_s`` (they go to ``compile_s``);
- :func:`watchdog` stops a solver that never comes back to its own budget check (a plugin
  that loops, an integrator step that never ends on a NaN) from outside its loop: a timer
  raises BudgetError in the solving thread shortly after the wall time is spent.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from typing import TextIO

from numba.core import event

from statetime.errors import BudgetError

PROGRESS_PERIOD = 10.0  # s between progress lines of one run
WATCHDOG_GRACE = 1.0  # s past the wall time before the watchdog stops a solver from outside


class _CompileClock(event.Listener):
    """Seconds spent inside numba's compile events (the union over threads: nested and concurrent
    compilations count once)."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.depth = 0
        self.total = 0.0
        self.since = 0.0

    def on_start(self, _event) -> None:
        with self.lock:
            if self.depth == 0:
                self.since = time.perf_counter()
            self.depth += 1

    def on_end(self, _event) -> None:
        with self.lock:
            self.depth -= 1
            if self.depth == 0:
                self.total += time.perf_counter() - self.since

    def seconds(self) -> float:
        with self.lock:
            running = time.perf_counter() - self.since if self.depth else 0.0
            return self.total + running


COMPILING = _CompileClock()
event.register("numba:compile", COMPILING)


@contextlib.contextmanager
def compiling():
    """A span of compilation outside numba's events (a JAX solver's jit), counted with them: not part
    of a run's budget or ``wall_time_s``, but its ``compile_s``."""
    COMPILING.on_start(None)
    try:
        yield
    finally:
        COMPILING.on_end(None)


def compile_seconds() -> float:
    """Seconds this process has spent compiling (or loading) numba kernels so far."""
    return COMPILING.seconds()


class Budget:
    """Step and wall-time budget of one solver run.

    Parameters
    ----------
    limits : statetime.scenario.model.Limits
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
        self._compiled_before = compile_seconds()
        self._reported = self.started

    def restart(self) -> None:
        """Start the wall-time budget (and the progress lines) now."""
        self.started = self._reported = time.perf_counter()
        self._compiled_before = compile_seconds()

    def elapsed(self) -> float:
        """Seconds of the run so far, less the time spent compiling kernels."""
        return time.perf_counter() - self.started - (compile_seconds() - self._compiled_before)

    def spent(self, t: float | None = None, where: str = "") -> str | None:
        """The message of a spent budget, or None (and a progress line when one is due).
        Called once per step: the common path is two comparisons."""
        now = time.perf_counter()
        if self.steps > self.max_steps:
            return (f"{self.solver} spent its step budget (limits.max_steps = {self.max_steps}; "
                    f"{self._place(t, where)}); raise [limits] max_steps, or coarsen the steps/mesh, or shorten "
                    "the flight")  # fmt: skip
        if now - self.started > self.wall_time and self.elapsed() > self.wall_time:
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


@contextlib.contextmanager
def watchdog(budget: Budget):
    """Enforce ``budget``'s wall time from outside the solver: WATCHDOG_GRACE seconds after it is
    spent (compilation not counted), a SIGALRM timer raises BudgetError in this thread, wherever
    the solver is (a loop of its own, a sleep, an integrator step that never ends). Only the main
    thread can take a signal: elsewhere the budget is the solver's own checks. Nested watchdogs
    (a solve inside a solve) restore the outer one."""
    limit = budget.wall_time
    if threading.current_thread() is not threading.main_thread() or not limit < float("inf"):
        yield
        return

    def fire(_signum, _frame):
        remaining = limit - budget.elapsed()
        if remaining > 0:  # compilation moved the deadline on
            signal.setitimer(signal.ITIMER_REAL, remaining + WATCHDOG_GRACE)
            return
        raise BudgetError(f"{budget.solver} spent its wall-time budget (limits.wall_time = {limit:g} s) and did not "
                          "come back to its own checks: stopped from outside the solver; raise [limits] wall_time, "
                          "or shorten the flight")  # fmt: skip

    previous = signal.signal(signal.SIGALRM, fire)
    outer = signal.setitimer(signal.ITIMER_REAL, limit + WATCHDOG_GRACE)
    armed = time.monotonic()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        if outer[0] > 0:  # the outer watchdog's timer goes on, less the time spent here
            signal.setitimer(signal.ITIMER_REAL, max(outer[0] - (time.monotonic() - armed), 1e-3))


def unlimited(solver: str = "solver", duration: float = 0.0) -> Budget:
    """A budget that never runs out (for internal solves that are bounded otherwise)."""

    class _Limits:
        max_steps = float("inf")
        wall_time = float("inf")

    return Budget(_Limits, solver, duration)
