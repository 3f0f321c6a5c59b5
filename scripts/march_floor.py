"""The march's cost per element against its arithmetic (issue 41, item 1), and the march against the
compiled DOP853 at matched final-height error, one thread, timed alternately in one process.

For cG(3) 90, dG(3) 45, cG(4) 42 and dG(4) 27 per interval on the 15 s flight (the 3 s flight with ``--short``):

- the march's wall time and its final-height error against SciPy DOP853 at rtol 1e-13, and the compiled
  DOP853's time at the same error (log-log between the two rtols that bracket it): the ratio the issue
  asks for, from the median and from the fastest of the rounds; with ``--python-path`` each march three
  times: its windows compiled, its windows from Python with their chord steps compiled (``march(runs=False)``,
  " steps") and every step from Python (``march(compiled=False)``, " py"), the same steps each;
- per element and window, from one march on the Python path: the compiled block sweep and residual kernels
  (cProfile's own time of ``blocks.sweep_recurrence`` and ``gauss ... integrate``: the kernels as the march
  calls them), the rest (Python: the Newton loop, the window's set-up, the predictor, natural terms, the
  Jacobians), and the floating-point operations each kernel does per element, counted from its loops
  (:func:`sweep_flops`: over the columns where a kept Jacobian's blocks can be non-zero, and over every
  column; :func:`residual_flops`), with the rate they reach (GFlop/s).

    STATETIME_THREADS=1 taskset -c 0 .venv/bin/python scripts/march_floor.py [--short] [--rounds 3] [--python-path]
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import functools
import pstats
import sys
import time

import numpy as np

import statetime
from statetime.fem import assembly, solver
from statetime.fem.march import march
from statetime.fem.rigid_body.problem import Problem
from statetime.reports.runner.bench import warm_up

# cG(3) 90 and dG(3) 45: the meshes; cG(4) 42 and dG(4) 27: the degree-4 meshes at about their errors
CASES = {"cG(3) 90": dict(order=3, elements_per_interval=90), "dG(3) 45": dict(formulation="dg", order=3,
                                                                              elements_per_interval=45),
         "cG(4) 42": dict(order=4, elements_per_interval=42), "dG(4) 27": dict(formulation="dg", order=4,
                                                                              elements_per_interval=27)}  # fmt: skip
RTOLS = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)  # the compiled DOP853's curve


def sweep_flops(problem, nodal) -> tuple[int, int]:
    """Flops of ``blocks.sweep_recurrence`` per element (not opening an interval), 2 per multiply-add: (over every
    column the products may read, over the columns where a kept Jacobian's blocks can be non-zero, as
    the march sweeps it again). B's product (:data:`statetime.fem.blocks.Pattern`), C's (cG), the
    solves with the three Poisson blocks D_i and with the Schur complement (m_s^2 each), and the
    products with F and W; the pattern is that of the middle window's Jacobian at the solution
    ``nodal``."""
    from statetime.fem.linear import BlockSweepSolver
    from statetime.fem.system import DiscreteSystem

    mesh = problem.mesh
    middle = len(mesh.interval_first_element) // 2
    window = slice(*mesh.interval_first_element[middle : middle + 2])
    system = DiscreteSystem(problem, problem.aero(1.0), nodal, window, threads=1)
    solver = BlockSweepSolver(keep=True)
    solver.step(system, system.get(), system.residual())
    sweep, chunks, _ = solver.kept
    nc, ns = sweep.poisson, mesh.node_size
    factored = 3 * nc * nc + (sweep.m - 3 * nc) ** 2 + (ns * ns if mesh.shared_rows else 0)
    dense, kept = sweep.dense, chunks[0].blocks.pattern
    return (2 * (factored + int(dense.a_count.sum()) + int(dense.b_count.sum())),
            2 * (factored + int(kept.a_count.sum()) + int(kept.b_count.sum())))  # fmt: skip


def residual_flops(formulation: str, points: int, k1: int, ns: int) -> int:
    """Flops of the residual kernel per element, counted from its loops (the residual-only variant), 2 per
    multiply-add. Per Gauss point: the interpolation (cG: v, w from the derivatives, C and C', 3 x 2 + 9 x 2
    fields; dG: v, w, C from the values, 3 x 2 + 9 fields; k1 multiply-adds each), the point law (loads_at and
    point_law: about 170 flops counted from their statements) and the tests at each of the k1 nodes (cG: 15
    rows, about 49 flops; dG: 18 rows, about 40). dG adds its linear terms: the element matrix on ns fields,
    k1 (k1 + 1) multiply-adds each, and their scaling."""
    if formulation == "cg":
        return points * (2 * 24 * k1 + 170 + 15 + 49 * k1)
    return points * (2 * 15 * k1 + 170 + 40 * k1) + 2 * ns * k1 * (k1 + 1) + ns * k1


# each one's residual kernel
KERNELS = {"cg": ("integrate", "rigid_body/gauss.py"), "dg": ("_kernel", "rigid_body/dg.py")}


def kernel_seconds(stats: pstats.Stats, name: str, where: str) -> tuple[float, int]:
    """cProfile's own time (s) and call count of the functions ``name`` in files ending with ``where``."""
    total, calls = 0.0, 0
    for (filename, _, function), (cc, _, tottime, _, _) in stats.stats.items():
        if function == name and filename.endswith(where):
            total, calls = total + tottime, calls + cc
    return total, calls


def final_height_error(run, reference) -> float:
    return abs(run.x[-1, 0] - reference.x[-1, 0])


def matched_time(errors: list[float], seconds: list[float], target: float) -> float:
    """The compiled DOP853's time at ``target`` error, log-log between the two points that bracket it."""
    order = np.argsort(errors)
    e, s = np.log(np.asarray(errors)[order]), np.log(np.asarray(seconds)[order])
    return float(np.exp(np.interp(np.log(target), e, s)))


# the march's paths that --python-path times: its windows compiled (the default), each window's chord steps
# compiled and the windows from Python, every step from Python; each a label's suffix and march's options
PATHS = {"": {}, " steps": {"runs": False}, " py": {"compiled": False}}


@contextlib.contextmanager
def march_path(suffix: str):
    """The solver's march on the path of ``suffix`` (:data:`PATHS`), for a solve."""
    original = solver.march
    solver.march = functools.partial(original, **PATHS[suffix])
    try:
        yield
    finally:
        solver.march = original


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--short", action="store_true", help="type200-3s instead of scale/type200-15s")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument(
        "--python-path",
        action="store_true",
        help="also time each march with its windows from Python (march(runs=False), ' steps') and every step "
        "from Python (march(compiled=False), ' py')",
    )
    args = parser.parse_args(argv)
    name = "type200-3s" if args.short else "scale/type200-15s"
    scenario = statetime.load_scenario(name)
    warm_up(("statetime", "dop853", "scipy"))
    reference = statetime.solve(scenario, "scipy", rtol=1e-13, throw=True)
    cases = {label: {**options, "strategy": "sweep", "threads": 1} for label, options in CASES.items()}
    paths = tuple(PATHS) if args.python_path else ("",)
    labels = [f"{label}{path}" for label in cases for path in paths]
    times = {label: [] for label in [*labels, *(f"dop853 {r:g}" for r in RTOLS)]}
    errors = {}
    for label, options in cases.items():  # once each before timing: the kernels' first calls
        for path in paths:
            with march_path(path):
                errors[f"{label}{path}"] = final_height_error(statetime.solve(scenario, **options, throw=True),
                                                              reference)  # fmt: skip
    for rtol in RTOLS:
        errors[f"dop853 {rtol:g}"] = final_height_error(statetime.solve(scenario, "dop853", rtol=rtol, throw=True),
                                                        reference)  # fmt: skip
    for _ in range(args.rounds):  # alternately: a shared machine's drift falls on every entry alike
        for label, options in cases.items():
            for path in paths:
                with march_path(path):
                    started = time.perf_counter()
                    statetime.solve(scenario, **options, throw=True)
                    times[f"{label}{path}"].append(time.perf_counter() - started)
        for rtol in RTOLS:
            started = time.perf_counter()
            statetime.solve(scenario, "dop853", rtol=rtol, throw=True)
            times[f"dop853 {rtol:g}"].append(time.perf_counter() - started)
    dop = [f"dop853 {r:g}" for r in RTOLS]
    # the median, and the fastest round: on a shared machine noise only adds, so the fastest is the stabler
    for reading, pick in (("median", np.median), ("fastest", np.min)):
        seconds = {label: float(pick(values)) for label, values in times.items()}
        print(f"{name}, one thread, {reading} of {args.rounds} rounds (alternately)")
        for label in dop:
            print(f"  {label:14s} {seconds[label]:.4f} s   final-height error {errors[label]:.2e} m")
        for label in labels:
            matched = matched_time([errors[d] for d in dop], [seconds[d] for d in dop], errors[label])
            print(f"  march {label:14s} {seconds[label]:.3f} s   error {errors[label]:.2e} m   compiled DOP853 at "
                  f"that error {matched:.4f} s   ratio {seconds[label] / matched:.2f}x")  # fmt: skip
    print("per element (one profiled march each, its steps on the Python path: the kernels apart; the compiled "
          "chord steps run the same kernels inlined):")  # fmt: skip
    for label, options in cases.items():
        case = scenario.with_statetime(**{k: v for k, v in options.items() if k != "threads"})
        problem = Problem.from_scenario(case)
        mesh = problem.mesh
        st = case.statetime
        info = {}
        started = time.perf_counter()
        march(problem, tol=st.newton_tol, max_iter=st.max_newton, threads=1)
        compiled_s = time.perf_counter() - started
        profile = cProfile.Profile()
        profile.enable()
        started = time.perf_counter()
        nodal = assembly.nodal_values(problem, march(problem, tol=st.newton_tol, max_iter=st.max_newton, threads=1,
                                                     info=info, compiled=False))  # fmt: skip
        wall = time.perf_counter() - started
        profile.disable()
        stats = pstats.Stats(profile)
        run = {"sweep": info["sweep"], "quadrature_points": problem.tables.weights.shape[0]}
        sweep_s, sweeps = kernel_seconds(stats, "sweep_recurrence", "fem/blocks.py")
        residual_s, residuals = kernel_seconds(stats, *KERNELS[mesh.formulation])
        windows = run["sweep"]["windows"]
        n_e = mesh.n_elements
        ns = mesh.node_size
        k1 = mesh.order + 1
        points = run["quadrature_points"]
        dense_flops, s_flops = sweep_flops(problem, nodal)
        r_flops = residual_flops(mesh.formulation, points, k1, ns)
        per_sweep = sweep_s / sweeps / (n_e / windows)  # s per element per sweep
        per_residual = residual_s / residuals / (n_e / windows)
        rest = wall - sweep_s - residual_s
        print(f"  {label}: {n_e} elements, {windows} windows, {sweeps / windows:.2f} sweeps and "
              f"{residuals / windows:.2f} residuals per window, {run['sweep']['jacobians']} Jacobians, wall "
              f"{wall:.3f} s (Python path, profiled), {compiled_s:.3f} s compiled (not profiled)")  # fmt: skip
        print(f"    sweep    {per_sweep * 1e6:6.2f} us per element per call, {s_flops} flops ({dense_flops} over "
              f"every column): {s_flops / per_sweep / 1e9:.2f} GFlop/s; {sweep_s:.3f} s in all")  # fmt: skip
        print(f"    residual {per_residual * 1e6:6.2f} us per element per call, {r_flops} flops ({points} Gauss "
              f"points): {r_flops / per_residual / 1e9:.2f} GFlop/s; {residual_s:.3f} s in all")  # fmt: skip
        print(f"    the rest {rest:.3f} s ({rest / n_e * 1e6:.2f} us per element): Python around the kernels, "
              "the Jacobians")  # fmt: skip
        flops = (sweeps * s_flops + residuals * r_flops) * n_e / windows
        print(f"    kernels' arithmetic {flops / 1e9:.2f} GFlop in all; at the kernels' own rates "
              f"{sweep_s + residual_s:.3f} s, with nothing else")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
