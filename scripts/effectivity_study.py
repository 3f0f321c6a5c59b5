"""Effectivity of the goal-error estimate (issue 29): estimate / true error of the final height on the
bundled flights and their variants, over meshes whose errors span 1e-4 .. 1e-10 m, against SciPy DOP853
at rtol 1e-13 (its own final-height error measured against rtol 1e-12 and printed beside).

    .venv/bin/python scripts/effectivity_study.py [--out docs/bench/effectivity.csv] [--quick]
"""

from __future__ import annotations

import argparse
import csv
import sys
import time

import statetime
from statetime.fem.estimate import goal_error
from statetime.fem.solver import solve_nodal

CASES = {  # scenario -> [(formulation, order, elements per interval), ...]
    "type200-reduced-spin": [
        ("cg", 2, 4),
        ("cg", 2, 16),
        ("cg", 2, 64),
        ("cg", 3, 4),
        ("cg", 3, 16),
        ("dg", 1, 8),
        ("dg", 2, 4),
        ("dg", 2, 16),
        ("dg", 3, 2),
        ("dg", 3, 8),
    ],
    "type200-3s": [
        ("cg", 2, 48),
        ("cg", 2, 192),
        ("cg", 2, 384),
        ("cg", 3, 48),
        ("cg", 3, 96),
        ("dg", 1, 96),
        ("dg", 2, 48),
        ("dg", 2, 96),
    ],
    "type200-3s-sliding": [("cg", 2, 192), ("dg", 2, 96)],
    "type200-3s-paper-kinematics": [("cg", 2, 192)],
    "type200-3s-cubic": [("cg", 2, 192), ("dg", 2, 96)],
}
QUICK = {"type200-reduced-spin": CASES["type200-reduced-spin"][:5]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    rows = []
    for name, meshes in (QUICK if args.quick else CASES).items():
        sc = statetime.load_scenario(name)
        ref = statetime.solve(sc, "scipy", rtol=1e-13, throw=True).x[-1, 0]
        ref_error = abs(statetime.solve(sc, "scipy", rtol=1e-12, throw=True).x[-1, 0] - ref)
        for form, order, m in meshes:
            case = sc.with_statetime(formulation=form, order=order, elements_per_interval=m)
            started = time.perf_counter()
            solution = solve_nodal(case)
            solved = time.perf_counter() - started
            estimate = goal_error(solution.problem, solution.nodal, "final_height")
            true = ref - estimate.value
            row = {"scenario": name, "formulation": form, "order": order, "elements_per_interval": m,
                   "unknowns": solution.problem.mesh.n_unknowns, "true_error_m": f"{true:.4e}",
                   "estimate_m": f"{estimate.signed[0]:.4e}", "effectivity": f"{estimate.signed[0] / true:.4f}",
                   "reference_error_m": f"{ref_error:.1e}", "points": estimate.points, "solve_s": f"{solved:.2f}",
                   "estimate_s": f"{estimate.seconds:.2f}"}  # fmt: skip
            rows.append(row)
            print(",".join(str(v) for v in row.values()), flush=True)
    if args.out:
        with open(args.out, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
