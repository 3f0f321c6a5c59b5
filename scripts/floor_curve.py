"""Round-off against truncation on the 15 s headline flight: height error at 15 s against
elements per interval (k = 2, strategy sweep, final stage polished), each mesh against SciPy
DOP853 at rtol 1e-12 sampled on its rows. Run: .venv/bin/python scripts/floor_curve.py"""

import numpy as np

from statetime import load_scenario
from statetime.solvers import get_solver

scenario = load_scenario("scenarios/scale/type200-15s.toml")
print("elements_per_interval elements unknowns wall_s height_err_T max_height_err max_rate_err", flush=True)
for epi in (23, 45, 90, 180, 360):
    mesh = scenario.with_statetime(elements_per_interval=epi, strategy="sweep")
    st = get_solver("statetime").solve(mesh, throw=True)
    ref = get_solver("scipy").solve(mesh, rtol=1e-12, throw=True)
    err = np.abs(st.x[:, 0] - ref.x[:, 0])
    rate = np.linalg.norm(st.omega - ref.omega, axis=1).max()
    print(epi, st.info["elements"], st.info["unknowns"], f"{st.info['wall_time_s']:.1f}", f"{err[-1]:.3e}",
          f"{err.max():.3e}", f"{rate:.3e}", flush=True)  # fmt: skip
