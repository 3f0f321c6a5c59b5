"""Extending without editing the package: a distribution of the user's own (tests/plugins: a
module and its dist-info metadata with entry points) adds a solver and an aerodynamic model that
the command line, the suite and the pages see. Visible through its metadata on the path, as an
installed distribution is; nothing patches a registry."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pandas as pd
from conftest import ROOT

PLUGINS = ROOT / "tests" / "plugins"


def run(*args, cwd):
    env = {**os.environ, "PYTHONPATH": str(PLUGINS)}
    return subprocess.run([sys.executable, "-m", "statetime.reports.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env=env)  # fmt: skip


def test_a_plugin_solver_is_listed_run_in_a_suite_and_drawn(tmp_path):
    proc = run("solvers", cwd=tmp_path)
    assert proc.returncode == 0 and "radau: SciPy Radau (reference)" in proc.stdout
    proc = run("suite", "torque-free-top", "--solvers", "statetime", "scipy", "radau", "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    folder = tmp_path / "out" / "torque-free-top"
    record = json.loads((folder / "radau" / "run.json").read_text())
    assert record["status"] == "converged" and record["settings"]["method"] == "Radau"
    metrics = pd.read_csv(folder / "metrics.csv")
    height = metrics[(metrics["pair"] == "statetime-radau") & (metrics["quantity"] == "height")]["max_abs"]
    assert len(height) == 1 and height.iloc[0] < 1e-10  # compared like a built-in reference
    assert "| radau | converged" in (folder / "report.md").read_text() and (folder / "figures" / "errors.png").is_file()
    assert json.loads((tmp_path / "out" / "suite.json").read_text())["solvers"] == ["statetime", "scipy", "radau"]


def test_a_plugin_aero_model_is_flown_by_every_solver(tmp_path):
    text = (ROOT / "scenarios" / "type200-reduced-spin.toml").read_text().replace('model = "paper"', 'model = "draggy"')
    (tmp_path / "draggy.toml").write_text(text.replace('name = "type200-reduced-spin"', 'name = "draggy"'))
    proc = run("suite", "draggy.toml", "type200-reduced-spin", "--solvers", "statetime", "scipy", "--out", "out",
               "--allow-incomplete", cwd=tmp_path)  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr  # its gates were set for the paper's law
    runs = {name: pd.read_csv(tmp_path / "out" / name / "scipy" / "trajectory.csv") for name in ("draggy",
            "type200-reduced-spin")}  # fmt: skip
    paper, draggy = runs["type200-reduced-spin"], runs["draggy"]
    assert draggy["drag"].iloc[-1] != paper["drag"].iloc[-1] and draggy["x1"].iloc[-1] < paper["x1"].iloc[-1]
    statetime = pd.read_csv(tmp_path / "out" / "draggy" / "statetime" / "trajectory.csv")
    assert abs(statetime["x1"] - draggy["x1"]).max() < 5e-8  # the state-time solver flies the plugin's law too
