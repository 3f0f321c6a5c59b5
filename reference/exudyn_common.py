"""What the Exudyn references share: the simulation settings of an integrator, the step count of a
segment, and the signals deferred while Exudyn integrates (:mod:`.exudyn_ref`, the rigid body;
:mod:`.exudyn_gyrostat`, the dual-spin spacecraft)."""

from __future__ import annotations

import contextlib
import math
import signal
import threading

from statetime.errors import BudgetError

ADAPTIVE = ("DOPRI5", "ODE23")
ATOL_PER_RTOL = 1e-2  # atol = rtol * 1e-2 for the adaptive integrators (never atol == rtol)
MIN_ADAPTIVE_STEP = 1e-12  # s: an adaptive step below this is a failure, not progress
# a segment of n steps in floating point is n steps, not n + 1: (t1 - t0) / h is rounded down by this
STEP_COUNT_ROUNDING = 1e-12


def simulation_settings(exu, integrator: str, rtol: float):
    """Quiet, file-less settings for ``integrator`` (step control for the adaptive ones)."""
    ss = exu.SimulationSettings()
    ss.timeIntegration.verboseMode = 0
    ss.solution.file.write = False
    ss.show.computationTime = False
    ss.show.statistics = False
    ss.timeIntegration.solverType = getattr(exu.DynamicSolverType, integrator)
    if integrator in ADAPTIVE:
        ss.timeIntegration.automaticStepSize = True
        ss.timeIntegration.relativeTolerance = rtol
        ss.timeIntegration.absoluteTolerance = rtol * ATOL_PER_RTOL
        ss.timeIntegration.minimumStepSize = MIN_ADAPTIVE_STEP
    return ss


def solve_segment(system, t0: float, t1: float) -> bool | None:
    """Integrate ``system`` (an Exudyn reference's: its ``exu``, ``mbs``, ``settings``, ``solver_type``,
    ``step``, and the ``interrupt`` and ``stopped`` its pre-step function sets) over [t0, t1] from its
    initial configuration, which it updates. Returns None when a signal stopped it (deferred_signals
    raises it on the way out), else SolveDynamic's success; BudgetError when the budget was spent."""
    ti = system.settings.timeIntegration
    ti.startTime, ti.endTime = t0, t1
    ti.numberOfSteps = max(1, math.ceil((t1 - t0) / system.step * (1 - STEP_COUNT_ROUNDING)))
    if ti.automaticStepSize:
        ti.initialStepSize = min(system.step, t1 - t0)
    ok = system.exu.SolveDynamic(system.mbs, system.settings, solverType=system.solver_type,
                                 updateInitialValues=True)  # fmt: skip
    if system.interrupt is not None:
        return None
    if system.stopped:
        raise BudgetError(system.stopped)
    return bool(ok)


@contextlib.contextmanager
def deferred_signals(model):
    """While Exudyn integrates, SIGINT and SIGTERM only note themselves on ``model`` (an Exudyn system
    with an ``interrupt`` attribute: its pre-step function then stops SolveDynamic and its load
    functions return zeros); on the way out the signal is handled as it would have been:
    KeyboardInterrupt for Ctrl-C, the CLI's exception for SIGTERM."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def note(signum, frame):
        model.interrupt = model.interrupt or signum

    previous = {sig: signal.signal(sig, note) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if model.interrupt is not None:
        handler = previous[model.interrupt]
        if callable(handler):
            handler(model.interrupt, None)
        raise KeyboardInterrupt
