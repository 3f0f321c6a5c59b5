"""The report of one scenario, built from its saved runs (no solving)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from statetime.models import model_class
from statetime.reports.compare.figures import PAPER_TAG, caption, scenario_figures
from statetime.reports.compare.metrics import evaluate_gates, scenario_metrics, verdict
from statetime.reports.compare.page import Code, Figure, Heading, Page, Paragraph, Table, Verdict, fmt
from statetime.reports.compare.records import ScenarioSummary, load_runs, load_saved_scenario
from statetime.reports.compare.render import write_page
from statetime.running.outputs import write_csv_atomic
from statetime.scenario.model import GOALS, formulation
from statetime.solvers import gate_pair, solver_class

COST_COLUMNS = ("solver", "status", "wall time [s]", "peak RSS [MiB]", "unknowns", "Newton iterations per stage",
                "final residual", "settings / message")  # fmt: skip


def build_scenario_report(directory: Path, solvers: list[str]) -> ScenarioSummary:
    """Metrics, gates, figures and pages of one scenario folder whose runs are those of
    ``solvers`` (a missing or damaged one is a failed run); returns its summary."""
    scenario = load_saved_scenario(directory)
    runs = load_runs(directory, scenario, solvers)
    metrics = scenario_metrics(runs)
    gates = evaluate_gates(scenario, metrics, runs)
    write_csv_atomic(directory / "metrics.csv", metrics)
    write_csv_atomic(directory / "gates.csv", gates)
    figures = scenario_figures(runs, directory / "figures")
    summary = ScenarioSummary(scenario=scenario, runs=runs, metrics=metrics, gates=gates, figures=figures,
                              directory=directory)  # fmt: skip
    target, reference = (solver_class(n).label for n in gate_pair())
    page = Page(f"{scenario.name}: {target} against the references",
                (*_header(summary), *_costs(summary), *_adaptivity(summary), *_final_state(summary),
                 *_gates(summary, target, reference),
                 *_metrics(summary), *_figures(summary)))  # fmt: skip
    write_page(directory, "report", page)
    return summary


def _header(s: ScenarioSummary) -> list:
    sc = s.scenario
    return [
        Paragraph.of(Verdict(verdict(bool(s.failed_runs), s.gates)), f" - {sc.description}"),
        Paragraph.of(
            "Scenario ",
            Code(sc.name),
            ", content hash ",
            Code(sc.content_hash),
            ", source ",
            Code(sc.source),
            f", tags: {', '.join(sc.tags) or '-'}.",
        ),  # fmt: skip
        Heading(2, "Key parameters"),
        Table.of(("parameter", "value"), _parameters(sc)),
    ]


def _formulation(sc) -> str:
    """The state-time formulation in words: which Galerkin method, its degree and test spaces (as the
    scenario's model has it)."""
    return formulation(sc.statetime.formulation, sc.model).describe(sc.statetime)


def _parameters(sc) -> list:
    pulses = sc.pulses
    rate = f"{1.0 / np.diff(pulses.times).mean():.4g} Hz" if pulses.count > 1 else "-"
    st, ref = sc.statetime, sc.reference
    body = model_class(sc.model)
    if sc.craft is not None:  # the rigid body's numbers
        physics = [["mass [kg]", sc.craft.mass], ["inertia [kg m^2]", list(sc.craft.inertia)],
                   ["spin rate [rad/s]", sc.craft.spin_rate]]  # fmt: skip
    else:  # a model of its own: its state and its parameters
        fields = ", ".join(f"{f.name} [{f.unit}]" for f in body.state.fields)
        physics = [["state", fields],
                   *([f"{name} [{body.parameters[name].unit}]", list(value) if isinstance(value, tuple) else value]
                     for name, value in sc.parameters)]  # fmt: skip
    return [
        ["model", f"{sc.model} ({body.title})"], ["duration [s]", sc.duration], *physics,
        ["pulses", f"{pulses.count} ({rate})"],
        *([["aerodynamics", f"{sc.aero.model} ({sc.aero.linearization})"]] if "aero" in body.sections else []),
        ["state-time", f"{_formulation(sc)}, {st.elements_per_interval} elements per interval"
                       + (f", continuation {list(st.continuation)}" if "aero" in body.sections else "")
                       + f", {st.linear_solver} solver"],
        ["references", f"SciPy {ref.scipy_method} rtol {ref.scipy_rtol:g}"
                       + (f"; Exudyn {ref.exudyn_integrator} h = {ref.exudyn_step:g} s" if sc.craft is not None
                          else "")],
    ]  # fmt: skip


def _costs(s: ScenarioSummary) -> list:
    rows = []
    for solver, r in s.runs.items():
        info = r.info
        settings = r.message if not r.ok else ", ".join(f"{k}={fmt(v)}" for k, v in info.get("settings", {}).items())
        rows.append([solver, r.status, info.get("wall_time_s", np.nan), info.get("peak_rss_mb", np.nan),
                     info.get("unknowns", "-"), info.get("newton_iterations", "-"),
                     info.get("final_residual", np.nan), settings])  # fmt: skip
    classes = ["pass" if r.ok else "fail" for r in s.runs.values()]
    return [Heading(2, "Runs and costs"), Table.of(COST_COLUMNS, rows, classes), *_warnings(s)]


def _warnings(s: ScenarioSummary) -> list:
    """Each run's warnings (run.json's ``warnings``: a coarse-looking mesh, a restarted continuation),
    shown with the runs: a converged run that warns is read with its warning."""
    rows = [[solver, warning] for solver, r in s.runs.items() for warning in (r.info or {}).get("warnings", [])]
    if not rows:
        return []
    return [Heading(3, "Warnings"), Table.of(("solver", "warning"), rows, ["warn"] * len(rows))]


def _adaptivity(s: ScenarioSummary) -> list:
    """Each run solved to a tolerance: its cycles (elements, unknowns, estimate, seconds); none else."""
    blocks: list = []
    for solver, r in s.runs.items():
        record = (r.info or {}).get("adaptivity")
        if not record:
            continue
        goal = record["goal"].replace("_", " ")
        reached = "reached" if record.get("reached") else "not reached"
        unit = GOALS.get(record["goal"], ("", "m"))[1]
        blocks += [Heading(2, f"Adapted mesh ({solver})"),
                   Paragraph.of(f"Tolerance {record['tolerance']:g} {unit} on the {goal}: {reached} in "
                                f"{len(record['cycles'])} cycles. The estimate is the dual-weighted residual of the "
                                "element polynomials (docs/formulation.md, section 4).")]  # fmt: skip
        rows = [[c["cycle"], c["elements"], c["unknowns"], c["estimate"], c["solve_s"], c["estimate_s"]]
                for c in record["cycles"]]  # fmt: skip
        blocks.append(Table.of(("cycle", "elements", "unknowns", f"estimate [{unit}]", "solve [s]", "estimate [s]"),
                               rows))  # fmt: skip
    return blocks


def _final_state(s: ScenarioSummary) -> list:
    runs = {k: r for k, r in s.runs.items() if r.ok}
    if s.scenario.craft is None:  # a model of its own: its state at the final time
        layout = model_class(s.scenario.model).state
        rows = [[k, *r.y[-1]] for k, r in runs.items()]
        columns = ("solver", *(f"{c}(T) [{u}]" for c, u in zip(layout.columns, layout.units, strict=True)))
        return [Heading(2, "State at the final time"), Table.of(columns, rows)]
    rows = [[k, r.x[-1, 0], r.v[-1, 0], r.speed[-1], r.drag[-1]] for k, r in runs.items()]
    paper = " (paper Fig. 6)" if PAPER_TAG in s.scenario.tags else ""
    return [Heading(2, f"Height at the final time{paper}"),
            Table.of(("solver", "x1(T) [m]", "v1(T) [m/s]", "|v|(T) [m/s]", "drag(T) [N]"), rows)]  # fmt: skip


def _gates(s: ScenarioSummary, target: str, reference: str) -> list:
    blocks: list = [Heading(2, f"CI gates ({target} against {reference})")]
    if not len(s.gates):
        return blocks + [Paragraph.of("No gates are set for this scenario.")]
    rows = [[g.gate, f"{g.quantity} ({g.statistic})", g.value, g.limit, g.status.upper(), g.note]
            for g in s.gates.itertuples()]  # fmt: skip
    classes = [{"pass": "pass", "fail": "fail", "no result": "fail"}.get(g, "") for g in s.gates["status"]]
    return blocks + [Table.of(("gate", "measured as", "value", "limit", "result", "note"), rows, classes)]


def _metrics(s: ScenarioSummary) -> list:
    rows = len(next(iter(s.runs.values())).t) if s.runs else 0
    blocks: list = [Heading(2, "Error metrics"),
                    Paragraph.of(f"Errors at the sampled rows (element boundaries, both limits at pulses, {rows} "
                                 "rows). 'relative' is max error over max |reference value|; t_worst is where the "
                                 "largest error occurs.")]  # fmt: skip
    if len(s.metrics):
        blocks.append(Table.of(tuple(s.metrics.columns), s.metrics.values.tolist()))
    return blocks


def _figures(s: ScenarioSummary) -> list:
    return [Heading(2, "Figures"), *(Figure(path, caption(key, s.scenario)) for key, path in s.figures.items())]
