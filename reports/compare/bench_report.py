"""Pages and figures of ``statetime bench`` studies (work-precision, scaling, breakdown)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.ticker import NullFormatter  # noqa: E402

from statetime.reports.compare.figures import save_figure  # noqa: E402
from statetime.reports.compare.metrics import RIGID_MEASURES, error_columns, measures  # noqa: E402
from statetime.reports.compare.page import Figure, Heading, Page, Paragraph, Table  # noqa: E402
from statetime.reports.compare.render import write_page  # noqa: E402

ERRORS = (("height_err", "max height error [m]"), ("velocity_err", "max velocity error [m/s]"),
          ("rate_err", "max angular-rate error [rad/s]"))  # fmt: skip
ABOUT = {
    "work-precision": "Wall time (median of repeats, one process, one after the other) against the max errors over "
    "the sampled rows, each run against SciPy DOP853 at rtol 1e-13 on the same rows.",
    "scaling": "Wall time and traced peak memory of one state-time solve against the number of elements; the "
    "exponent is the least-squares slope of log wall time against log elements.",
    "breakdown": "Where one whole-flight state-time solve spends its time. In the block backend the element "
    "kernels and the factorisation of the diagonal blocks run in worker threads; 'assembly' is the time the "
    "sweep waited for them, 'solve' the sequential recurrence.",
}


def work_precision_panels(model: str = "rigid_body") -> tuple[tuple[str, str], ...]:
    """The work-precision figure's panels for runs of ``model``: (error column, axis label) each."""
    known = measures(model)
    if known is RIGID_MEASURES:
        return ERRORS
    panels = []
    for q, column in error_columns(model).items():
        quantity = known.quantities[q]
        size = quantity.description if quantity.description.startswith("|") else f"|{quantity.description}|"
        panels.append((column, f"max {size} [{quantity.unit}]"))  # a signed error's panel: its size
    return tuple(panels)


def work_precision_figure(frame: pd.DataFrame, path: Path, model: str = "rigid_body") -> Path:
    # one panel under the other, at a text column's width (side by side they were drawn at 0.45 of their
    # size), and the legend in a row of its own below them: over a panel it hid the curves
    panels = work_precision_panels(model)
    families = frame.loc[frame["status"] == "converged", "family"].nunique()
    legend_rows = (families + 1) // 2
    fig = plt.figure(figsize=(7, 3.0 * len(panels) + 0.2 * legend_rows + 0.3))
    grid = fig.add_gridspec(len(panels) + 1, 1, height_ratios=[3.0] * len(panels) + [0.2 * legend_rows + 0.3])
    axes = [fig.add_subplot(grid[0])]
    axes += [fig.add_subplot(grid[i], sharex=axes[0]) for i in range(1, len(panels))]
    key = fig.add_subplot(grid[len(panels)])
    key.axis("off")
    ok = frame[frame["status"] == "converged"]
    for family, part in ok.groupby("family", sort=False):
        part = part.sort_values("wall_s")
        if family.startswith("state-time dG"):  # the second formulation: its own markers
            style = "-D" if "newton" in family else "--v"
        elif family.startswith("compiled"):  # the fastest marchers: what every finding is priced against too
            style = "-.P"
        else:
            style = "-o" if family.startswith("state-time newton") else ("--s" if "sweep" in family else ":^")
        for ax, (column, _) in zip(axes, panels, strict=True):
            ax.loglog(part["wall_s"], np.maximum(part[column], 1e-16), style, ms=4, label=family)
    for ax, (_, label) in zip(axes, panels, strict=True):
        ax.set(ylabel=label)
        ax.grid(alpha=0.3, which="both")
        ax.xaxis.set_minor_formatter(NullFormatter())  # minor labels on a short log axis overlap
    axes[-1].set(xlabel="wall time [s]")
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    key.legend(*axes[0].get_legend_handles_labels(), loc="center", ncol=2, fontsize=7, frameon=False)
    return save_figure(fig, path)


def scaling_figure(frame: pd.DataFrame, path: Path) -> Path:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6.6), sharex=True)
    for strategy, part in frame[frame["status"] == "converged"].groupby("strategy"):
        label = f"{strategy} (exponent {part['exponent'].iloc[0]:.2f})"
        ax1.loglog(part["elements"], part["wall_s"], "-o", label=label)
        ax2.loglog(part["elements"], part["peak_traced_mib"], "-o", label=strategy)
    ax1.set(ylabel="wall time [s]")
    ax2.set(xlabel="elements", ylabel="traced peak memory [MiB]")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    return save_figure(fig, path)


def write_bench_report(frame: pd.DataFrame, study: str, scenario, out: Path) -> Path:
    """``study``.html / .md (and its figure) in ``out``."""
    blocks: list = [Paragraph.of(f"Scenario {scenario.name}. ", ABOUT[study]), Heading(2, "Measurements"),
                    Table.of(tuple(frame.columns), frame.values.tolist())]  # fmt: skip
    if study == "work-precision":
        blocks.append(Figure(work_precision_figure(frame, out / f"{study}.png", scenario.model),
                             f"{study}: {scenario.name}"))  # fmt: skip
    elif study == "scaling":
        blocks.append(Figure(scaling_figure(frame, out / f"{study}.png"), f"{study}: {scenario.name}"))
    write_page(out, study, Page(f"statetime bench: {study} ({scenario.name})", tuple(blocks)))
    return out / f"{study}.html"


def robustness_figure(summary: dict, path: Path) -> Path:
    """Newton iterations per continuation stage, one bar group per stage (aerodynamic scale)."""
    fig, ax = plt.subplots(figsize=(7, 4))
    histogram = summary["histogram"]
    width = 0.8 / max(len(histogram), 1)
    for i, (scale, counts) in enumerate(histogram.items()):
        values = sorted(counts)
        ax.bar(np.asarray(values) + (i - (len(histogram) - 1) / 2) * width, [counts[v] for v in values], width,
               label=f"stage at aero scale {scale:g}")  # fmt: skip
    ax.axvline(5.5, color="k", ls=":", lw=1, label="the paper: never more than 5")
    ax.set(xlabel="Newton iterations in the stage", ylabel="converged cases")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    return save_figure(fig, path)


def stage_summary(summary: dict) -> str:
    """The continuation stages' counts of a robustness ``summary`` in words, or that its flights had
    none (marched window by window)."""
    if not summary["staged"]:
        return "no continuation stages (the flights were marched window by window)"
    return (
        f"{summary['within_paper_bound']} of {summary['staged']} with every stage within 5 Newton iterations; "
        f"{summary['adapted']} needed adapted continuation steps"
    )


def write_robustness_report(frame: pd.DataFrame, summary: dict, scenario, out: Path) -> Path:
    """robustness.html / .md and its figure in ``out``."""
    histogram_rows = [[f"{scale:g}", ", ".join(f"{k}: {v}" for k, v in counts.items())]
                      for scale, counts in summary["histogram"].items()]  # fmt: skip
    blocks = [
        Paragraph.of(f"{summary['cases']} random flights around the craft of {scenario.name}; "
                     f"{summary['outside_model']} leave the aerodynamic model's range in the reference (SciPy's "
                     "DOP853 compiled) and "
                     f"are not counted. Of the other {summary['counted']}, {summary['converged']} converged and "
                     f"passed the a-posteriori checks ({summary['share_converged']:.1%}; statuses "
                     f"{summary['statuses']}); {stage_summary(summary)}; worst height error "
                     f"against SciPy {summary['worst_height_error']:.3g} m."),
        Heading(2, "Ranges (uniform draws)"),
        Table.of(("parameter", "range"), [[k, f"{lo:g} .. {hi:g}"] for k, (lo, hi) in summary["ranges"].items()]),
        Heading(2, "Newton iterations per continuation stage"),
        Table.of(("aero scale", "iterations: cases"), histogram_rows),
        Figure(robustness_figure(summary, out / "robustness.png"), "iterations per stage"),
        Heading(2, "Worst cases"),
        Table.of(tuple(summary["worst"].columns), summary["worst"].head(8).values.tolist()),
        Heading(2, "Every case"),
        Table.of(tuple(frame.columns), frame.values.tolist()),
    ]  # fmt: skip
    write_page(out, "robustness", Page(f"statetime bench: robustness ({scenario.name})", tuple(blocks)))
    return out / "robustness.html"


def parallel_figure(model: pd.DataFrame, facts: dict, path: Path, measured: pd.DataFrame | None = None) -> Path:
    """Projected speedup over the march against P, with the paper's O(log2 N) claim and the
    measured runs that time scaling (P up to the core count)."""
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    for method, part in model.groupby("method", sort=False):
        ax.loglog(part["ranks"], part["speedup_vs_sweep"], "-o", ms=4, label=method)
    if measured is not None:
        timed = measured[(measured["status"] == "converged") & (measured["timing"] == "scaling")]
        for (method, interface), part in timed.groupby(["method", "interface"], sort=False):
            label = f"measured: {method}" + (f" ({interface})" if interface != "-" else "")
            ax.loglog(part["ranks"], facts["sweep"]["wall_s"] / part["wall_s"], "s", ms=7, mfc="none", label=label)
    n = facts["elements"]
    p = np.logspace(0, 5, 60)
    claim = 1.0 / (1.0 / p + np.log2(np.maximum(p, 2)) / n)  # work / P + a depth of log2 P, in element steps
    ax.loglog(p, claim, "k:", lw=1, label="the paper's claim: turnaround O(log2 N) at P = N")
    ax.axhline(1.0, color="0.5", lw=0.8)
    if "fastest" in facts:  # what a compiled serial marcher gives over the march, on one core
        ax.axhline(facts["sweep"]["wall_s"] / facts["fastest"]["wall_s"], color="C4", ls="-.", lw=1,
                   label="compiled DOP853, serial (the fastest marcher)")  # fmt: skip
    ax.set(xlabel="ranks P", ylabel="speedup over the serial march", title=f"{n:,} elements")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def write_parallel_report(frame: pd.DataFrame, model: pd.DataFrame, facts: dict, scenario, out: Path) -> Path:
    """parallel.html / .md and its figure in ``out``."""
    costs, link = facts["costs"], facts["link"]
    measured = frame.drop(columns=["per_rank"])
    blocks = [
        Paragraph.of(f"Scenario {scenario.name}: {facts['elements']:,} elements. Serial baselines in one process: "
                     f"whole-flight Newton {facts['newton']['wall_s']:.2f} s, march {facts['sweep']['wall_s']:.2f} s, "
                     f"SciPy DOP853 rtol 1e-7 {facts['scipy']['wall_s']:.2f} s, the same compiled (the fastest "
                     f"serial marcher) {facts['fastest']['wall_s']:.3f} s (the fine propagator, rtol "
                     f"{scenario.reference.scipy_rtol:g}: {facts['fine']['wall_s']:.2f} s; the coarse one "
                     f"{facts['coarse']['wall_s']:.2f} s). Link: latency {link['latency_s'] * 1e6:.2f} us, bandwidth "
                     f"{link['bandwidth_bytes_per_s'] / 1e9:.2f} GB/s (mpi4py ping-pong)."),
        Heading(2, "Measured"),
        Table.of(tuple(measured.columns), measured.values.tolist()),
        Paragraph.of(f"Per element and Newton step on a rank with an incoming interface: assembly "
                     f"{costs['assembly'] * 1e6:.1f} us, propagator sweep ({15 * facts['order'] + 18} columns) "
                     f"{costs['columns'] * 1e6:.1f} us, second sweep {costs['second'] * 1e6:.1f} us; residual "
                     f"{costs['residual'] * 1e6:.1f} us per evaluation; largest slab propagator norm (Newton's "
                     f"column scales) {costs['propagator_norm']:.3g}. With the pipeline: assembly "
                     f"{costs['pipeline_assembly'] * 1e6:.1f} us, single sweep {costs['single'] * 1e6:.1f} us."),
        Paragraph.of("The model against the measurements: at P = 2 (predicted / measured wall) "
                     + "; ".join(f"{k} {v['predicted_s']:.2f} / {v['measured_s']:.2f} s ({v['wall_ratio']:.2f})"
                                 for k, v in facts["model_check"]["p2"].items())
                     + "; per-rank compute against CPU time (largest relative deviation) "
                     + "; ".join(f"{k}: {v['worst_relative_deviation']:+.1%}"
                                 for k, v in facts["model_check"]["cpu"].items()) + "."),
        Heading(2, "Projected (critical-path model)"),
        Table.of(tuple(model.columns), model.values.tolist()),
        Paragraph.of(f"Break-even P against the march: {facts['break_even_vs_sweep']}; against SciPy: "
                     f"{facts['break_even_vs_scipy']}; against the compiled DOP853: "
                     f"{facts['break_even_vs_fastest']}."),
        Figure(parallel_figure(model, facts, out / "parallel.png", frame), "projected speedup against ranks"),
    ]  # fmt: skip
    write_page(out, "parallel", Page(f"statetime bench: parallel in time ({scenario.name})", tuple(blocks)))
    return out / "parallel.html"
