"""Parameter sweeps from Python: every combination of some scenario keys, solved by some solvers,
as one DataFrame of results and errors (:func:`sweep`, exported as ``statetime.sweep``).

The points run on the suite's executors: in this process (``jobs=1``), on local worker processes
(``statetime.running.workers``: a killed worker costs its own point only) or on the ranks of an MPI
launch (``executor="mpi"``). Each point's solvers run in one worker, so its errors are measured there
and no trajectory crosses a process boundary.
"""

from __future__ import annotations

import contextlib
import itertools
import os
from collections.abc import Sequence

import numpy as np
import pandas as pd

from statetime.errors import UsageError
from statetime.reports.compare.metrics import HEADLINE_QUANTITIES, QUANTITIES, error_statistics
from statetime.running.parallel import require_executor, task_pool, worker_count
from statetime.running.workers import WorkerLost, imap_unordered
from statetime.scenario.load import Scenario, load_scenario, scenario_from_dict, with_settings
from statetime.solvers import gate_pair, requested_solvers, run_solver

# the columns of every row after the swept keys, in order
COLUMNS = ("solver", "status", "success", "message", "wall_time_s", "final_time", "final_height",
           *(f"{q}_error" for q in HEADLINE_QUANTITIES))  # fmt: skip


def sweep(scenario: Scenario | str | os.PathLike, grid: dict[str, Sequence], *, solvers: Sequence[str] | None = None,
          jobs: int = 1, executor: str = "processes", options: dict | None = None) -> pd.DataFrame:  # fmt: skip
    """Solve ``scenario`` at every combination of ``grid``'s values with each of ``solvers``.

    Parameters
    ----------
    scenario : Scenario, or a scenario file's path or a bundled scenario's name.
    grid : scenario key (``"section.key"`` as ``--set`` takes it, or a top-level key such as
        ``"duration"``) -> its values; the points are the Cartesian product, in the keys' order.
    solvers : solver names; default the gated solver and its gate reference (state-time and SciPy).
    jobs : worker processes (1: in this process); executor : "processes" or "mpi" (a launch under
        ``mpiexec -n N python -m mpi4py.futures``: the other ranks solve).
    options : keyword options for every solve: the template's (``t_eval``, ``events``,
        ``dense_output``), or an option every listed solver takes.

    Returns
    -------
    DataFrame : one row per point and solver, in point order: the swept keys' values, then
        ``COLUMNS``: status, ``success``, the message's first line, wall time (s), final time (s)
        and height (m), and, where the gate reference is among ``solvers`` and both converged, the
        headline errors against it (max abs over the rows: height m, velocity m/s, angular rate
        rad/s; NaN for the reference itself). ``frame.attrs["units"]`` names each column's unit.

    Every point is validated before any solve: a bad key or value is a ScenarioError naming it.
    """
    if isinstance(scenario, (str, os.PathLike)):
        scenario = load_scenario(scenario)
    if not isinstance(scenario, Scenario):
        raise TypeError(f"sweep takes a Scenario, a file's path or a bundled name, got {type(scenario).__name__}")
    if not isinstance(grid, dict) or not grid:
        raise UsageError("sweep: grid must be a non-empty dict of scenario key -> values")
    solvers = tuple(solvers) if solvers is not None else gate_pair()
    requested_solvers(solvers, "sweep: solvers")
    values, count = {}, 1
    for key, items in grid.items():
        items = [items] if _one_value(items) else items
        try:
            size = len(items)
        except TypeError:  # an iterator: at most one more than the cap is read
            items = list(itertools.islice(items, MAX_POINTS + 1))
            size = len(items)
        if not size:
            raise UsageError(f"sweep: {key} has no values")
        count *= size
        if count > MAX_POINTS:
            raise UsageError(f"sweep: the grid has {_points(grid)} points; at most {MAX_POINTS:,} are solved "
                             "in one sweep (split it, or sample the values)")  # fmt: skip
        # NumPy's scalars (np.arange, np.linspace) read as the Python numbers they hold
        values[key] = [item.item() if isinstance(item, np.generic) else item for item in items]
    points = [dict(zip(values, combination, strict=True)) for combination in itertools.product(*values.values())]
    for point in points:  # every point is a valid scenario before anything runs
        with_settings(scenario, point, origin="a sweep's value")
    require_executor(executor)
    tasks = [(scenario.to_document(), scenario.source, point, solvers, dict(options or {})) for point in points]
    results = _run(tasks, jobs, executor)
    rows = []
    for point, task, result in zip(points, tasks, results, strict=True):
        if isinstance(result, WorkerLost):  # a point whose worker died: each of its runs failed
            result = [_row(point, s, "failed", result.reason) for s in task[3]]
        rows += result
    frame = pd.DataFrame(rows, columns=[*values, *COLUMNS])
    frame.attrs["units"] = {"wall_time_s": "s", "final_time": "s", "final_height": "m",
                            **{f"{q}_error": QUANTITIES[q].unit for q in HEADLINE_QUANTITIES}}  # fmt: skip
    return frame


MAX_POINTS = 10_000  # points of one sweep (each is validated before the first solve, then solved)


def _one_value(items) -> bool:
    """Whether a grid entry is one value rather than a collection (read without converting it: a
    range of 10^12 values must not become an array)."""
    if isinstance(items, np.ndarray):
        return items.ndim == 0
    return isinstance(items, (str, bytes, dict)) or not hasattr(items, "__iter__")


def _points(grid: dict) -> str:
    """The grid's point count as text, without building it (an iterator's values counted as read)."""
    count = 1
    for items in grid.values():
        try:
            count *= 1 if _one_value(items) else len(items)
        except TypeError:
            return f"more than {MAX_POINTS:,}"
    return f"{count:,}"


def _run(tasks: list, jobs: int, executor: str) -> list:
    if executor == "mpi":
        pool, _ = task_pool(worker_count(jobs, len(tasks)), executor)
        with pool:
            return list(pool.map(solve_point, tasks))
    if jobs <= 1:
        return [solve_point(task) for task in tasks]
    results: list = [None] * len(tasks)
    os.environ.setdefault("STATETIME_THREADS", "1")  # processes share the cores, as the suite's
    with contextlib.closing(imap_unordered(solve_point, tasks, worker_count(jobs, len(tasks)))) as finished:
        for index, result in finished:
            results[index] = result
    return results


def solve_point(task) -> list[dict]:
    """Worker: one point's solves and errors, as rows."""
    document, source, point, solvers, options = task
    scenario = with_settings(scenario_from_dict(document, source=source), point, origin="a sweep's value")
    runs = {name: run_solver(name, scenario, **options) for name in solvers}
    reference = runs.get(gate_pair()[1])
    rows = []
    for name, run in runs.items():
        row = _row(point, name, run.status, run.message, run.info.get("wall_time_s", np.nan))
        if run.ok:
            row.update(final_time=float(run.t[-1]), final_height=float(run.x[-1, 0]))
            if reference is not None and reference.ok and run is not reference:
                stats = error_statistics(run, reference, HEADLINE_QUANTITIES)
                row.update({f"{q}_error": stats[q]["max_abs"] for q in HEADLINE_QUANTITIES})
        rows.append(row)
    return rows


def _row(point: dict, solver: str, status: str, message: str, wall: float = np.nan) -> dict:
    row = {**point, **dict.fromkeys(COLUMNS, np.nan)}
    row.update(solver=solver, status=status, success=status == "converged",
               message=(message.splitlines() or [""])[0], wall_time_s=wall)  # fmt: skip
    return row
