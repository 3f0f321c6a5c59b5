"""``statetime bench``: wall time and peak memory of the solvers, printed as a table.

Timings are measured in one process, one after the other, so that their ratios are
meaningful on a shared machine; nothing here is asserted by the tests.
"""

from __future__ import annotations

from reports.solvers import run_solver
from statetime.scenario import load_scenario


def run_bench(path, *, elements=None, solvers=("statetime",), threads=None) -> int:
    scenario = load_scenario(path)
    print("traced MiB: peak of the solve's own allocations (state-time); process MiB: peak resident size")
    print(f"{'solver':10s} {'elements/interval':>18s} {'threads':>8s} {'unknowns':>10s} {'wall [s]':>9s} "
          f"{'traced MiB':>11s} {'process MiB':>12s} {'Newton':>10s} {'x1(T) [m]':>14s}")  # fmt: skip
    status = 0
    for solver in solvers:
        levels = elements if (solver == "statetime" and elements) else [scenario.statetime.elements_per_interval]
        counts = (threads or [None]) if solver == "statetime" else [None]
        for epi, count in [(e, c) for e in levels for c in counts]:
            sc = scenario.with_statetime(elements_per_interval=epi)
            options = {"threads": count} if solver == "statetime" and count else {}
            traj = run_solver(solver, sc, **options)
            info = traj.info
            x1 = f"{traj.x[-1, 0]:.9f}" if traj.ok else "failed"
            status |= 0 if traj.ok else 1
            print(f"{solver:10s} {epi if solver == 'statetime' else '-':>18} {info.get('threads', '-'):>8} "
                  f"{info.get('unknowns', '-'):>10} "
                  f"{info.get('wall_time_s', float('nan')):9.2f} "
                  f"{info.get('peak_memory_mb', float('nan')):11.0f} {info.get('peak_rss_mb', float('nan')):12.0f} "
                  f"{str(info.get('newton_iterations', '-')):>10s} {x1:>14s}")  # fmt: skip
    return status
