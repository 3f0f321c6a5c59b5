"""SUNDIALS CVODE (Adams and BDF, through scikit-sundae) on the 15 s flight, segment by segment as
the marching references fly it: can the most trusted implicit family be driven at a useful speed?
scikit-sundae calls the right-hand side as a Python function, once per evaluation, so it runs at
SciPy's speed, not the compiled marchers'. Not a dependency: ``pip install scikit-sundae`` first.

    .venv/bin/python scripts/cvode_probe.py [SCENARIO]
"""

import sys
import time

import numpy as np
from sksundae.cvode import CVODE

from statetime import load_scenario
from statetime.models import model_of
from statetime.models.rigid_body.aero import model_for
from statetime.models.rigid_body.dynamics import DespunRHS
from statetime.models.rigid_body.pulses import rate_jump, velocity_jump
from statetime.reference.marching import ATOL_PER_RTOL
from statetime.sampling import breakpoints


def fly(sc, method: str, rtol: float) -> tuple[np.ndarray, float]:
    rhs = DespunRHS(sc, model_for(sc))

    def f(t, y, yp):
        yp[:] = rhs(t, y)

    bounds = breakpoints(sc)
    _, linear, angular = sc.pulses.arrays()
    inertia = np.asarray(sc.craft.inertia)
    y = model_of(sc).initial_state()
    started = time.perf_counter()
    for s in range(len(bounds) - 1):
        if s:
            y = y.copy()
            y[3:6] += velocity_jump(y[6:15].reshape(3, 3), linear[s - 1], sc.craft.mass)
            y[15:18] += rate_jump(angular[s - 1], inertia)
        solution = CVODE(f, method=method, rtol=rtol, atol=rtol * ATOL_PER_RTOL, max_num_steps=100_000).solve(
            np.array([bounds[s], bounds[s + 1]]), y
        )
        if not solution.success:
            raise SystemExit(f"CVODE {method} failed on [{bounds[s]}, {bounds[s + 1]}] s: {solution.message}")
        y = solution.y[-1]
    return y, time.perf_counter() - started


def main() -> None:
    from statetime.solvers import run_solver

    sc = load_scenario(sys.argv[1] if len(sys.argv) > 1 else "scale/type200-15s")
    reference = run_solver("scipy", sc, rtol=1e-13).x[-1, 0]
    for rtol in (1e-6, 1e-8):
        fastest = run_solver("dop853", sc, rtol=rtol)
        print(f"compiled DOP853 rtol {rtol:g}: {fastest.info['wall_time_s']:.3f} s, "
              f"final height error {abs(fastest.x[-1, 0] - reference):.2g} m")  # fmt: skip
        for method in ("Adams", "BDF"):
            y, seconds = fly(sc, method, rtol)
            print(f"CVODE {method:5s} rtol {rtol:g}: {seconds:.2f} s, final height error {abs(y[0] - reference):.2g} m")


if __name__ == "__main__":
    main()
