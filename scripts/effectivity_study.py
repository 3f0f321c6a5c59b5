"""Effectivity of the goal-error estimate (issue 29): estimate / true error of the final height on the
bundled scenarios (each at its own settings, "own") and their variants (a tabulated law, sliding, the paper's
kinematics, a top spinning twice as fast), over meshes whose errors span 1e-4 .. 1e-10 m, and of runs adapted
to tolerances 1e-4 .. 1e-10 m, against SciPy DOP853 at rtol 1e-13 (its own final-height error against rtol
1e-12 printed beside). Where the elements represent the height exactly (the closed-form checks at k >= 1),
true error and estimate are both round-off and the index is written "round-off", not a ratio of noise.

    .venv/bin/python scripts/effectivity_study.py [--out docs/bench/effectivity.csv] [--quick]

With ``--goals`` the same for the final angular rates and attitude (issue 42: rad/s and rad, the error of
what a run reports: cG's recovered rates), on type200-3s and type200-reduced-spin, fixed meshes and runs
adapted to a tolerance on each goal:

    .venv/bin/python scripts/effectivity_study.py --goals [--out docs/bench/effectivity-goals.csv]
"""

from __future__ import annotations

import argparse
import csv
import sys
import time

import statetime
from statetime.fem.rigid_body.estimate import goal_error, reported_error
from statetime.fem.solver import solve_nodal

OWN = (None, None, None)  # the scenario's own [statetime] settings
CASES = {  # scenario -> [(formulation, order, elements per interval), ...]
    "ballistic-pulses": [OWN, ("dg", 0, 2), ("dg", 0, 8)],
    "torque-free-top": [OWN, ("dg", 0, 200)],
    "tumbling-brick": [OWN, ("dg", 0, 300)],
    "type200-reduced-spin": [
        OWN,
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
    "type200-3s-cubic": [OWN, ("cg", 1, 128)],
    "type200-3s-dg": [OWN, ("dg", 0, 192), ("dg", 1, 192)],
    "type200-3s-sliding": [OWN, ("dg", 2, 96)],
    "type200-3s-paper-kinematics": [OWN],
    "type200-3s-table": [("cg", 2, 192), ("dg", 2, 96)],
    "type200-3s-fast-spin": [("cg", 2, 192), ("dg", 2, 96)],
    "scale/type200-15s": [OWN],
    "scale/type200-30s": [OWN],
}
VARIANTS = {"type200-3s-table": "tabulated", "type200-3s-fast-spin": "fast_spin"}
ROUND_OFF = 1e-11  # m: below this on both sides the index is a ratio of rounding errors
TOLERANCES = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]  # adapted runs of type200-reduced-spin from 4 per interval
QUICK = {"type200-reduced-spin": CASES["type200-reduced-spin"][:6], "ballistic-pulses": CASES["ballistic-pulses"]}


def tabulated():
    """type200-3s with its law tabulated: the paper's coefficients sampled every 0.05 of C11 plus a smooth
    non-polynomial bump, a spline law of its own (as tests/test_aero.py builds it)."""
    import numpy as np

    from statetime.models.rigid_body.aero import paper_law

    base = statetime.load_scenario("type200-3s")
    c11 = np.linspace(0.5, 1.0, 11)
    f = paper_law(base.aero)(c11)[0] + 0.05 * np.cos(7.0 * c11)[:, None] * np.array([1.0, 0.5, 0.2])
    doc = base.to_document()
    doc["aero"] = {
        "model": "table",
        "linearization": "exact",
        "table": [[float(c), *map(float, r)] for c, r in zip(c11, f, strict=True)],
    }
    doc["name"] = "type200-3s-table"
    return statetime.scenario_from_dict(doc, source="type200-3s (tabulated law)")


def fast_spin():
    """type200-3s spinning twice as fast (2094.4 rad/s, 20,000 rpm): the transverse precession twice as
    fast, so the same mesh resolves it half as well."""
    base = statetime.load_scenario("type200-3s")
    doc = base.to_document()
    doc["craft"]["spin_rate"] = 2.0 * base.craft.spin_rate
    doc["name"] = "type200-3s-fast-spin"
    return statetime.scenario_from_dict(doc, source="type200-3s (spin doubled)")


def effectivity(estimate, true):
    """The index estimate / true error, or "round-off" where both are below ROUND_OFF."""
    if abs(true) < ROUND_OFF and abs(estimate) < ROUND_OFF:
        return "round-off"
    return f"{estimate / true:.4f}"


GOAL_CASES = {  # scenario -> meshes of the rate and attitude goals
    "type200-reduced-spin": [("cg", 2, 4), ("cg", 2, 16), ("cg", 3, 8), ("dg", 2, 4), ("dg", 2, 16), ("dg", 3, 8)],
    "type200-3s": [("cg", 2, 192), ("cg", 3, 96), ("dg", 2, 96), ("dg", 3, 48)],
}
GOAL_TOLERANCES = {"final_rates": [1e-3, 1e-5, 1e-7], "final_attitude": [1e-6, 1e-8, 1e-10]}


def goal_rows() -> list[dict]:
    """The rate and attitude goals' effectivities (``--goals``), one row per mesh or tolerance and goal."""
    rows = []
    for name, meshes in GOAL_CASES.items():
        sc = statetime.load_scenario(name)
        ref = statetime.solve(sc, "scipy", rtol=1e-13, throw=True)
        looser = statetime.solve(sc, "scipy", rtol=1e-12, throw=True)
        for goal in GOAL_TOLERANCES:
            floor = reported_error(goal, looser, ref)
            cases = [(f, k, m, None) for f, k, m in meshes]
            if name == "type200-reduced-spin":
                cases += [(f, 2, 4, tol) for f in ("cg", "dg") for tol in GOAL_TOLERANCES[goal]]
            for form, order, m, tolerance in cases:
                case = sc.with_statetime(formulation=form, order=order, elements_per_interval=m)
                started = time.perf_counter()
                if tolerance is None:
                    run = statetime.solve(case, throw=True)
                    solution = solve_nodal(case)
                    estimate = goal_error(solution.problem, solution.nodal, goal).estimate
                    label, elements = name, m
                else:
                    run = statetime.solve(case, tolerance=tolerance, tolerance_goal=goal, max_adapt_cycles=12,
                                          throw=True)  # fmt: skip
                    estimate = run.info["error_estimate"]["estimate"]
                    label = f"{name} adapted to {tolerance:g}"
                    elements = f"{len(run.info['adaptivity']['cycles'])} cycles"
                true = reported_error(goal, run, ref)
                row = {"scenario": label, "goal": goal, "formulation": form, "order": order,
                       "elements_per_interval": elements, "unknowns": run.info["unknowns"],
                       "true_error": f"{true:.4e}", "estimate": f"{estimate:.4e}",
                       "effectivity": effectivity(estimate, true), "reference_error": f"{floor:.1e}",
                       "seconds": f"{time.perf_counter() - started:.2f}"}  # fmt: skip
                rows.append(row)
                print(",".join(str(v) for v in row.values()), flush=True)
    return rows


def write(rows: list[dict], path) -> None:
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--goals", action="store_true", help="the final rates and attitude instead of the height")
    args = parser.parse_args(argv)
    if args.goals:
        rows = goal_rows()
        if args.out:
            write(rows, args.out)
        return 0
    rows = []
    for name, meshes in (QUICK if args.quick else CASES).items():
        sc = globals()[VARIANTS[name]]() if name in VARIANTS else statetime.load_scenario(name)
        ref = statetime.solve(sc, "scipy", rtol=1e-13, throw=True).x[-1, 0]
        ref_error = abs(statetime.solve(sc, "scipy", rtol=1e-12, throw=True).x[-1, 0] - ref)
        for form, order, m in meshes:
            case = sc if form is None else sc.with_statetime(formulation=form, order=order, elements_per_interval=m)
            started = time.perf_counter()
            solution = solve_nodal(case)
            solved = time.perf_counter() - started
            estimate = goal_error(solution.problem, solution.nodal, "final_height")
            true = ref - estimate.value
            st = case.statetime
            row = {"scenario": name + (" (own)" if form is None else ""), "formulation": st.formulation,
                   "order": st.order, "elements_per_interval": st.elements_per_interval,
                   "unknowns": solution.problem.mesh.n_unknowns, "true_error_m": f"{true:.4e}",
                   "estimate_m": f"{estimate.signed[0]:.4e}", "effectivity": effectivity(estimate.signed[0], true),
                   "reference_error_m": f"{ref_error:.1e}", "points": estimate.points, "solve_s": f"{solved:.2f}",
                   "estimate_s": f"{estimate.seconds:.2f}"}  # fmt: skip
            rows.append(row)
            print(",".join(str(v) for v in row.values()), flush=True)
    sc = statetime.load_scenario("type200-reduced-spin")
    ref = statetime.solve(sc, "scipy", rtol=1e-13, throw=True).x[-1, 0]
    for form, order in [("cg", 2), ("dg", 2)] if not args.quick else [("cg", 2)]:
        for tolerance in TOLERANCES:
            started = time.perf_counter()
            run = statetime.solve(sc, formulation=form, order=order, elements_per_interval=4, tolerance=tolerance,
                                  max_adapt_cycles=12, throw=True)  # fmt: skip
            seconds = time.perf_counter() - started
            estimate = run.info["error_estimate"]
            true = ref - run.x[-1, 0]
            row = {"scenario": f"adapted to {tolerance:g} m", "formulation": form, "order": order,
                   "elements_per_interval": f"{len(run.info['adaptivity']['cycles'])} cycles",
                   "unknowns": run.info["unknowns"], "true_error_m": f"{true:.4e}",
                   "estimate_m": f"{estimate['signed'][0]:.4e}",
                   "effectivity": effectivity(estimate["signed"][0], true),
                   "reference_error_m": "", "points": estimate["points"], "solve_s": f"{seconds:.2f}",
                   "estimate_s": f"{estimate['seconds']:.2f}"}  # fmt: skip
            rows.append(row)
            print(",".join(str(v) for v in row.values()), flush=True)
    if args.out:
        write(rows, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
