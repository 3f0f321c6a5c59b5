"""The suite runner: every selected scenario with every solver, then comparisons,
gates and report pages. ``statetime suite`` and ``statetime report``.

The suite owns its output folder for the length of the run (:func:`statetime.running.outputs.claim`:
a second suite on the same folder is refused); it writes suite.json (which scenarios and
solvers it runs) before the first run, removes the run files it is about to replace, and
every run's files are atomic, so an interrupted suite leaves complete runs and missing ones,
never half-written ones. ``--resume`` keeps the saved runs that :func:`reusable` accepts.
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import BrokenExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from statetime.errors import RunDataError, ScenarioError, UsageError
from statetime.reports.compare.index_report import build_index
from statetime.reports.compare.metrics import INCOMPLETE, gate_counts, verdict
from statetime.reports.compare.records import (
    RunOutcome,
    ScenarioSummary,
    load_manifest,
    load_saved_scenario,
    save_manifest,
    save_scenario,
)
from statetime.reports.compare.scenario_report import build_scenario_report
from statetime.reports.compare.verdicts import VERDICTS_FILE, junit_xml, suite_record
from statetime.results.trajectory import Trajectory, jsonable
from statetime.running.outputs import RUN_FILES, check_output_file, claim, write_text_atomic
from statetime.running.parallel import require_executor, task_pool, worker_count
from statetime.running.runinfo import provenance
from statetime.running.workers import WorkerLost, imap_unordered
from statetime.scenario.load import bundled_scenarios, load_scenario, scenario_from_dict, scenario_path
from statetime.solvers import (
    flies,
    get_solver,
    requested_solvers,
    run_solver,
    solver_class,
    solver_code,
    solver_names,
)

DEFAULT_PATHS = (bundled_scenarios(),)  # the installed package's scenarios/ (its scale/ is not in it)


def discover(paths, settings: dict | None = None) -> list:
    """Load every scenario file under ``paths`` (files or folders, sorted), with ``settings`` (``--set``)
    applied to each file's document; names must be unique."""
    files = []
    for path in paths or DEFAULT_PATHS:
        path = scenario_path(path)
        if path.is_dir():
            files += sorted(path.glob("*.toml"))
        elif path.exists():
            files.append(path)
        else:
            raise ScenarioError(str(path), "", "no such scenario file or folder")
    scenarios, seen = [], {}
    for file in files:
        sc = load_scenario(file, settings)
        if sc.name in seen:
            raise ScenarioError(str(file), "name", f"{sc.name!r} is also the name of {seen[sc.name]}")
        seen[sc.name] = file
        scenarios.append(sc)
    return scenarios


@dataclass(frozen=True)
class SolveTask:
    """One solver run for a worker process: the scenario as a document (picklable), its
    source, the solver and the scenario's output folder."""

    content: dict
    source: str
    solver: str
    directory: str

    @property
    def label(self) -> str:
        return f"{self.content['name']} / {self.solver}"


def _solve_task(task: SolveTask) -> RunOutcome:
    """Worker: rebuild the scenario, solve, write the run files."""
    scenario = scenario_from_dict(task.content, source=task.source)
    solver, directory = task.solver, task.directory
    start = time.perf_counter()
    try:
        trajectory = run_solver(solver, scenario)
    except Exception as exc:  # a crash inside a solver is a failed run, never a silent pass
        trajectory = Trajectory.failed(solver, f"{type(exc).__name__}: {exc}")
    trajectory.write(Path(directory) / solver, scenario)
    return RunOutcome(scenario.name, solver, trajectory.status, time.perf_counter() - start, trajectory.message)


def run_suite(
    paths,
    *,
    tag=None,
    solvers=None,
    out=Path("out/suite"),
    jobs=1,
    resume=False,
    allow_incomplete: bool = False,
    settings: dict | None = None,
    executor: str = "processes",
    junit: Path | None = None,
) -> int:
    """Run, compare, report. Returns 0 (all converged, all gates pass), 1 or 2. ``settings``:
    key paths and values applied to every scenario (``--set``), validated like the files. The
    verdicts go to ``out``/verdicts.json, and as JUnit XML to ``junit`` if given."""
    require_executor(executor)
    if junit is not None:  # a JUnit file that cannot be written is bad input before any solving
        check_output_file(junit, "--junit", beside=out, suffix=".xml")
    scenarios = discover(paths, settings)
    if tag:
        scenarios = [s for s in scenarios if tag in s.tags]
    if not scenarios:
        print(f"statetime: error: no scenarios selected (tag {tag!r})", file=sys.stderr)
        return 2
    named = bool(solvers)
    solvers = list(requested_solvers(solvers) if solvers else (s for s in solver_names() if solver_class(s).in_suite))
    # a suite that names no solvers runs, on each scenario, those that fly its model; one that names them,
    # every one it names (a solver that cannot fly a scenario's model is then refused, before any work)
    plan = {sc.name: solvers if named else flown(sc, solvers) for sc in scenarios}
    for sc in scenarios:  # every run must fit before the first one starts
        for solver in plan[sc.name]:
            get_solver(solver).check_resources(sc)
    out = Path(out)
    for folder in [
        out,
        *(out / sc.name for sc in scenarios),
        *(out / sc.name / s for sc in scenarios for s in plan[sc.name]),
    ]:
        if folder.exists() and not folder.is_dir():  # before any work: a file where a run folder goes
            raise UsageError(f"{folder}: a file is in the way of this suite's folder; move it")
    kept = {(sc.name, solver) for sc in scenarios for solver in plan[sc.name]
            if resume and reusable(out / sc.name / solver, sc, solver)}  # fmt: skip

    def stale(folder: Path) -> list[Path]:  # the run files this suite replaces: never a solver it does not run
        return [folder / sc.name / solver / name for sc in scenarios for solver in plan[sc.name]
                if (sc.name, solver) not in kept for name in RUN_FILES]  # fmt: skip

    with claim(out, stale=stale):
        save_manifest(out, scenarios, solvers)
        tasks = []
        for sc in scenarios:
            save_scenario(sc, out / sc.name)
            tasks += [SolveTask(sc.to_document(), sc.source, solver, str(out / sc.name)) for solver in plan[sc.name]
                      if (sc.name, solver) not in kept]  # fmt: skip
        if kept:
            print(f"resume: kept {len(kept)} saved runs, running {len(tasks)}", file=sys.stderr)
        start = time.perf_counter()
        results = _run_tasks(tasks, jobs, executor)
        wall = time.perf_counter() - start
        summaries = [build_scenario_report(out / sc.name, plan[sc.name]) for sc in scenarios]
        build_index(out, summaries, wall)
        results += [o for s in summaries for o in s.outcomes() if (o.scenario, o.solver) in kept]
        return _report_outcome(summaries, results, out, wall, allow_incomplete, junit)


def flown(scenario, solvers) -> list[str]:
    """The solvers among ``solvers`` that fly ``scenario``'s model (a suite's runs of it, and its page's)."""
    return [name for name in solvers if flies(solver_class(name), scenario.model)]


def reusable(folder: Path, scenario, solver: str) -> bool:
    """A saved run that ``--resume`` keeps: converged, its files verified (rows, checksum),
    of the same scenario content, with the same settings, made by the same code: the content
    hash of statetime's installed source (``code_hash``: a commit string stays ``HEAD+dirty``
    across edits), the solver's own code (a plugin's distribution, version and module hash)
    and the versions of every package that shapes a result."""
    try:
        run = Trajectory.read(folder)
    except RunDataError:
        return False
    if not run.ok or run.solver != solver:
        return False
    saved = run.info.get("scenario") or {}
    instance = get_solver(solver)
    settings = jsonable(instance.settings(instance.resolve(scenario, {})))
    now = provenance()
    return (saved.get("content_hash") == scenario.content_hash and run.info.get("settings") == settings
            and run.info.get("versions") == now["versions"] and run.info.get("code_hash") == now["code_hash"]
            and run.info.get("solver_code") == jsonable(solver_code(solver)))  # fmt: skip


def _run_tasks(tasks: list[SolveTask], jobs: int, executor: str = "processes") -> list[RunOutcome]:
    bar = tqdm(total=len(tasks), desc="suite", unit="run", file=sys.stderr, dynamic_ncols=True)
    try:
        return _run_with(bar, tasks, jobs, executor)
    finally:  # the bar's line ends before any message, an error's included
        bar.close()


def _run_with(bar, tasks: list[SolveTask], jobs: int, executor: str) -> list[RunOutcome]:
    results = []
    if jobs <= 1 and executor == "processes":
        for task in tasks:
            bar.set_postfix_str(task.label)
            results.append(_solve_task(task))
            bar.update()
    elif executor == "processes":  # processes share the cores: one assembly thread each unless the user says otherwise
        os.environ.setdefault("STATETIME_THREADS", "1")
        with contextlib.closing(imap_unordered(_solve_task, tasks, worker_count(jobs, len(tasks)))) as finished:
            for index, result in finished:
                if isinstance(result, WorkerLost):
                    result = _lost(tasks[index], result.reason)
                bar.set_postfix_str(f"done {result.scenario} / {result.solver} ({result.status}, "
                                    f"{result.seconds:.1f} s)")  # fmt: skip
                results.append(result)
                bar.update()
    else:
        pool, workers = task_pool(worker_count(jobs, len(tasks)), executor)
        print(f"suite: {workers} workers over MPI", file=sys.stderr, flush=True)
        futures = {}
        try:
            with pool:
                futures = {pool.submit(_solve_task, task): task for task in tasks}
                for future in as_completed(futures):
                    try:
                        result = future.result()
                    except BrokenExecutor:  # a worker was killed (kill -9, the OOM killer): its runs failed
                        result = _lost(futures[future], WorkerLost(None).reason)
                    bar.set_postfix_str(f"done {result.scenario} / {result.solver} ({result.status}, "
                                        f"{result.seconds:.1f} s)")  # fmt: skip
                    results.append(result)
                    bar.update()
        except KeyboardInterrupt:  # Ctrl-C or SIGTERM: the workers end with the suite, not after it
            pool.shutdown(wait=False, cancel_futures=True)
            for child in multiprocessing.active_children():
                child.terminate()
            raise
    return results


def _lost(task: SolveTask, message: str) -> RunOutcome:
    """The outcome of a run whose worker process died: a failed run.json, one line (the temporary
    file it may have left goes when the suite releases its folder: statetime.running.outputs.claim)."""
    tqdm.write(f"statetime: {task.label}: {message}", file=sys.stderr)
    with contextlib.suppress(OSError, RunDataError):
        Trajectory.failed(task.solver, message).write(Path(task.directory) / task.solver)
    name = task.content.get("name", "?")
    return RunOutcome(name, task.solver, "failed", 0.0, message)


def _report_outcome(summaries: list[ScenarioSummary], results: list[RunOutcome], out: Path,
                    wall: float | None, allow_incomplete: bool = False, junit: Path | None = None) -> int:  # fmt: skip
    # a run fails if its worker said so or if its saved files say so (what the pages read): the exit
    # code and the pages cannot disagree
    failed_runs = [r for r in results if not r.ok]
    said = {(r.scenario, r.solver) for r in failed_runs}
    failed_runs += [o for s in summaries for o in s.outcomes() if not o.ok and (o.scenario, o.solver) not in said]
    failed_gates = [
        (s.scenario.name, g.gate, g.value, g.limit)
        for s in summaries
        for g in s.gates.itertuples()
        if g.status == "fail"
    ]  # fmt: skip (a "no result" gate: FAILED RUN)
    incomplete = []
    for s in summaries:
        passed, _, not_run = gate_counts(s.gates)
        runs = ", ".join(f"{k} {'ok' if r.ok else 'FAILED'}" for k, r in s.runs.items())
        word = verdict(bool(s.failed_runs), s.gates)
        gates = (
            f"gates {passed}/{len(s.gates)}" + (f" ({not_run} not run)" if not_run else "")
            if len(s.gates)
            else "no gates"
        )
        print(f"  {s.scenario.name:24s} {runs:48s} {gates:22s} {word}")
        if word == INCOMPLETE:
            notes = sorted({g.note for g in s.gates.itertuples() if g.status == "not run"})
            incomplete.append(f"{s.scenario.name} ({'; '.join(notes)})")
    for r in failed_runs:
        print(f"FAILED RUN  {r.scenario} / {r.solver} ({r.status}): {r.message}")
    for name, gate, value, limit in failed_gates:
        print(f"FAILED GATE {name}: {gate} = {value:.4g} > {limit:.4g}")
    for name in incomplete:
        print(
            f"INCOMPLETE  {name}: gates that did not run are not a pass"
            + (" (allowed: --allow-incomplete)" if allow_incomplete else "; pass --allow-incomplete if that is wanted")
        )
    timing = f" in {wall:.1f} s" if wall is not None else ""
    print(f"suite{timing}: {len(summaries)} scenarios, {len(failed_runs)} failed runs, "
          f"{len(failed_gates)} failed gates, {len(incomplete)} incomplete; report {out / 'index.html'}")  # fmt: skip
    code = 1 if failed_runs or failed_gates or (incomplete and not allow_incomplete) else 0
    record = suite_record(summaries, code, wall)
    write_text_atomic(out / VERDICTS_FILE, json.dumps(jsonable(record), indent=2) + "\n")
    if junit is not None:
        write_text_atomic(Path(junit), junit_xml(record))
        print(f"JUnit XML: {junit}")
    return code


def rebuild_reports(directory, *, allow_incomplete: bool = False, junit: Path | None = None) -> int:
    """``statetime report DIR``: rebuild every page from saved runs, solving nothing. Every
    scenario and solver of the folder's suite.json must be there and verify: a missing or
    damaged run is a failed run (exit 1), a missing or damaged scenario.json or suite.json
    an error naming the file (exit 2)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise RunDataError(f"{directory}: no such suite output folder")
    if junit is not None:
        check_output_file(junit, "--junit", beside=directory, suffix=".xml")
    with claim(directory, stale=lambda folder: []):  # not while a suite (or another report) writes there
        try:
            return _rebuild(directory, allow_incomplete, junit)
        except RunDataError:  # a page that can no longer be rebuilt must not keep saying PASS
            for page in [*directory.glob("index.*"), *directory.glob("*/report.*")]:
                if page.suffix in (".html", ".md"):
                    page.unlink(missing_ok=True)
            raise


def _rebuild(directory: Path, allow_incomplete: bool, junit: Path | None = None) -> int:
    hashes, solvers = load_manifest(directory)
    summaries = []
    for name, content_hash in hashes.items():
        folder = directory / name
        scenario = load_saved_scenario(folder)
        if scenario.name != name or scenario.content_hash != content_hash:
            raise RunDataError(f"{folder / 'scenario.json'}: is not the scenario {name!r} (content hash "
                               f"{content_hash}) that suite.json lists: damaged")  # fmt: skip
        summaries.append(build_scenario_report(folder, flown(scenario, solvers)))
    results = [outcome for s in summaries for outcome in s.outcomes()]
    build_index(directory, summaries)
    return _report_outcome(summaries, results, directory, None, allow_incomplete, junit)
