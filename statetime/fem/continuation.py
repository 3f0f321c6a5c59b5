"""Continuation over the aerodynamic scale c = 0 .. 1, with steps that adapt (the paper's
continuation, and what happens when a stage contracts poorly or diverges)."""

from __future__ import annotations

from numpy.typing import NDArray

from statetime.errors import ConvergenceError
from statetime.fem.newton import StageRecord

# Adaptive continuation: a stage still above newton_tol after this many iterations, whose last
# step contracted the residual by less than ADAPT_RATIO, is abandoned for a halved step. The
# paper's claim is 2-3 iterations per stage, never more than 5.
ADAPT_AFTER = 4
MAX_HALVINGS = 4  # per continuation step: the scale step shrinks at most 16-fold
MAX_STAGES = 24  # continuation stages in all, halvings included: past it, continuation has stalled
STALL_FLOOR_FACTOR = 100.0  # a failed stage within this factor of the round-off floor stalled on round-off


def continuation(st, u: NDArray, run_stage, info: dict, tol: float | None = None, *, polish: bool = True,
                 aerodynamic: bool = True) -> tuple[NDArray, list[StageRecord]]:  # fmt: skip
    """The continuation over the aerodynamic scale from ``u`` (see :func:`solve_nodal`):
    ``run_stage(u, scale, record, polish, adapt_after) -> trial`` runs Newton at one scale
    (on the whole flight, or on this rank's time slab) to ``tol`` (default newton_tol; the
    messages name it), the last stage polished unless ``polish`` is False. Returns the solution
    and the stage records; ``info`` receives the stages as they end and ``continuation_used``.
    ``aerodynamic``: whether the flight has aerodynamics for the stages to scale (the advice of a
    failed stage offers more stages only then)."""
    tol = st.newton_tol if tol is None else tol
    records: list[StageRecord] = []
    targets = [float(c) for c in st.continuation]
    done, halvings = None, 0  # the last converged scale
    while targets:
        scale = targets[0]
        if len(records) >= MAX_STAGES:
            raise ConvergenceError(
                f"continuation stalled: {len(records)} stages (the limit) reached aero scale {done:g} of 1. The "
                "flight may leave the aerodynamic model's range (the references say so: run them) or need more "
                "elements per interval or a finer continuation."
            )
        record = StageRecord(scale=scale)
        records.append(record)
        adapt_after = ADAPT_AFTER if done is not None and halvings < MAX_HALVINGS else None
        try:
            trial = run_stage(u, scale, record, polish and len(targets) == 1, adapt_after)
        finally:  # a stopped run keeps its history too
            info["stages"] = [r.as_dict() for r in records]
        if record.converged:
            u, done, halvings = trial, scale, 0
            targets.pop(0)
            continue
        if record.abandoned:
            halvings += 1
            targets.insert(0, 0.5 * (done + scale))  # halve the step; restart from the converged stage
            continue
        floor = info.get("residual_floor")
        if floor is not None and record.residuals[-1] <= STALL_FLOOR_FACTOR * floor:  # stalled at round-off
            advice = (f"The residual stalled near its round-off floor ({floor:.2g} for this mesh): fewer, longer "
                      "elements or a larger newton_tol; more elements would raise the floor.")  # fmt: skip
        else:
            stages = "more continuation stages, " if aerodynamic else ""
            advice = f"Try {stages}more elements per interval, or a larger max_newton."
        raise ConvergenceError(
            f"Newton did not converge at continuation stage {len(records)} (aero scale {scale:g}): scaled "
            f"residual {record.residuals[-1]:.3g} > tolerance {tol:g} after {record.iterations} iterations. " + advice
        )
    info["continuation_used"] = [r.scale for r in records if r.converged]
    return u, records
