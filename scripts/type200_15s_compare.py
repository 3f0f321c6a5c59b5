"""The 15 s headline flight in one process: state-time (sweep, newton) against SciPy DOP853
and Exudyn at several tolerances, every run against SciPy rtol 1e-13 on the same rows.
Run: .venv/bin/python scripts/type200_15s_compare.py"""

import numpy as np

from statetime import load_scenario
from statetime.reports.runner.bench import warm_up
from statetime.solvers import get_solver

scenario = load_scenario("scenarios/scale/type200-15s.toml")
warm_up()
reference = get_solver("scipy").solve(scenario, rtol=1e-13, throw=True)
print(f"reference SciPy rtol 1e-13: {reference.info['wall_time_s']:.1f} s", flush=True)
RUNS = [("statetime", {"strategy": "sweep"}), ("statetime", {"strategy": "newton"})]
RUNS += [("scipy", {"rtol": r}) for r in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)]
RUNS += [
    ("exudyn", {"integrator": "RK44", "step": 1e-4}),
    ("exudyn", {"integrator": "DOPRI5", "step": 1e-3, "rtol": 1e-8}),
]
print("solver options wall_s traced_MiB rss_MiB height_err_T height_err_max velocity_err rate_err newton", flush=True)
for name, options in RUNS:
    traj = get_solver(name).solve(scenario, throw=True, **options)
    err = np.abs(traj.x[:, 0] - reference.x[:, 0])
    info = traj.info
    print(name, options, f"{info['wall_time_s']:.1f}", f"{info.get('peak_memory_mb', float('nan')):.0f}",
          f"{info['peak_rss_mb']:.0f}", f"{err[-1]:.2e}", f"{err.max():.2e}",
          f"{np.linalg.norm(traj.v - reference.v, axis=1).max():.2e}",
          f"{np.linalg.norm(traj.omega - reference.omega, axis=1).max():.2e}", info.get("newton_iterations", "-"),
          flush=True)  # fmt: skip
