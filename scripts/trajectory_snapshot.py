"""Snapshot the state-time trajectories of the bundled scenarios, or compare two snapshots: the check
that a refactoring leaves every result as it was (the largest relative difference per array).

    .venv/bin/python scripts/trajectory_snapshot.py save DIR      # one .npz per run
    .venv/bin/python scripts/trajectory_snapshot.py compare DIR_A DIR_B

The runs: every bundled scenario of scenarios/ with its own settings, type200-3s also as dG(2), as
the march and as the dG(3) march, and scale/type200-15s.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import statetime
from statetime.scenario import bundled_scenarios

ARRAYS = ("t", "x", "v", "omega", "dcm")


def runs():
    for path in sorted(bundled_scenarios().glob("*.toml")):
        yield path.stem, statetime.load_scenario(path)
    base = statetime.load_scenario("type200-3s")
    yield "type200-3s-dg2", base.with_statetime(formulation="dg", order=2)
    yield "type200-3s-march", base.with_statetime(strategy="sweep")
    yield "type200-3s-dg3-march", base.with_statetime(formulation="dg", order=3, strategy="sweep")
    yield "type200-15s", statetime.load_scenario("scale/type200-15s")


def save(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, scenario in runs():
        trajectory = statetime.solve(scenario, "statetime", throw=True)
        np.savez(folder / f"{name}.npz", **{a: getattr(trajectory, a) for a in ARRAYS})
        print(name, trajectory.status, flush=True)


def compare(a: Path, b: Path) -> float:
    worst = 0.0
    for path in sorted(a.glob("*.npz")):
        first, second = np.load(path), np.load(b / path.name)
        for array in ARRAYS:
            scale = max(float(np.max(np.abs(first[array]))), 1e-300)
            difference = float(np.max(np.abs(first[array] - second[array]))) / scale
            worst = max(worst, difference)
            print(f"{path.stem:28s} {array:6s} {difference:.2e}")
    print(f"largest relative difference: {worst:.2e}")
    return worst


if __name__ == "__main__":
    if sys.argv[1:2] == ["save"] and len(sys.argv) == 3:
        save(Path(sys.argv[2]))
    elif sys.argv[1:2] == ["compare"] and len(sys.argv) == 4:
        compare(Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        sys.exit(__doc__)
