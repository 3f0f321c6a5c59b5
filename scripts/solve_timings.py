"""Wall time of four state-time solves, after one warm-up solve (compile or load the kernels):
type200-3s and scale/type200-15s, each by the whole-flight Newton and by the march. Prints one JSON
line of seconds.

    .venv/bin/python scripts/solve_timings.py

Run it alternately with another checkout's copy (PYTHONPATH=OTHER/ .venv/bin/python ...), a few
rounds, to compare two versions on one machine (the median of the rounds; this 2-core machine's
noise is about 5 %).
"""

from __future__ import annotations

import json
import time

import statetime

CASES = [("type200-3s", "newton"), ("type200-3s", "sweep"), ("scale/type200-15s", "sweep"),
         ("scale/type200-15s", "newton")]  # fmt: skip


def main() -> None:
    statetime.solve(statetime.load_scenario("type200-3s").with_statetime(strategy="sweep"), "statetime", throw=True)
    out = {}
    for name, strategy in CASES:
        scenario = statetime.load_scenario(name).with_statetime(strategy=strategy)
        started = time.perf_counter()
        statetime.solve(scenario, "statetime", throw=True)
        out[f"{name}:{strategy}"] = round(time.perf_counter() - started, 3)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
