"""Redraw the documentation's bench figures (docs/figures/) from their measured CSV files in docs/bench/,
with the bench's own figure functions: a change of layout reaches the docs without measuring again.

    .venv/bin/python scripts/docs_figures.py
"""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

import pandas as pd

from statetime.reports.compare.bench_report import scaling_figure, work_precision_figure

ROOT = Path(__file__).resolve().parents[1]
FIGURES = {  # figure in docs/figures -> (its CSV in docs/bench, the function that draws it)
    "type200-3s-work-precision.png": ("type200-3s-work-precision.csv", work_precision_figure),
    "type200-3s-work-precision-matched.png": ("type200-3s-work-precision-matched.csv", work_precision_figure),
    "type200-15s-work-precision.png": ("type200-15s-work-precision.csv", work_precision_figure),
    "type200-15s-work-precision-dg.png": ("type200-15s-work-precision-dg.csv", work_precision_figure),
    "type200-reduced-spin-work-precision.png": ("type200-reduced-spin-work-precision.csv", work_precision_figure),
    "type200-30s-scaling.png": ("type200-30s-scaling.csv", scaling_figure),
    "gyrostat-600s-work-precision.png": (
        "gyrostat-600s-work-precision.csv",
        partial(work_precision_figure, model="gyrostat"),  # its panels: the gyrostat's fields
    ),
}


def main() -> int:
    for figure, (table, draw) in FIGURES.items():
        draw(pd.read_csv(ROOT / "docs" / "bench" / table), ROOT / "docs" / "figures" / figure)
        print(f"drew docs/figures/{figure} from docs/bench/{table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
