"""The march on its kept Jacobians against the march that builds one per window, alternated in one
process so that a shared machine's drift falls on both alike: .venv/bin/python
scripts/march_kept_jacobian.py [ROUNDS]. The fresh-Jacobian march is the same code with every window
renewing its Jacobian (statetime.fem.march.JACOBIAN_COST below any window's cost). Prints the medians
and each march's Newton iterations and Jacobians on type200-3s(-dg) and the 15 s flight (docs/performance.md)."""

import sys
import time

import numpy as np

import statetime
import statetime.fem.march as march
from statetime.reports.runner.bench import warm_up

warm_up()
rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 5
fifteen = "scale/type200-15s"
flights = {"type200-3s cG(3)": ("type200-3s", {}), "type200-3s-dg dG(3)": ("type200-3s-dg", {}),
           "15 s cG(3) 90": (fifteen, {"order": 3, "elements_per_interval": 90}),
           "15 s dG(3) 45": (fifteen, {"formulation": "dg", "order": 3, "elements_per_interval": 45})}  # fmt: skip
variants = {"fresh Jacobian per window": -np.inf, "kept Jacobians": march.JACOBIAN_COST}
for name, (flight, options) in flights.items():
    statetime.solve(flight, strategy="sweep", threads=2, **options, throw=True)
    times, counts = {v: [] for v in variants}, {}
    for _ in range(rounds):
        for variant, cost in variants.items():
            march.JACOBIAN_COST = cost
            started = time.perf_counter()
            run = statetime.solve(flight, strategy="sweep", threads=2, **options, throw=True)
            times[variant].append(time.perf_counter() - started)
            counts[variant] = (run.info["sweep"]["newton_iterations_total"], run.info["sweep"]["jacobians"])
    march.JACOBIAN_COST = variants["kept Jacobians"]
    print(name, "  ".join(f"{v}: median {np.median(times[v]):.3f} s, {counts[v][0]} iterations, "
                          f"{counts[v][1]} Jacobians" for v in variants))  # fmt: skip
