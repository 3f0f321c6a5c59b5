"""``statetime bench``: wall time and peak memory of the solvers, printed as a table.

Timings are measured in one process, one after the other, so that their ratios are
meaningful on a shared machine; nothing here is asserted by the tests. Which sweeps apply
to a solver (elements per interval, assembly threads) follows from the options its class
declares.
"""

from __future__ import annotations

from statetime.scenario import load_scenario
from statetime.solvers import solver_class


def bench_cases(solver: str, elements, threads) -> list[dict]:
    """The option sets to time for one solver: every (elements, threads) it accepts."""
    options = solver_class(solver).options
    levels = elements if (elements and "elements_per_interval" in options) else [None]
    counts = threads if (threads and "threads" in options) else [None]
    return [{"elements_per_interval": e, "threads": c} for e in levels for c in counts]


def run_bench(path, *, elements=None, solvers=("statetime",), threads=None) -> int:
    scenario = load_scenario(path)
    print("traced MiB: peak of the solve's own allocations (state-time); process MiB: peak resident size")
    print(f"{'solver':10s} {'elements/interval':>18s} {'threads':>8s} {'unknowns':>10s} {'wall [s]':>9s} "
          f"{'traced MiB':>11s} {'process MiB':>12s} {'Newton':>10s} {'x1(T) [m]':>14s}")  # fmt: skip
    status = 0
    for solver in solvers:
        cls = solver_class(solver)
        for case in bench_cases(solver, elements, threads):
            options = {k: v for k, v in case.items() if v is not None}
            traj = cls().solve(scenario, **options)
            info = traj.info
            x1 = f"{traj.x[-1, 0]:.9f}" if traj.ok else "failed"
            status |= 0 if traj.ok else 1
            epi = info.get("settings", {}).get("elements_per_interval", "-")
            print(f"{solver:10s} {epi:>18} {info.get('threads', '-'):>8} "
                  f"{info.get('unknowns', '-'):>10} "
                  f"{info.get('wall_time_s', float('nan')):9.2f} "
                  f"{info.get('peak_memory_mb', float('nan')):11.0f} {info.get('peak_rss_mb', float('nan')):12.0f} "
                  f"{str(info.get('newton_iterations', '-')):>10s} {x1:>14s}")  # fmt: skip
    return status
