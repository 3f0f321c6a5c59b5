"""Build the report of one scenario and the suite index from saved runs (no solving)."""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
import pandas as pd

from reports.figures import FIGURES, scenario_figures
from reports.metrics import evaluate_gates, gate_counts, scenario_metrics
from reports.pages import fmt, link, write_page
from reports.solvers import SOLVER_ORDER
from statetime.errors import RunDataError
from statetime.scenario import scenario_from_dict
from statetime.trajectory import Trajectory


def save_scenario(scenario, directory: Path) -> Path:
    """The normalised scenario as JSON, enough to rebuild its report without the source."""
    content = scenario.to_document()
    content["source"] = scenario.source
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / "scenario.json"
    path.write_text(json.dumps(content, indent=2) + "\n")
    return path


def load_saved_scenario(directory: Path):
    path = directory / "scenario.json"
    try:
        content = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise RunDataError(f"{path}: cannot read ({exc})") from None
    source = content.pop("source", str(path))
    return scenario_from_dict(content, source=source)


def load_runs(directory: Path) -> dict[str, Trajectory]:
    runs = {}
    for solver in SOLVER_ORDER:
        if (directory / solver / "run.json").exists():
            runs[solver] = Trajectory.read(directory / solver)
    return runs


def build_scenario_report(directory: Path) -> dict:
    """Metrics, gates, figures and pages of one scenario folder; returns its summary."""
    scenario = load_saved_scenario(directory)
    runs = load_runs(directory)
    metrics = scenario_metrics(runs)
    gates = evaluate_gates(scenario, metrics, runs)
    metrics.to_csv(directory / "metrics.csv", index=False)
    gates.to_csv(directory / "gates.csv", index=False)
    figures = scenario_figures(runs, directory / "figures")
    write_page(directory, "report", f"{scenario.name}: state-time against the references",
               _scenario_blocks(scenario, runs, metrics, gates, figures))  # fmt: skip
    return {"scenario": scenario, "runs": runs, "metrics": metrics, "gates": gates, "figures": figures,
            "directory": directory}  # fmt: skip


def _scenario_blocks(scenario, runs, metrics, gates, figures) -> list:
    sc = scenario
    failed = [s for s, r in runs.items() if not r.ok]
    gate_fail = gate_counts(gates)[1] > 0
    verdict = "FAIL" if failed or gate_fail else "PASS"
    blocks = [
        ("p", f"<span class='verdict-{verdict.lower()}'>{verdict}</span> &mdash; {html.escape(sc.description)}"),
        (
            "p",
            f"Scenario <code>{html.escape(sc.name)}</code>, content hash <code>{sc.content_hash}</code>, "
            f"source <code>{html.escape(sc.source)}</code>, tags: {html.escape(', '.join(sc.tags) or '-')}.",
        ),  # fmt: skip
        ("h", 2, "Key parameters"),
        ("table", ["parameter", "value"], _parameters(sc), None),
        ("h", 2, "Runs and costs"),
        (
            "table",
            [
                "solver",
                "status",
                "wall time [s]",
                "peak memory [MiB]",
                "unknowns",
                "Newton iterations per stage",
                "final residual",
                "settings / message",
            ],
            _costs(runs),
            _status_classes(runs),
        ),  # fmt: skip
        ("h", 2, "Height at the final time (paper Fig. 6)"),
        (
            "table",
            ["solver", "x1(T) [m]", "v1(T) [m/s]", "|v|(T) [m/s]", "drag(T) [N]"],
            [[s, r.x[-1, 0], r.v[-1, 0], r.speed[-1], r.drag[-1]] for s, r in runs.items() if r.ok],
            None,
        ),
        ("h", 2, "CI gates (state-time against SciPy)"),
    ]
    if len(gates):
        rows = [[g.gate, f"{g.quantity} ({g.statistic})", g.value, g.limit, g.status.upper(), g.note]
                for g in gates.itertuples()]  # fmt: skip
        row_classes = [{"pass": "pass", "fail": "fail"}.get(g, "") for g in gates["status"]]
        blocks.append(("table", ["gate", "measured as", "value", "limit", "result", "note"], rows, row_classes))
    else:
        blocks.append(("p", "No gates are set for this scenario."))
    blocks += [("h", 2, "Error metrics"), ("p", "Errors at the sampled rows (element boundaries, both limits at "
               f"pulses, {len(next(iter(runs.values())).t) if runs else 0} rows). 'relative' is max error over "
               "max |reference value|; t_worst is where the largest error occurs.")]  # fmt: skip
    if len(metrics):
        blocks.append(("table", list(metrics.columns), metrics.values.tolist(), None))
    blocks.append(("h", 2, "Figures"))
    for key, path in figures.items():
        blocks.append(("figure", path, FIGURES[key]))
    return blocks


def _parameters(sc) -> list:
    pulses = sc.pulses
    rate = f"{1.0 / np.diff(pulses.times).mean():.4g} Hz" if pulses.count > 1 else "-"
    st, ref = sc.statetime, sc.reference
    return [
        ["duration [s]", sc.duration], ["mass [kg]", sc.craft.mass], ["inertia [kg m^2]", list(sc.craft.inertia)],
        ["spin rate [rad/s]", sc.craft.spin_rate], ["pulses", f"{pulses.count} ({rate})"],
        ["aerodynamics", f"{sc.aero.model} ({sc.aero.linearization})"],
        ["state-time", f"order {st.order}, {st.elements_per_interval} elements per interval, {st.kinematics} "
                       f"kinematics, continuation {list(st.continuation)}, {st.linear_solver} solver"],
        ["references", f"SciPy {ref.scipy_method} rtol {ref.scipy_rtol:g}; Exudyn {ref.exudyn_integrator} "
                       f"h = {ref.exudyn_step:g} s"],
    ]  # fmt: skip


def _costs(runs) -> list:
    rows = []
    for solver, r in runs.items():
        info = r.info
        settings = r.message if not r.ok else ", ".join(f"{k}={fmt(v)}" for k, v in info.get("settings", {}).items())
        rows.append([solver, r.status, info.get("wall_time_s", np.nan), info.get("peak_memory_mb", np.nan),
                     info.get("unknowns", "-"), info.get("newton_iterations", "-"),
                     info.get("final_residual", np.nan), settings])  # fmt: skip
    return rows


def _status_classes(runs) -> list:
    return ["pass" if r.ok else "fail" for r in runs.values()]


def build_index(out: Path, summaries: list[dict], wall_time: float | None = None) -> tuple[Path, Path]:
    """The suite's index page, summary.csv and gates.csv."""
    frames = [s["metrics"].assign(scenario=s["scenario"].name) for s in summaries if len(s["metrics"])]
    if frames:
        pd.concat(frames, ignore_index=True).to_csv(out / "summary.csv", index=False)
    gate_frames = [s["gates"].assign(scenario=s["scenario"].name) for s in summaries if len(s["gates"])]
    if gate_frames:
        pd.concat(gate_frames, ignore_index=True).to_csv(out / "gates.csv", index=False)
    rows, classes = [], []
    for s in summaries:
        name, runs, gates = s["scenario"].name, s["runs"], s["gates"]
        status = ", ".join(f"{k}: {'ok' if r.ok else 'FAILED'}" for k, r in runs.items())
        n_pass, n_fail, n_not_run = gate_counts(gates)
        gate_text = f"{n_pass}/{len(gates)} pass" if len(gates) else "none"
        if n_not_run:
            gate_text += f", {n_not_run} not run"
        worst = _worst(s["metrics"])
        walls = ", ".join(f"{k} {r.info.get('wall_time_s', float('nan')):.1f}" for k, r in runs.items())
        rows.append([link(f"{name}/report.html", name), status, gate_text, worst["height"], worst["velocity"],
                     worst["angular_rate"], walls])  # fmt: skip
        classes.append("fail" if n_fail or any(not r.ok for r in runs.values()) else "pass")
    all_pass = all(c == "pass" for c in classes)
    verdict = "PASS" if all_pass else "FAIL"
    head = f"<span class='verdict-{verdict.lower()}'>{verdict}</span>: {len(summaries)} scenarios"
    if wall_time is not None:
        head += f", suite wall time {wall_time:.1f} s"
    blocks = [
        ("p", head + ". Errors are the state-time solution against SciPy, max over the sampled rows."),
        (
            "table",
            [
                "scenario",
                "solvers",
                "gates",
                "height err [m]",
                "velocity err [m/s]",
                "rate err [rad/s]",
                "wall times [s]",
            ],
            rows,
            classes,
        ),  # fmt: skip
        ("h", 2, "Height against time"),
    ]
    for s in summaries:
        if "height" in s["figures"]:
            blocks.append(("figure", s["figures"]["height"], f"{s['scenario'].name}: height x1 against time"))
    return write_page(out, "index", "statetime suite report", blocks)


def _worst(metrics: pd.DataFrame) -> dict:
    sel = metrics[metrics["pair"] == "statetime-scipy"] if len(metrics) else metrics
    return {q: (float(sel[sel["quantity"] == q]["max_abs"].iloc[0]) if len(sel[sel["quantity"] == q]) else np.nan)
            for q in ("height", "velocity", "angular_rate")}  # fmt: skip
