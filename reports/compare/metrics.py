"""Error metrics between two solutions of one scenario, on common rows.

Every solver reports on ``statetime.sampling.sample_grid`` (both limits at pulses), so runs of
one scenario share their rows and errors are measured where the state-time method claims its
accuracy: at element boundaries. Runs on different rows (another mesh, ``t_eval``) are compared
at one run's rows through the other's continuous solution (:func:`on_common_rows`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from statetime.errors import RunDataError
from statetime.models import model_class
from statetime.models.frames import symmetry_axis_angle
from statetime.results.trajectory import RIGID_FIELDS
from statetime.solvers import comparison_pairs, gate_pair

SAME_TIMES = 1e-9  # s: two trajectories are on the same sample rows if their times agree to this


@dataclass(frozen=True)
class Quantity:
    """One error metric: ``error(target, reference)`` -> (error per row (n,), signed where
    the quantity has a sign; the reference's value per row (n,), the scale of "relative")."""

    unit: str
    description: str
    error: Callable
    symbol: str = ""  # what the figures' axes and the index's columns call it

    def axis_label(self) -> str:
        return f"|{self.symbol} error| [{self.unit}]"

    def column(self) -> str:
        return f"{self.symbol} err [{self.unit}]"


def _norm_error(field):
    def error(target, reference):
        a, b = getattr(target, field), getattr(reference, field)
        return np.linalg.norm(a - b, axis=1), np.linalg.norm(b, axis=1)

    return error


def _transverse_rate(target, reference):
    trans, trans_ref = (np.linalg.norm(tr.omega[:, 1:], axis=1) for tr in (target, reference))
    return trans - trans_ref, trans_ref


def _rotation(target, reference):
    # the angle of the relative rotation C_ref^T C, from its skew part and trace (accurate for small
    # angles, where arccos of the trace alone loses every digit below 1e-8)
    rel = np.swapaxes(reference.dcm, 1, 2) @ target.dcm
    skew = 0.5 * np.stack((rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0], rel[:, 1, 0] - rel[:, 0, 1]), 1)
    cosine = 0.5 * (np.trace(rel, axis1=1, axis2=2) - 1.0)
    return np.arctan2(np.linalg.norm(skew, axis=1), cosine), np.zeros(len(target.t))


def _attitude(target, reference):
    return symmetry_axis_angle(target.dcm, reference.dcm), np.zeros(len(target.t))


# The error metrics: one definition each, used by the report pages, the gates, verify, bench and
# the robustness study. "relative" is max error / max |reference value|.
QUANTITIES: dict[str, Quantity] = {
    "height": Quantity("m", "x1 - x1_ref", lambda a, b: (a.x[:, 0] - b.x[:, 0], b.x[:, 0]), "x1"),
    "position": Quantity("m", "|x - x_ref|", _norm_error("x")),
    "vertical_velocity": Quantity("m/s", "v1 - v1_ref", lambda a, b: (a.v[:, 0] - b.v[:, 0], b.v[:, 0])),
    "velocity": Quantity("m/s", "|v - v_ref|", _norm_error("v"), "v"),
    "drag": Quantity("N", "D - D_ref", lambda a, b: (a.drag - b.drag, b.drag)),
    "angular_rate": Quantity("rad/s", "|omega - omega_ref| (despun)", _norm_error("omega"), "omega"),
    "transverse_rate": Quantity("rad/s", "sqrt(w2^2 + w3^2) - its reference", _transverse_rate),
    "attitude": Quantity("rad", "angle between the symmetry axes d1", _attitude),
    "rotation": Quantity("rad", "angle of the relative rotation C_ref^T C", _rotation),
}
# the headline errors: the figures' error panels, the suite index's columns and the benchmark rows
HEADLINE_QUANTITIES = ("height", "velocity", "angular_rate")
# the nodal errors of the refinement sweeps (statetime verify)
NODAL_QUANTITIES = ("position", "velocity", "rotation", "angular_rate")
# the quantities of the report pages
PAGE_QUANTITIES = ("height", "vertical_velocity", "velocity", "drag", "angular_rate", "transverse_rate", "attitude")
# gate name -> (quantity, statistic) of the gate pair (the gated solver against the gate reference)
GATES = {
    "height": ("height", "max_abs"),
    "velocity": ("velocity", "max_abs"),
    "drag": ("drag", "relative"),
    "angular_rate": ("angular_rate", "max_abs"),
    "attitude": ("attitude", "max_abs"),
}


@dataclass(frozen=True)
class Measures:
    """The error metrics of one model's runs: its quantities (name -> :class:`Quantity`), the headline
    ones (figures' error panels, index columns, benchmark rows), the nodal ones (``statetime verify``),
    the pages' ones, its gates (gate name -> (quantity, statistic)), and the one whose final error matches
    runs of different solvers in the work-precision study (``statetime bench``)."""

    quantities: dict[str, Quantity]
    headline: tuple[str, ...]
    nodal: tuple[str, ...]
    page: tuple[str, ...]
    gates: dict[str, tuple[str, str]]
    matched: str


RIGID_MEASURES = Measures(QUANTITIES, HEADLINE_QUANTITIES, NODAL_QUANTITIES, PAGE_QUANTITIES, GATES, "height")


def _field_error(name: str, size: int):
    def error(target, reference):
        a, b = target.field(name), reference.field(name)
        if size == 1:  # one value: its signed error
            return a[:, 0] - b[:, 0], b[:, 0]
        return np.linalg.norm(a - b, axis=1), np.linalg.norm(b, axis=1)

    return error


@functools.cache
def measures(model: str) -> Measures:
    """The metrics of the model named ``model``: the rigid body's (a state of fields x, v, C, w: the
    quantities above), or one per field of its state, |y_f - y_f_ref| in the field's unit (signed for a
    field of one value), every one of them headline, nodal, on the pages and a gate by the field's name; runs
    are matched on the model's ``matched_field`` (default: its first field)."""
    cls = model_class(model)
    layout = cls.state
    if all(name in {f.name for f in layout.fields} for name in RIGID_FIELDS):
        return RIGID_MEASURES
    per_field = {f.name: Quantity(f.unit, f"{f.name} - {f.name}_ref" if f.size == 1 else f"|{f.name} - {f.name}_ref|",
                                  _field_error(f.name, f.size), f.name) for f in layout.fields}  # fmt: skip
    names = tuple(per_field)
    matched = cls.matched_field or names[0]
    if matched not in per_field:
        raise ValueError(f"model {model!r}: matched_field {matched!r} is not a field of its state {names}")
    return Measures(per_field, names, names, names, {name: (name, "max_abs") for name in names}, matched)


# the rigid body's max-error columns of the work-precision study (the CSVs in docs/bench): quantity -> column
RIGID_ERROR_COLUMNS = {"height": "height_err", "velocity": "velocity_err", "angular_rate": "rate_err"}


def error_columns(model: str) -> dict[str, str]:
    """The work-precision study's max-error columns: headline quantity (:func:`measures`) -> column."""
    known = measures(model)
    return RIGID_ERROR_COLUMNS if known is RIGID_MEASURES else {q: f"{q}_err" for q in known.headline}


def same_rows(a, b) -> bool:
    """Whether two trajectories are sampled on the same rows (times within SAME_TIMES, same sides)."""
    return (len(a.t) == len(b.t) and np.allclose(a.t, b.t, rtol=0, atol=SAME_TIMES)
            and np.array_equal(a.side, b.side))  # fmt: skip


def on_common_rows(target, reference):
    """The two runs on one set of rows. Runs on the same rows are returned as they are; otherwise
    the run that carries its solver's continuous solution (``sol``: a state-time run, or a
    time-marching one solved with ``dense_output=True``) is evaluated at the other's rows (the
    reference at the target's if both do), so that any two runs of one scenario compare, whatever
    their meshes. Raises RunDataError when neither does (interpolating samples would add its own
    error to the comparison)."""
    if same_rows(target, reference):
        return target, reference
    if reference.sol is not None:
        return target, reference.at(target.t, target.side)
    if target.sol is not None:
        return target.at(reference.t, reference.side), reference
    raise RunDataError(f"{target.solver} and {reference.solver} are not sampled at the same times and neither carries "
                       "its continuous solution (a run read from disk does not): solve one of them with "
                       "t_eval=<the other's times> or dense_output=True")  # fmt: skip


def error_series(target, reference, quantities=None) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per quantity (default: the model's page quantities, :func:`measures`): (signed or absolute error
    per row, reference value per row), on the rows of :func:`on_common_rows`. Runs of two models do not
    compare (RunDataError)."""
    if target.model != reference.model:
        raise RunDataError(f"{target.solver} is a run of the model {target.model!r}, {reference.solver} of "
                           f"{reference.model!r}: runs of different models do not compare")  # fmt: skip
    known = measures(target.model)
    target, reference = on_common_rows(target, reference)
    return {name: known.quantities[name].error(target, reference) for name in quantities or known.page}


def error_statistics(target, reference, quantities=None) -> dict[str, dict[str, float]]:
    """Per quantity: max_abs, rms, final (at the final time), relative (max_abs / max |reference|,
    NaN where the reference is identically zero) and t_worst (s)."""
    out = {}
    target, reference = on_common_rows(target, reference)
    for name, (err, ref) in error_series(target, reference, quantities).items():
        abs_err = np.abs(err)
        worst = int(np.argmax(abs_err))
        scale = float(np.max(np.abs(ref)))
        out[name] = {"max_abs": float(abs_err[worst]), "rms": float(np.sqrt(np.mean(abs_err**2))),
                     "final": float(abs_err[-1]), "relative": float(abs_err[worst] / scale) if scale > 0 else np.nan,
                     "t_worst": float(target.t[worst])}  # fmt: skip
    return out


def pair_metrics(target, reference) -> pd.DataFrame:
    """One row per page quantity (:func:`error_statistics`), and a rigid body's orthogonality defect."""
    pair = f"{target.solver}-{reference.solver}"
    known = measures(target.model).quantities
    rows = [{"pair": pair, "quantity": name, "unit": known[name].unit, **stats}
            for name, stats in error_statistics(target, reference).items()]  # fmt: skip
    if not target.rigid:
        return pd.DataFrame(rows)
    rows.append({
        "pair": pair, "quantity": "orth_defect", "unit": "-",
        "max_abs": float(np.max(target.orth_defect)), "rms": float(np.sqrt(np.mean(target.orth_defect**2))),
        "final": float(target.orth_defect[-1]), "relative": np.nan,
        "t_worst": float(target.t[int(np.argmax(target.orth_defect))]),
    })  # fmt: skip
    return pd.DataFrame(rows)


def scenario_metrics(trajectories: dict) -> pd.DataFrame:
    """Metrics for every available pair of converged solvers."""
    frames = [
        pair_metrics(trajectories[a], trajectories[b])
        for a, b in comparison_pairs()
        if a in trajectories and b in trajectories and trajectories[a].ok and trajectories[b].ok
    ]
    columns = ["pair", "quantity", "unit", "max_abs", "rms", "final", "relative", "t_worst"]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=columns)


def evaluate_gates(scenario, metrics: pd.DataFrame, trajectories: dict) -> pd.DataFrame:
    """Each gate of ``[gates]``: the measured value (the gated solver against the gate
    reference: state-time against SciPy), the limit, and a status: "pass", "fail" (over the
    limit), "no result" (a solver it needs failed: the gate fails, the failed run says why) or
    "not run" (a solver it needs was not selected). ``passed`` is status == "pass"."""
    rows = []
    needed = gate_pair()
    pair = "-".join(needed)
    gates = measures(scenario.model).gates
    for gate, limit in scenario.gates.items():
        quantity, statistic = gates[gate]
        sel = metrics[(metrics["pair"] == pair) & (metrics["quantity"] == quantity)]
        value = float(sel[statistic].iloc[0]) if len(sel) else np.nan
        absent = [s for s in needed if s not in trajectories]
        failed = [s for s in needed if s in trajectories and not trajectories[s].ok]
        if failed:
            status, note = "no result", f"{', '.join(failed)} {'has' if len(failed) == 1 else 'have'} no result"
        elif absent:
            status, note = "not run", f"{', '.join(absent)} not selected"
        else:
            status, note = ("pass" if len(sel) and np.isfinite(value) and value <= limit else "fail"), ""
        rows.append({"gate": gate, "quantity": quantity, "statistic": statistic, "value": value, "limit": limit,
                     "status": status, "passed": status == "pass", "note": note})  # fmt: skip
    columns = ["gate", "quantity", "statistic", "value", "limit", "status", "passed", "note"]
    return pd.DataFrame(rows, columns=columns)


PASS, FAIL, INCOMPLETE, NO_GATES = "PASS", "FAIL", "INCOMPLETE", "NO GATES"


def verdict(failed_runs: bool, gates: pd.DataFrame) -> str:
    """A scenario's verdict: FAIL (a run failed or a gate failed), INCOMPLETE (a gate could not
    be evaluated: the solver it needs was not run — not a pass), NO GATES (the scenario has none
    and every run converged) or PASS."""
    passed, failed, not_run = gate_counts(gates)
    if failed_runs or failed:
        return FAIL
    if not_run:
        return INCOMPLETE
    return PASS if passed else NO_GATES


def suite_verdict(verdicts) -> str:
    """The worst of the scenarios' verdicts (FAIL > INCOMPLETE > PASS; NO GATES counts as passed)."""
    verdicts = list(verdicts)
    for word in (FAIL, INCOMPLETE):
        if word in verdicts:
            return word
    return PASS if PASS in verdicts else NO_GATES


def gate_counts(gates: pd.DataFrame) -> tuple[int, int, int]:
    """(passed, failed, not run) gates of one scenario; a gate without a result has failed."""
    if not len(gates):
        return 0, 0, 0
    status = gates["status"]
    failed = int(status.isin(("fail", "no result")).sum())
    return int((status == "pass").sum()), failed, int((status == "not run").sum())
