"""Compare the trajectories of two suite output folders, run by run: the largest difference of
every column relative to the largest |value| of its vector (x1..3, v1..3, w1..3, C11..33) or of
the column itself; the orthogonality defect (round-off, 1e-12) absolutely.

    .venv/bin/statetime suite scenarios --out out/before --jobs 1   # on the old code
    .venv/bin/statetime suite scenarios --out out/after --jobs 1    # on the new code
    .venv/bin/python scripts/compare_suites.py out/before out/after
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd


def compare(before: Path, after: Path) -> tuple[float, float]:
    """Print one line per run; return the worst relative difference of the states and of any column."""
    worst_state = worst_any = 0.0
    for old in sorted(before.glob("*/*/trajectory.csv")):
        new = after / old.relative_to(before)
        name = str(old.relative_to(before).parent)
        if not new.exists():
            print(f"{name:40s} missing in {after}")
            continue
        a, b = pd.read_csv(old), pd.read_csv(new)
        if a.shape != b.shape:
            print(f"{name:40s} different rows: {a.shape} against {b.shape}")
            continue
        columns = [c for c in a.columns if c not in ("side", "orth_defect")]
        vector = {
            c: [d for d in columns if d[0] == c[0] and d[1:].isdigit()] if c[1:].isdigit() else [c] for c in columns
        }
        rel = {c: float(np.max(np.abs(a[c] - b[c])) / max(np.max(np.abs(a[vector[c]].to_numpy())), 1e-300))
               for c in columns}  # fmt: skip
        states = {c: v for c, v in rel.items() if c[0] in "xvwC" and c[1:].isdigit()}
        s, c = max(states, key=states.get), max(rel, key=rel.get)
        defect = float(np.max(np.abs(a["orth_defect"] - b["orth_defect"])))
        worst_state, worst_any = max(worst_state, states[s]), max(worst_any, rel[c])
        print(f"{name:40s} state {s:4s} {states[s]:.1e}  any {c:8s} {rel[c]:.1e}  orth_defect abs {defect:.1e}")
    return worst_state, worst_any


if __name__ == "__main__":
    state, anything = compare(Path(sys.argv[1]), Path(sys.argv[2]))
    print(f"worst relative difference: states (x, v, w, C) {state:.2e}, any column {anything:.2e}")
