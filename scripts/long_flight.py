"""A long headline flight in one process: is it physical, and how far is each solver from SciPy?

Prints the flight's distance from the aerodynamic model's edge (smallest C11 = cos(tilt) against
the law's valid range, largest speed, sideways drift, final height) and, against SciPy DOP853
rtol 1e-13 on the same rows, the height, velocity and rate errors of the state-time solver
(march and whole flight, the scenario's mesh) and SciPy at a working tolerance, with wall time
and process peak memory. Run: .venv/bin/python scripts/long_flight.py scale/type200-30s
"""

import sys

import numpy as np

from statetime import load_scenario
from statetime.models.rigid_body.aero import MAX_SPEED, model_for
from statetime.reports.runner.bench import warm_up
from statetime.solvers import get_solver

scenario = load_scenario(sys.argv[1] if len(sys.argv) > 1 else "scale/type200-30s")
warm_up()
reference = get_solver("scipy").solve(scenario, rtol=1e-13, throw=True)
c11 = reference.dcm[:, 0, 0]
speed = np.linalg.norm(reference.v, axis=1)
lo, hi = model_for(scenario).law.valid
print(f"{scenario.name}: reference SciPy rtol 1e-13 in {reference.info['wall_time_s']:.1f} s; height at "
      f"{scenario.duration:g} s {reference.x[-1, 0]:.6f} m; smallest C11 {c11.min():.6f} (tilt "
      f"{np.degrees(np.arccos(min(c11.min(), 1.0))):.2f} deg; the law holds for C11 in [{lo:g}, {hi:g}]); "
      f"largest speed {speed.max():.3f} m/s (limit {MAX_SPEED:g}); largest sideways drift "
      f"{np.abs(reference.x[:, 1:]).max():.3f} m", flush=True)  # fmt: skip
print("solver options wall_s rss_MiB height_err_T height_err_max velocity_err rate_err newton", flush=True)
for name, options in [("statetime", {"strategy": "sweep"}), ("statetime", {"strategy": "newton"}),
                      ("scipy", {"rtol": 1e-6}), ("scipy", {"rtol": 1e-7})]:  # fmt: skip
    traj = get_solver(name).solve(scenario, throw=True, **options)
    err = np.abs(traj.x[:, 0] - reference.x[:, 0])
    info = traj.info
    print(name, options, f"{info['wall_time_s']:.1f}", f"{info['peak_rss_mb']:.0f}", f"{err[-1]:.2e}",
          f"{err.max():.2e}", f"{np.linalg.norm(traj.v - reference.v, axis=1).max():.2e}",
          f"{np.linalg.norm(traj.omega - reference.omega, axis=1).max():.2e}", info.get("newton_iterations", "-"),
          flush=True)  # fmt: skip
