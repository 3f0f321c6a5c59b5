"""Plugins that misbehave (tests/faulty: one distribution, an entry point per fault) are isolated:
one that cannot be used is skipped with one warning naming its distribution and entry point, and
every command that does not use it works; one that fails in its run fails that run, in one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import ROOT, SCENARIOS

FAULTY = ROOT / "tests" / "faulty"
SKIPPED = ["broken_import", "raises_at_import", "not_a_class", "misnamed", "gated", "bad_option", "deep/plug", "scipy"]
FAILING = ["raises", "raises_type_error", "returns_none", "short_rows", "nan_solve", "narrow_table"]


def cli(*args, cwd, env=None):
    environment = {**os.environ, "PYTHONPATH": str(FAULTY), **(env or {})}
    return subprocess.run([sys.executable, "-m", "statetime.reports.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env=environment, timeout=300)  # fmt: skip


def warnings_of(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("statetime: warning: plugin")]


def test_every_unusable_plugin_is_one_warning_and_the_rest_is_listed(tmp_path):
    proc = cli("solvers", cwd=tmp_path)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr
    said = warnings_of(proc.stderr)
    assert len(said) == len(SKIPPED) == len(proc.stderr.strip().splitlines()), proc.stderr  # one line each
    for name in SKIPPED:
        (line,) = [w for w in said if f"plugin {name!r}" in w]
        assert "statetime-faulty 0.3" in line and "entry point statetime.solvers" in line and "skipped" in line
    listed = {line.split(":")[0] for line in proc.stdout.splitlines() if not line.startswith(" ")}
    assert {"statetime", "scipy", "exudyn", "parareal", *FAILING} <= listed
    assert not listed & (set(SKIPPED) - {"scipy"})
    assert "scipy: SciPy" in proc.stdout  # the built-in, not the plugin named like it
    assert "set STATETIME_PLUGIN_OVERRIDE=scipy" in proc.stderr
    assert cli("--version", cwd=tmp_path).stderr == ""  # no plugin is even read for --version


def test_commands_that_do_not_use_a_broken_plugin_work(tmp_path):
    run = cli("run", "torque-free-top", "--solver", "scipy", "--out", tmp_path / "run", cwd=tmp_path)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    suite = cli("suite", "torque-free-top", "--solvers", "statetime", "scipy", "--out", tmp_path / "suite",
                cwd=tmp_path)  # fmt: skip
    assert suite.returncode == 0 and "Traceback" not in suite.stderr, suite.stdout + suite.stderr
    asked = cli("run", "torque-free-top", "--solver", "misnamed", cwd=tmp_path)
    assert asked.returncode == 2 and "Traceback" not in asked.stderr
    assert "plugin 'misnamed' (statetime-faulty 0.3" in asked.stderr and "not its entry point's" in asked.stderr
    law = (SCENARIOS / "type200-reduced-spin.toml").read_text().replace('model = "paper"', 'model = "law_fails"')
    (tmp_path / "law.toml").write_text(law)
    flown = cli("run", "law.toml", "--solver", "scipy", cwd=tmp_path)
    assert flown.returncode == 2 and "Traceback" not in flown.stderr and "its law failed (KeyError" in flown.stderr


@pytest.mark.parametrize(
    ("solver", "said"),
    [
        ("raises", "raises crashed: ZeroDivisionError: a plugin bug"),
        ("raises_type_error", "raises_type_error crashed: TypeError: a plugin bug of the type kind"),
        ("returns_none", "NoneType instead of States"),
        ("short_rows", "its x has shape"),
        ("nan_solve", "its y holds non-finite values"),
        ("narrow_table", "its derived has shape"),
    ],
)
def test_a_plugin_that_fails_its_run_is_a_failed_run_in_one_line(tmp_path, solver, said):
    proc = cli("run", "torque-free-top", "--solver", solver, "--out", tmp_path / "out", cwd=tmp_path)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert said in proc.stderr
    record = json.loads((tmp_path / "out" / "run.json").read_text())
    assert record["status"] == "failed" and said in record["message"]
    assert not (tmp_path / "out" / "trajectory.csv").exists()


def test_a_suite_with_a_failing_plugin_exits_as_its_pages_say(tmp_path):
    proc = cli("suite", "torque-free-top", "--solvers", "statetime", "scipy", "narrow_table", "--out", "s",
               cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stdout + proc.stderr
    assert "FAILED RUN  torque-free-top / narrow_table" in proc.stdout and "1 failed runs" in proc.stdout
    assert cli("report", "s", cwd=tmp_path).returncode == 1  # the page and both exit codes agree


def test_a_suite_that_asks_for_a_plugin_that_cannot_load_is_refused_before_any_work(tmp_path):
    proc = cli("suite", "torque-free-top", "--solvers", "statetime", "scipy", "broken_import", "--out", "s",
               cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stdout + proc.stderr
    assert "--solvers: plugin 'broken_import' (statetime-faulty 0.3" in proc.stderr
    assert not (tmp_path / "s").exists()  # refused before any run


def test_a_plugin_replaces_a_built_in_only_when_asked(tmp_path):
    proc = cli("solvers", cwd=tmp_path, env={"STATETIME_PLUGIN_OVERRIDE": "scipy"})
    assert proc.returncode == 0 and "scipy: SciPy" in proc.stdout, proc.stderr
    # asked for, it was loaded and checked: its class is named 'raises', so the built-in stays
    assert "plugin 'scipy'" in proc.stderr and "not its entry point's" in proc.stderr
    assert "the built-in 'scipy' runs instead" in proc.stderr
