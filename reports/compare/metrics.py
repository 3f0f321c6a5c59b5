"""Error metrics between two solutions of one scenario, on the same sample rows.

Both trajectories must be sampled on the same grid (every solver reports on
``statetime.sampling.sample_grid``, both limits at pulses), so errors are measured where
the state-time method claims its accuracy: at element boundaries.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from statetime.errors import RunDataError
from statetime.frames import symmetry_axis_angle
from statetime.solvers import comparison_pairs, gate_pair

SAME_TIMES = 1e-9  # s: two trajectories are on the same sample rows if their times agree to this
# quantity -> (unit, description); "relative" is max error / max |reference value|
QUANTITIES = {
    "height": ("m", "x1"),
    "vertical_velocity": ("m/s", "v1"),
    "velocity": ("m/s", "|v - v_ref|"),
    "drag": ("N", "D"),
    "angular_rate": ("rad/s", "|omega - omega_ref| (despun)"),
    "transverse_rate": ("rad/s", "sqrt(w2^2 + w3^2)"),
    "attitude": ("rad", "angle between symmetry axes d1"),
}
# gate name -> (quantity, statistic) of the gate pair (the gated solver against the gate reference)
GATES = {
    "height": ("height", "max_abs"),
    "velocity": ("velocity", "max_abs"),
    "drag": ("drag", "relative"),
    "angular_rate": ("angular_rate", "max_abs"),
    "attitude": ("attitude", "max_abs"),
}


def error_series(target, reference) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per quantity: (signed or absolute error per row, reference value per row)."""
    if len(target.t) != len(reference.t) or not np.allclose(target.t, reference.t, rtol=0, atol=SAME_TIMES):
        raise RunDataError(f"{target.solver} and {reference.solver} are not sampled at the same times")
    trans = np.linalg.norm(target.omega[:, 1:], axis=1)
    trans_ref = np.linalg.norm(reference.omega[:, 1:], axis=1)
    return {
        "height": (target.x[:, 0] - reference.x[:, 0], reference.x[:, 0]),
        "vertical_velocity": (target.v[:, 0] - reference.v[:, 0], reference.v[:, 0]),
        "velocity": (np.linalg.norm(target.v - reference.v, axis=1), np.linalg.norm(reference.v, axis=1)),
        "drag": (target.drag - reference.drag, reference.drag),
        "angular_rate": (
            np.linalg.norm(target.omega - reference.omega, axis=1),
            np.linalg.norm(reference.omega, axis=1),
        ),  # fmt: skip
        "transverse_rate": (trans - trans_ref, trans_ref),
        "attitude": (symmetry_axis_angle(target.dcm, reference.dcm), np.zeros(len(target.t))),
    }


def pair_metrics(target, reference) -> pd.DataFrame:
    """One row per quantity: max_abs, rms, final (error at the final time), relative
    (max_abs / max |reference|, NaN where the reference is identically zero), t_worst."""
    rows = []
    for quantity, (err, ref) in error_series(target, reference).items():
        abs_err = np.abs(err)
        worst = int(np.argmax(abs_err))
        scale = float(np.max(np.abs(ref)))
        rows.append({
            "pair": f"{target.solver}-{reference.solver}", "quantity": quantity, "unit": QUANTITIES[quantity][0],
            "max_abs": float(abs_err[worst]), "rms": float(np.sqrt(np.mean(abs_err**2))),
            "final": float(abs_err[-1]), "relative": float(abs_err[worst] / scale) if scale > 0 else np.nan,
            "t_worst": float(target.t[worst]),
        })  # fmt: skip
    rows.append({
        "pair": f"{target.solver}-{reference.solver}", "quantity": "orth_defect", "unit": "-",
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
    for gate, limit in scenario.gates.items():
        quantity, statistic = GATES[gate]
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


def gate_counts(gates: pd.DataFrame) -> tuple[int, int, int]:
    """(passed, failed, not run) gates of one scenario; a gate without a result has failed."""
    if not len(gates):
        return 0, 0, 0
    status = gates["status"]
    failed = int(status.isin(("fail", "no result")).sum())
    return int((status == "pass").sum()), failed, int((status == "not run").sum())
