"""The 15 s march (cG(3) 90 and dG(3) 45 per interval) and SciPy DOP853 at rtol 1e-5 and 1e-6 (the
errors on either side of the marches'), timed alternately so that a shared machine's drift falls on
both alike: .venv/bin/python scripts/march_vs_scipy.py [ROUNDS] [--whole-flight] (``--whole-flight``:
the whole-flight Newton, cG(3) 90 with the work-precision study's mesh_sequence, [6, 18], instead of
the marches). Read SciPy's time at a run's height error between its two points (docs/performance.md)."""

import sys
import time

import numpy as np

import statetime
from statetime.reports.runner.bench import mesh_sequence_for, warm_up

warm_up()
rounds = int(next((a for a in sys.argv[1:] if a.isdigit()), 3))
runs = {
    "cG(3) 90": dict(strategy="sweep", order=3, elements_per_interval=90, threads=2),
    "dG(3) 45": dict(strategy="sweep", formulation="dg", order=3, elements_per_interval=45, threads=2),
}
if "--whole-flight" in sys.argv:
    runs = {"cG(3) 90, [6, 18]": dict(strategy="newton", order=3, elements_per_interval=90,
                                      mesh_sequence=mesh_sequence_for(90), threads=2)}  # fmt: skip
scipy = {"SciPy 1e-5": 1e-5, "SciPy 1e-6": 1e-6}
for options in runs.values():
    statetime.solve("scale/type200-15s", **options)
times = {name: [] for name in [*runs, *scipy]}
for _ in range(rounds):
    for name, options in runs.items():
        started = time.perf_counter()
        statetime.solve("scale/type200-15s", **options, throw=True)
        times[name].append(time.perf_counter() - started)
    for name, rtol in scipy.items():
        started = time.perf_counter()
        statetime.solve("scale/type200-15s", solver="scipy", rtol=rtol)
        times[name].append(time.perf_counter() - started)
for name, seconds in times.items():
    print(f"{name:12s} median {np.median(seconds):.3f} s  all {np.round(seconds, 3).tolist()}")
