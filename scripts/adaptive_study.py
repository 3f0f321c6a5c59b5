"""The adaptive family beside uniform meshes (issue 29): unknowns, wall time and the true final-height
error of `[statetime] tolerance` runs and of uniform meshes of the same order, against SciPy DOP853 at
rtol 1e-13; SciPy's own time at a matched error is read off its curve in the same run.

    .venv/bin/python scripts/adaptive_study.py [--scenario type200-3s] [--out docs/bench/adaptive-3s.csv]
"""

from __future__ import annotations

import argparse
import csv
import sys
import time

import numpy as np

import statetime


def timed(scenario, solver="statetime", **options):
    started = time.perf_counter()
    run = statetime.solve(scenario, solver, throw=True, **options)
    return run, time.perf_counter() - started


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="type200-3s")
    parser.add_argument("--start", type=int, default=192, help="the adaptive runs' starting elements per interval")
    parser.add_argument("--uniform", type=int, nargs="+", default=[192, 384, 768])
    parser.add_argument("--tolerances", type=float, nargs="+", default=[1e-6, 1e-7, 1e-8])
    parser.add_argument("--formulation", default="cg")
    parser.add_argument("--order", type=int, default=2)
    parser.add_argument("--out", default=None, help="CSV; its figure beside it (.png and .svg)")
    args = parser.parse_args(argv)
    sc = statetime.load_scenario(args.scenario).with_statetime(formulation=args.formulation, order=args.order)
    ref = timed(sc, "scipy", rtol=1e-13)[0].x[-1, 0]
    timed(sc, elements_per_interval=args.start)  # compiled kernels loaded before anything is timed
    scipy_curve = []
    for rtol in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12):
        run, seconds = timed(sc, "scipy", rtol=rtol)
        scipy_curve.append((abs(run.x[-1, 0] - ref), seconds))
    rows = []
    for m in args.uniform:
        run, seconds = timed(sc, elements_per_interval=m)
        rows.append({"family": "uniform", "setting": m, "unknowns": run.info["unknowns"], "cycles": 1,
                     "error_m": abs(run.x[-1, 0] - ref), "estimate_m": "", "wall_s": seconds})  # fmt: skip
    for tol in args.tolerances:
        run, seconds = timed(sc, elements_per_interval=args.start, tolerance=tol)
        rows.append({"family": "adaptive", "setting": tol, "unknowns": run.info["unknowns"],
                     "cycles": len(run.info["adaptivity"]["cycles"]), "error_m": abs(run.x[-1, 0] - ref),
                     "estimate_m": run.info["error_estimate"]["estimate"], "wall_s": seconds})  # fmt: skip
    errors, times = np.array(scipy_curve).T
    order = np.argsort(errors)
    for row in rows:  # SciPy's time at the same error, interpolated in log-log on its own curve
        row["scipy_s_at_error"] = float(np.exp(np.interp(np.log(row["error_m"]), np.log(errors[order]),
                                                         np.log(times[order]))))  # fmt: skip
        row["ratio_to_scipy"] = row["wall_s"] / row["scipy_s_at_error"]
        print(",".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in row.values()), flush=True)
    print("scipy curve (error m, s):", [(f"{e:.2e}", f"{t:.2f}") for e, t in scipy_curve])
    if args.out:
        with open(args.out, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        figure(rows, scipy_curve, f"{args.scenario}, {args.formulation.replace('g', 'G')}({args.order})", args.out)
    return 0


def figure(rows, scipy_curve, title, out):
    """Wall time against the true final-height error: the uniform meshes, the adapted runs, SciPy."""
    from pathlib import Path

    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2))
    ax = fig.subplots()
    for family, style in (("uniform", "o-"), ("adaptive", "s--")):
        mine = [r for r in rows if r["family"] == family]
        ax.plot([r["error_m"] for r in mine], [r["wall_s"] for r in mine], style, label=f"state-time, {family}")
        for r in mine:
            ax.annotate(f"{r['setting']:g}", (r["error_m"], r["wall_s"]), fontsize=7, xytext=(3, 3),
                        textcoords="offset points")  # fmt: skip
    errors, times = zip(*scipy_curve, strict=True)
    ax.plot(errors, times, "^:", color="0.3", label="SciPy DOP853 (rtol 1e-5 .. 1e-12)")
    ax.set(xscale="log", yscale="log", xlabel="final-height error [m]", ylabel="wall time [s]", title=title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    for suffix in (".png", ".svg"):
        fig.savefig(Path(out).with_suffix(suffix), dpi=110)


if __name__ == "__main__":
    sys.exit(main())
