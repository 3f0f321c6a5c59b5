"""Typed records that the runner and the comparison layer pass around (no loose tuples or
string-keyed dicts)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from statetime.errors import RunDataError
from statetime.scenario import Scenario, scenario_from_dict
from statetime.solvers import solver_names
from statetime.trajectory import Trajectory

SCENARIO_FILE = "scenario.json"  # the normalised scenario saved beside its runs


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
    path.write_text(json.dumps(content, indent=2) + "\n")
    return path


def load_saved_scenario(directory: Path) -> Scenario:
    path = directory / SCENARIO_FILE
    try:
        content = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise RunDataError(f"{path}: cannot read ({exc})") from None
    source = content.pop("source", str(path))
    return scenario_from_dict(content, source=source)


def load_runs(directory: Path) -> dict[str, Trajectory]:
    """Every saved run of the scenario folder, in registry order."""
    return {name: Trajectory.read(directory / name) for name in solver_names()
            if (directory / name / "run.json").exists()}  # fmt: skip
