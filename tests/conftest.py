"""Shared fixtures: bundled scenarios and cached reference solutions (module-scoped work
is cached per session so that the slow references run once)."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

from statetime import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
NESC = ROOT / "tests" / "data" / "nesc"  # NASA NESC check case 2, vendored with its licence (README there)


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
