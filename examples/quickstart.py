"""Quick start: solve a bundled scenario with the state-time method and with SciPy, compare them,
and plot the height. Run: .venv/bin/python examples/quickstart.py [OUTPUT.png]"""

import sys

from matplotlib.figure import Figure

import statetime
from statetime.reports.compare import figures
from statetime.reports.compare.metrics import error_statistics

scenario = statetime.load_scenario("type200-reduced-spin")  # the paper's Fig. 8 case: 0.5 s, 100 rad/s
st = statetime.solve(scenario, throw=True)  # Galerkin finite elements in time, the whole flight at once
ref = statetime.solve(scenario, "scipy", throw=True)  # DOP853 at rtol 1e-11: the trusted reference

errors = error_statistics(st, ref, ("height", "velocity", "angular_rate"))
for name, stats in errors.items():
    print(f"{name:14s} max error {stats['max_abs']:.3g} at t = {stats['t_worst']:.3f} s")
print(
    f"state-time: {st.info['unknowns']} unknowns, Newton {st.info['newton_iterations']}, "
    f"{st.info['wall_time_s']:.2f} s (compiling took {st.info['compile_s']:.1f} s more)"
)

df = st.to_dataframe()
print(df[df.side >= 0][["t", "x1", "v1", "drag"]].tail(3).to_string(index=False))

ax = Figure(figsize=(7, 3.6)).subplots()
figures.plot_height([st, ref], ax=ax)
path = sys.argv[1] if len(sys.argv) > 1 else "quickstart-height.png"
ax.figure.savefig(path, dpi=100)
print(f"wrote {path}")
