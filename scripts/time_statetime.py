"""Wall time of the state-time solver on type200-3s and scale/type200-15s, whole flight and march,
two threads, after a warm-up (compilation is not timed). Run it on two checkouts in turn to
compare them in one session: .venv/bin/python scripts/time_statetime.py [REPEATS]"""

import sys

import statetime
from statetime.reports.runner.bench import warm_up

warm_up()
for _ in range(int(sys.argv[1]) if len(sys.argv) > 1 else 1):
    for name in ("type200-3s", "scale/type200-15s"):
        for strategy in ("newton", "sweep"):
            run = statetime.solve(name, strategy=strategy, threads=2)
            wall = run.info["wall_time_s"]
            print(f"{name:18s} {strategy:7s} {run.status:10s} {wall:7.2f} s  x1(T) = {run.x[-1, 0]!r}", flush=True)
