"""Shared fixtures: bundled scenarios and cached reference solutions (module-scoped work
is cached per session so that the slow references run once)."""

from __future__ import annotations

import functools
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from statetime import load_scenario, scenario_from_dict

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
NESC = ROOT / "tests" / "data" / "nesc"  # NASA NESC check case 2, vendored with its licence (README there)


def wait_for(predicate, timeout: float = 300.0, what=None, process: subprocess.Popen | None = None) -> None:
    """Poll ``predicate`` until it holds; fail (AssertionError, saying ``what()``) after ``timeout`` s, or as
    soon as ``process`` has exited without it. The deadline is generous: a loaded machine (CI's may be)
    slows the processes these tests wait on by several times, and a wait that gave up early would let a
    test go on at the wrong moment."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if process is not None and process.poll() is not None and not predicate():
            raise AssertionError(f"the process exited ({process.returncode}) first: {what() if what else ''}")
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s: {what() if what else ''}")
        time.sleep(0.02)


def scenario(name: str):
    return load_scenario(SCENARIOS / f"{name}.toml")


@functools.cache
def solved(name: str, solver: str):
    """One solve per (scenario, solver) for the whole test session."""
    from statetime.solvers import run_solver

    trajectory = run_solver(solver, scenario(name))
    assert trajectory.ok, trajectory.message
    return trajectory


@pytest.fixture
def write_toml(tmp_path):
    def _write(text: str, name: str = "case.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return _write


MINIMAL = """
name = "minimal"
duration = 0.5
[craft]
mass = 0.05
inertia = [1.3e-4, 8.5e-5, 8.5e-5]
spin_rate = 100.0
[initial]
tilt_deg = 1.0
[pulses]
start = 0.1
rate = 10.0
linear_impulse = [0.02, 0.0, 0.0]
"""


# -- shared by the reliability tests (bounded work, outputs, damaged data, bad input, signals)

STATETIME = str(Path(sys.executable).with_name("statetime"))


def document(name="type200-reduced-spin", **sections):
    doc = scenario(name).to_document()
    for path, value in sections.items():
        section, key = path.split("__")
        doc.setdefault(section, {})[key] = value
    return doc


def build(doc, source="<test>"):
    return scenario_from_dict(doc, source=source)


def one_line_exit_2(capsys, argv):
    from statetime.reports.cli import main

    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "Traceback" not in err, err
    return err


@pytest.fixture(scope="module")
def good_run():
    from statetime.solvers import get_solver

    return get_solver("scipy").solve(scenario("type200-reduced-spin"), throw=True)


@pytest.fixture
def small_suite(tmp_path):
    from statetime.reports.runner.suite import run_suite

    out = tmp_path / "suite"
    assert run_suite([SCENARIOS / "ballistic-pulses.toml"], out=out, solvers=["statetime", "scipy"]) == 0
    return out


def chromium():
    """The headless browser of the browser tests (scripts/setup.sh --browser installs Debian's), or None."""
    return next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)


def dump_dom(browser, url: str, profile, *, budget_ms: int = 15000, window: str | None = None) -> str:
    """The page at ``url`` as headless Chromium leaves it after ``budget_ms`` of virtual time (its scripts
    run), in a window of ``window`` ("1280,900") if given."""
    size = [f"--window-size={window}"] if window else []
    proc = subprocess.run(
        [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={profile}", *size,
         f"--virtual-time-budget={budget_ms}", "--dump-dom", url],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert "<body" in proc.stdout, proc.stderr[-2000:]
    return proc.stdout
