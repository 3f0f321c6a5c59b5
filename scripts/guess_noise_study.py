"""How far the initial guess may be from the closed form: the robustness study's first
``--count`` cases solved at several fixed perturbation amplitudes (Newton column scales).

    .venv/bin/python scripts/guess_noise_study.py scenarios/type200-3s.toml --count 30
"""

from __future__ import annotations

import argparse

import pandas as pd

from statetime import load_scenario
from statetime.reports.runner.robustness import robustness, summarise

LEVELS = (0.0, 1e-5, 1e-4, 3e-4, 1e-3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("scenario")
    parser.add_argument("--count", type=int, default=30)
    args = parser.parse_args()
    base = load_scenario(args.scenario)
    rows = []
    for level in LEVELS:
        frame = robustness(base, count=args.count, ranges={"guess_noise": (level, level)})
        s = summarise(frame)
        stage0 = s["histogram"].get(0.0, {})
        rows.append({"noise": level, "counted": s["counted"], "converged": s["converged"],
                     "share": round(s["share_converged"], 3), "within_5": s["within_paper_bound"],
                     "stage0_iterations": stage0})  # fmt: skip
        print(rows[-1], flush=True)
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
