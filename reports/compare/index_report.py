"""The suite's index page, summary.csv and gates.csv, from scenario summaries."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from statetime.reports.compare.metrics import HEADLINE_QUANTITIES, QUANTITIES, gate_counts, suite_verdict, verdict
from statetime.reports.compare.page import Figure, Heading, Link, Page, Paragraph, Table, Verdict
from statetime.reports.compare.records import ScenarioSummary
from statetime.reports.compare.render import write_page
from statetime.running.outputs import write_csv_atomic
from statetime.solvers import gate_pair, solver_class

INDEX_COLUMNS = ("scenario", "state-time method", "solvers", "gates",
                 *(QUANTITIES[q].column() for q in HEADLINE_QUANTITIES), "wall times [s]")  # fmt: skip


def build_index(out: Path, summaries: list[ScenarioSummary], wall_time: float | None = None) -> tuple[Path, Path]:
    """Write the index page (HTML and Markdown), summary.csv and gates.csv into ``out``."""
    frames = [s.metrics.assign(scenario=s.scenario.name) for s in summaries if len(s.metrics)]
    if frames:
        write_csv_atomic(out / "summary.csv", pd.concat(frames, ignore_index=True))
    gate_frames = [s.gates.assign(scenario=s.scenario.name) for s in summaries if len(s.gates)]
    if gate_frames:
        write_csv_atomic(out / "gates.csv", pd.concat(gate_frames, ignore_index=True))
    rows, classes, verdicts = [], [], []
    for s in summaries:
        n_pass, n_fail, n_not_run = gate_counts(s.gates)
        verdicts.append(verdict(bool(s.failed_runs), s.gates))
        gate_text = f"{n_pass}/{len(s.gates)} pass" if len(s.gates) else "no gates"
        if n_not_run:
            gate_text += f", {n_not_run} not run (INCOMPLETE)"
        worst = _worst(s.metrics)
        rows.append(
            [
                Link(f"{s.scenario.name}/report.html", s.scenario.name),
                _method(s),
                ", ".join(f"{k}: {'ok' if r.ok else 'FAILED'}" for k, r in s.runs.items()),
                gate_text,
                *(worst[q] for q in HEADLINE_QUANTITIES),
                ", ".join(f"{k} {r.info.get('wall_time_s', float('nan')):.1f}" for k, r in s.runs.items()),
            ]
        )
        classes.append("fail" if n_fail or s.failed_runs else "pass")
    head = f": {len(summaries)} scenarios"
    if wall_time is not None:
        head += f", suite wall time {wall_time:.1f} s"
    target, reference = (solver_class(n).label for n in gate_pair())
    blocks = [
        Paragraph.of(Verdict(suite_verdict(verdicts)), head + f". Errors are the {target} solution "
                     f"against {reference}, max over the sampled rows."),  # fmt: skip
        Table.of(INDEX_COLUMNS, rows, classes),
        Heading(2, "Height against time"),
        *(Figure(s.figures["height"], f"{s.scenario.name}: height x1 against time")
          for s in summaries if "height" in s.figures),
    ]  # fmt: skip
    return write_page(out, "index", Page("statetime suite report", tuple(blocks)))


def _method(s: ScenarioSummary) -> str:
    """The scenario's state-time formulation, degree, mesh and unknowns: cG and dG side by side."""
    st = s.scenario.statetime
    run = s.runs.get("statetime")
    unknowns = run.info.get("unknowns") if run is not None and run.ok else None
    text = f"{st.formulation.upper()}({st.order}), {st.elements_per_interval} per interval"
    return text + (f", {unknowns:,} unknowns" if unknowns else "")


def _worst(metrics: pd.DataFrame) -> dict:
    pair = "-".join(gate_pair())
    sel = metrics[metrics["pair"] == pair] if len(metrics) else metrics
    return {q: (float(sel[sel["quantity"] == q]["max_abs"].iloc[0]) if len(sel[sel["quantity"] == q]) else np.nan)
            for q in HEADLINE_QUANTITIES}  # fmt: skip
