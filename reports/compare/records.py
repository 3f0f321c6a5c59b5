"""Typed records that the runner and the comparison layer pass around (no loose tuples or
string-keyed dicts)."""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from statetime.errors import RunDataError, ScenarioError
from statetime.results.trajectory import Trajectory
from statetime.running.outputs import read_json_object, write_text_atomic
from statetime.scenario.load import NAME_PATTERN, Scenario, scenario_from_dict
from statetime.solvers import solver_names

SCENARIO_FILE = "scenario.json"  # the normalised scenario saved beside its runs
SUITE_FILE = "suite.json"  # the scenarios and solvers a suite ran
MISSING, DAMAGED = "missing", "damaged"  # statuses of saved runs that are not results
END_TIME_MATCH = 1e-12  # relative: a trajectory's last row is the final time


@dataclass(frozen=True)
class RunOutcome:
    """One solver run of a suite: scenario and solver names, status, seconds, message."""

    scenario: str
    solver: str
    status: str
    seconds: float
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status == "converged"


@dataclass(frozen=True)
class ScenarioSummary:
    """The comparison of one scenario's saved runs."""

    scenario: Scenario
    runs: dict[str, Trajectory]
    metrics: pd.DataFrame
    gates: pd.DataFrame
    figures: dict[str, Path]
    directory: Path

    @property
    def failed_runs(self) -> list[str]:
        return [name for name, run in self.runs.items() if not run.ok]

    def outcomes(self) -> list[RunOutcome]:
        return [RunOutcome(self.scenario.name, k, r.status, r.info.get("wall_time_s", 0.0), r.message)
                for k, r in self.runs.items()]  # fmt: skip


def save_scenario(scenario: Scenario, directory: Path) -> Path:
    """The normalised scenario as JSON, enough to rebuild its report without the source."""
    content = scenario.to_document()
    content["source"] = scenario.source
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / SCENARIO_FILE
    write_text_atomic(path, json.dumps(content, indent=2) + "\n")
    return path


def load_saved_scenario(directory: Path) -> Scenario:
    """The scenario saved beside its runs, validated; errors name the saved file (the
    scenario keeps its original source for the report)."""
    path = directory / SCENARIO_FILE
    content = read_json_object(path)
    source = content.pop("source", str(path))
    try:
        scenario = scenario_from_dict(content, source=str(path))
    except ScenarioError as exc:
        raise RunDataError(f"{exc} (damaged: saved from {source})") from None
    return dataclasses.replace(scenario, source=str(source))


def save_manifest(out: Path, scenarios: list[Scenario], solvers: list[str]) -> Path:
    """suite.json: which scenarios (name -> content hash) and solvers a suite ran, written
    before the first run, so that a report can tell a missing run from one never asked for."""
    path = Path(out) / SUITE_FILE
    content = {"scenarios": {sc.name: sc.content_hash for sc in scenarios}, "solvers": list(solvers)}
    write_text_atomic(path, json.dumps(content, indent=2) + "\n")
    return path


def load_manifest(out: Path) -> tuple[dict[str, str], list[str]]:
    """(scenario name -> content hash, solver names) of a suite folder's suite.json."""
    path = Path(out) / SUITE_FILE
    content = read_json_object(path)
    scenarios, solvers = content.get("scenarios"), content.get("solvers")
    if not (isinstance(scenarios, dict) and all(isinstance(v, str) for v in scenarios.values())
            and isinstance(solvers, list) and all(s in solver_names() for s in solvers)):  # fmt: skip
        raise RunDataError(f"{path}: must hold 'scenarios' (name: content hash) and 'solvers' (registered "
                           "solver names): damaged")  # fmt: skip
    for name in scenarios:
        if not re.fullmatch(NAME_PATTERN, name):
            raise RunDataError(f"{path}: {name!r} is not a scenario name: damaged")
    return scenarios, solvers


def load_runs(directory: Path, scenario: Scenario, solvers: list[str]) -> dict[str, Trajectory]:
    """The saved run of every solver in ``solvers``, in registry order, each verified against
    its run.json (rows, final time, checksum) and against ``scenario`` (its content hash and
    duration). A missing or damaged run comes back as a failed Trajectory (status "missing"
    or "damaged") that says which file and why: never as a result."""
    runs = {}
    for name in (n for n in solver_names() if n in solvers):
        folder = directory / name
        if not (folder / "run.json").exists():
            runs[name] = Trajectory.failed(name, f"{folder / 'run.json'}: missing (the run was interrupted or the "
                                                 "file deleted)", status=MISSING)  # fmt: skip
            continue
        try:
            run = Trajectory.read(folder)
            _check_run(folder, run, name, scenario)
        except RunDataError as exc:
            run = Trajectory.failed(name, str(exc), status=DAMAGED)
        runs[name] = run
    return runs


def _check_run(folder: Path, run: Trajectory, name: str, scenario: Scenario) -> None:
    saved = run.info.get("scenario")
    if run.solver != name:
        raise RunDataError(f"{folder / 'run.json'}: a run of solver {run.solver!r} in the folder of {name!r}")
    if not isinstance(saved, dict) or saved.get("content_hash") != scenario.content_hash:
        found = saved.get("content_hash") if isinstance(saved, dict) else None
        raise RunDataError(f"{folder / 'run.json'}: a run of another scenario (content hash {found}, the saved "
                           f"scenario's is {scenario.content_hash})")  # fmt: skip
    if run.ok and abs(run.t[-1] - scenario.duration) > END_TIME_MATCH * scenario.duration:
        raise RunDataError(f"{folder / 'trajectory.csv'}: ends at t = {run.t[-1]:g} s, not at the duration "
                           f"{scenario.duration:g} s")  # fmt: skip
