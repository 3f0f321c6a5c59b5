"""The suite runner: every selected scenario with every solver, then comparisons,
gates and report pages. ``statetime suite`` and ``statetime report``."""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from tqdm import tqdm

from reports.metrics import gate_counts
from reports.report import build_index, build_scenario_report, load_saved_scenario, save_scenario
from reports.solvers import SOLVER_ORDER, SOLVERS
from statetime.errors import RunDataError, ScenarioError
from statetime.scenario import load_scenario, scenario_from_dict

DEFAULT_PATHS = (Path("scenarios"),)


def discover(paths) -> list:
    """Load every scenario file under ``paths`` (files or folders, sorted); names must be unique."""
    files = []
    for path in paths or DEFAULT_PATHS:
        path = Path(path)
        if path.is_dir():
            files += sorted(path.glob("*.toml"))
        elif path.exists():
            files.append(path)
        else:
            raise ScenarioError(str(path), "", "no such scenario file or folder")
    scenarios, seen = [], {}
    for file in files:
        sc = load_scenario(file)
        if sc.name in seen:
            raise ScenarioError(str(file), "name", f"{sc.name!r} is also the name of {seen[sc.name]}")
        seen[sc.name] = file
        scenarios.append(sc)
    return scenarios


def _solve_task(content: dict, source: str, solver: str, directory: str):
    """Worker: rebuild the scenario, solve, write the run files. Returns a small summary."""
    from reports.solvers import run_solver

    scenario = scenario_from_dict(content, source=source)
    start = time.perf_counter()
    try:
        trajectory = run_solver(solver, scenario)
    except Exception as exc:  # a crash inside a solver is a failed run, never a silent pass
        from statetime.trajectory import Trajectory

        trajectory = Trajectory.failed(solver, f"{type(exc).__name__}: {exc}")
    trajectory.write(Path(directory) / solver, scenario)
    return scenario.name, solver, trajectory.status, time.perf_counter() - start, trajectory.message


def run_suite(paths, *, tag=None, solvers=None, out=Path("out/suite"), jobs=1) -> int:
    """Run, compare, report. Returns 0 (all converged, all gates pass), 1 or 2."""
    scenarios = discover(paths)
    if tag:
        scenarios = [s for s in scenarios if tag in s.tags]
    if not scenarios:
        print(f"statetime: error: no scenarios selected (tag {tag!r})", file=sys.stderr)
        return 2
    solvers = [s for s in SOLVER_ORDER if s in (solvers or SOLVER_ORDER) and s in SOLVERS]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tasks = []
    for sc in scenarios:
        directory = out / sc.name
        for stale in directory.glob("*/run.json"):
            stale.unlink()  # a solver not run this time must not leave an old result behind
        save_scenario(sc, directory)
        tasks += [(sc.to_document(), sc.source, solver, str(directory)) for solver in solvers]
    start = time.perf_counter()
    results = _run_tasks(tasks, jobs)
    wall = time.perf_counter() - start
    summaries = [build_scenario_report(out / sc.name) for sc in scenarios]
    build_index(out, summaries, wall)
    return _report_outcome(summaries, results, out, wall)


def _run_tasks(tasks, jobs: int) -> list:
    results = []
    bar = tqdm(total=len(tasks), desc="suite", unit="run", file=sys.stderr, dynamic_ncols=True)
    if jobs <= 1:
        for task in tasks:
            bar.set_postfix_str(f"{task[0]['name']} / {task[2]}")
            results.append(_solve_task(*task))
            bar.update()
    else:  # processes share the cores: one assembly thread each unless the user says otherwise
        os.environ.setdefault("STATETIME_THREADS", "1")
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(_solve_task, *task): task for task in tasks}
            for future in as_completed(futures):
                name, solver, status, seconds, _ = result = future.result()
                bar.set_postfix_str(f"done {name} / {solver} ({status}, {seconds:.1f} s)")
                results.append(result)
                bar.update()
    bar.close()
    return results


def _report_outcome(summaries, results, out: Path, wall: float | None) -> int:
    failed_runs = [(n, s, m) for n, s, status, _, m in results if status != "converged"]
    failed_gates = []
    for s in summaries:
        for g in s["gates"].itertuples():
            if g.status == "fail":
                failed_gates.append((s["scenario"].name, g.gate, g.value, g.limit))
    for s in summaries:
        gates = s["gates"]
        passed, _, not_run = gate_counts(gates)
        runs = ", ".join(f"{k} {'ok' if r.ok else 'FAILED'}" for k, r in s["runs"].items())
        extra = f" ({not_run} not run)" if not_run else ""
        print(f"  {s['scenario'].name:24s} {runs:48s} gates {passed}/{len(gates)}{extra}")
    for name, solver, message in failed_runs:
        print(f"FAILED RUN  {name} / {solver}: {message}")
    for name, gate, value, limit in failed_gates:
        print(f"FAILED GATE {name}: {gate} = {value:.4g} > {limit:.4g}")
    timing = f" in {wall:.1f} s" if wall is not None else ""
    print(f"suite{timing}: {len(summaries)} scenarios, {len(failed_runs)} failed runs, "
          f"{len(failed_gates)} failed gates; report {out / 'index.html'}")  # fmt: skip
    return 1 if failed_runs or failed_gates else 0


def rebuild_reports(directory) -> int:
    """``statetime report DIR``: rebuild every page from saved runs, solving nothing."""
    directory = Path(directory)
    folders = sorted(p.parent for p in directory.glob("*/scenario.json"))
    if not folders:
        raise RunDataError(f"{directory}: no saved scenario runs (expected NAME/scenario.json)")
    summaries = [build_scenario_report(folder) for folder in folders]
    results = [(s["scenario"].name, k, r.status, 0.0, r.message) for s in summaries for k, r in s["runs"].items()]
    build_index(directory, summaries)
    for s in summaries:
        load_saved_scenario(s["directory"])  # the saved scenario must still validate
    return _report_outcome(summaries, results, directory, None)
