"""The paper's robustness claim, measured: ``statetime bench SCENARIO --study robustness``.

The seed paper says its continuation Newton "was tested for fairly random initial guesses"
and needed 2-3 iterations per stage, never more than 5. This study draws ``count`` random
lightcraft flights around the given scenario's craft and aerodynamics, within RANGES, each
solved by the state-time solver from its initial guess plus a random perturbation, and
reports the share that converge, the Newton iterations per continuation stage (histogram)
and the worst cases. Every converged result has passed the a-posteriori checks of
``statetime.results.checks`` (the solver template runs them): a result that fails them counts as
not converged, with its status.

Each case is drawn from its own generator, ``numpy.random.default_rng([seed, index])``: a
case can be rerun alone, and the study is the same on any number of processes.
"""

from __future__ import annotations

import contextlib
import math
import os
import time

import numpy as np
import pandas as pd

from statetime.fem.formulation import formulation
from statetime.models.frames import dcm_from_tilt
from statetime.models.rigid_body.analytic import transverse_rate
from statetime.models.rigid_body.checks import MAX_PHASE_ERROR
from statetime.reports.compare.metrics import error_statistics
from statetime.results.trajectory import Trajectory
from statetime.running.parallel import require_executor, task_pool, worker_count
from statetime.running.workers import WorkerLost, imap_unordered
from statetime.scenario.load import scenario_from_dict
from statetime.solvers import get_solver

# The documented ranges of the study (uniform draws). Impulses per pulse: thrust G1 as a
# multiple of the hover impulse m g / rate; side G2, G3 as a fraction of G1; pitching H2, H3
# in N m s (the bundled Type 200 uses 3e-5: about 0.35 rad/s of transverse rate per pulse).
RANGES = {
    "spin_rate": (0.0, 1200.0),  # rad/s
    "tilt_deg": (0.0, 10.0),
    "pulse_rate": (5.0, 50.0),  # Hz
    "thrust_per_hover": (0.0, 2.0),
    "side_fraction": (-0.05, 0.05),
    "pitching_impulse": (-5e-5, 5e-5),  # N m s
    "duration": (0.5, 5.0),  # s
    # Perturbation of the initial guess, in Newton's column scales (x in v_ref T, q in w_ref T,
    # C in 1). Narrowed from 5e-2 (scripts/guess_noise_study.py, the first 30 cases, 26 inside the
    # model): at a fixed 0 / 1e-5 / 1e-4 / 3e-4 / 1e-3 the share converged is 100 / 100 / 88 / 73
    # / 54 %, every failure in stage 0 (aero scale 0, which no shorter continuation step can help).
    "guess_noise": (0.0, 1e-5),
}
ORDERS = (1, 2, 3)
# The mesh of each case: the elements that bring the accumulated phase error that the checks
# estimate to TARGET_PHASE_ERROR (a third of the checks' bound), at least MIN_PER_INTERVAL per
# pulse interval. A case draws its order among those that need at most MAX_ELEMENTS: with k = 1
# this excludes the fast-spinning long flights (precession angle |lambda| T above ~800 rad),
# with k = 2 those above ~5,300 rad; k = 3 resolves every case of RANGES.
TARGET_PHASE_ERROR = MAX_PHASE_ERROR / 3
MIN_PER_INTERVAL = 4
MAX_ELEMENTS = 12_000
PAPER_MAX_ITERATIONS = 5
# Each case is also solved by the reference, SciPy's DOP853 compiled (the fastest marcher: the same
# steps and states as SciPy's to round-off, 20x faster): a flight that the reference finds outside the
# aerodynamic model's range is outside the study (reported, not counted); the others give the
# state-time height error.
REFERENCE, REFERENCE_RTOL = "dop853", 1e-9


def elements_needed(order: int, angle: float) -> int:
    """Elements that carry a rotation of ``angle`` rad with TARGET_PHASE_ERROR accumulated
    phase error with the paper's cG(k) (its ``phase_error``: N c (angle / N)^(2k+1))."""
    if angle <= 0:
        return 1
    cg = formulation("cg")
    power = cg.error_power(order)
    return math.ceil(
        (cg.error_constants[order] / TARGET_PHASE_ERROR) ** (1 / (power - 1)) * angle ** (power / (power - 1))
    )


def draw_case(base, seed: int, index: int, ranges: dict | None = None) -> tuple[dict, dict]:
    """The scenario document and the solver options of case ``index`` (``ranges`` overrides
    entries of RANGES)."""
    rng = np.random.default_rng([seed, index])
    ranges = {**RANGES, **(ranges or {})}

    def u(key):
        lo, hi = ranges[key]
        return float(rng.uniform(lo, hi))

    spin, tilt, rate, duration = u("spin_rate"), u("tilt_deg"), u("pulse_rate"), u("duration")
    doc = base.to_document()
    craft = doc["craft"]
    hover = craft["mass"] * doc["environment"]["gravity"] / rate
    thrust = u("thrust_per_hover") * hover
    doc.update(name=f"robustness-{seed}-{index}", duration=duration, description="", tags=[])
    doc.pop("gates", None)
    craft["spin_rate"] = spin
    doc["initial"]["dcm"] = dcm_from_tilt(tilt).tolist()
    start = float(rng.uniform(0.0, 1.0)) / rate + 1e-3
    count = int(math.floor((duration - start) * rate - 1e-9)) + 1
    doc["pulses"] = {"start": start, "rate": rate, "count": count,
                     "linear_impulse": [thrust, u("side_fraction") * thrust, u("side_fraction") * thrust],
                     "angular_impulse": [0.0, u("pitching_impulse"), u("pitching_impulse")]}  # fmt: skip
    angle = abs(transverse_rate(0.0, np.asarray(craft["inertia"]), spin)) * duration
    orders = [k for k in ORDERS if max(elements_needed(k, angle), MIN_PER_INTERVAL * (count + 1)) <= MAX_ELEMENTS]
    order = int(rng.choice(orders))
    per_interval = max(MIN_PER_INTERVAL, math.ceil(elements_needed(order, angle) / (count + 1)))
    # a base with mesh sequencing keeps it, scaled to the case's mesh (the same ratios, each level
    # at least one element and coarser than the next)
    base_per_interval = doc["statetime"].get("elements_per_interval", per_interval)
    scaled = {max(1, round(m * per_interval / base_per_interval)) for m in doc["statetime"].get("mesh_sequence", [])}
    doc["statetime"].update(order=order, elements_per_interval=per_interval,
                            mesh_sequence=sorted(m for m in scaled if m < per_interval))  # fmt: skip
    doc["aero"]["linearization"] = str(rng.choice(["exact", "sliding"]))
    doc["output"] = {"sample": "nodes"}
    options = {"guess_noise": u("guess_noise"), "guess_seed": int(rng.integers(2**31)), "threads": 1}
    return doc, options


def _solve_case(args) -> dict:
    base_document, source, seed, index, ranges = args
    base = scenario_from_dict(base_document, source=source)
    doc, options = draw_case(base, seed, index, ranges)
    scenario = scenario_from_dict(doc, source=f"{source} (robustness case {index})")
    reference = get_solver(REFERENCE).solve(scenario, rtol=REFERENCE_RTOL)
    started = time.perf_counter()
    if reference.ok:
        traj = get_solver("statetime").solve(scenario, **options)
    else:  # outside the study: not solved (a stalled continuation costs up to MAX_STAGES stages)
        traj = Trajectory.failed("statetime", f"not solved: the reference says {reference.status}")
    wall = time.perf_counter() - started
    info = traj.info
    height_error = (error_statistics(traj, reference, ("height",))["height"]["max_abs"] if traj.ok and reference.ok
                    else np.nan)  # fmt: skip
    stages = [s for s in info.get("stages", []) if s.get("converged")]
    iterations = [int(s["iterations"]) for s in stages]
    scales = [float(s["aero_scale"]) for s in stages]
    st, pulses = scenario.statetime, scenario.pulses
    return {
        "case": index, "status": traj.status, "reference": reference.status, "order": st.order,
        "elements": info.get("elements", np.nan),
        "spin_rate": scenario.craft.spin_rate, "duration": scenario.duration, "pulses": pulses.count,
        "pulse_rate": 1.0 / np.diff(pulses.times).mean() if pulses.count > 1 else np.nan,
        "thrust_impulse": pulses.linear_impulse[0][0] if pulses.count else 0.0,
        "linearization": scenario.aero.linearization, "guess_noise": options["guess_noise"],
        "iterations": " ".join(map(str, iterations)), "max_iterations": max(iterations, default=np.nan),
        "scales": " ".join(f"{c:g}" for c in scales),
        "stages": len(info.get("stages", [])), "wall_s": wall, "height_error": height_error,
        "message": traj.message[:200],
    }  # fmt: skip


def robustness(base, *, count: int = 500, seed: int = 1, jobs: int | None = None,
               ranges: dict | None = None, executor: str = "processes") -> pd.DataFrame:  # fmt: skip
    """Solve ``count`` random cases around ``base`` (``ranges``: overrides of RANGES); one row
    per case, in case order. ``executor``: local processes (``jobs``) or the ranks of an MPI
    launch (statetime.running.parallel.task_pool)."""
    require_executor(executor)
    jobs = jobs or os.cpu_count() or 1
    tasks = [(base.to_document(), base.source, seed, i, ranges) for i in range(count)]
    if jobs == 1 and executor == "processes":
        rows = [_solve_case(task) for task in tasks]
    elif executor == "processes":
        rows = [None] * len(tasks)
        with contextlib.closing(imap_unordered(_solve_case, tasks, worker_count(jobs, len(tasks)))) as finished:
            for index, row in finished:  # a case whose worker died is a failed case, not a broken study
                rows[index] = {"case": index, "status": "failed", "message": row.reason} if isinstance(
                    row, WorkerLost) else row  # fmt: skip
    else:
        pool, _ = task_pool(worker_count(jobs, len(tasks)), executor)
        with pool:
            rows = list(pool.map(_solve_case, tasks, chunksize=4))
    return pd.DataFrame(rows)


def summarise(frame: pd.DataFrame) -> dict:
    """Share converged among the cases whose reference flight stays inside the model, iteration
    histograms per continuation stage (by aerodynamic scale), worst cases (failures first, then
    the most iterations in a stage); ``staged``: the converged cases that had continuation stages
    (none when the flights were marched)."""
    inside = frame[frame["reference"] == "converged"]
    ok = inside[inside["status"] == "converged"]
    per_stage: dict[float, dict[int, int]] = {}
    for iterations, scales in zip(ok["iterations"], ok["scales"], strict=True):
        for value, scale in zip(iterations.split(), scales.split(), strict=True):
            counts = per_stage.setdefault(float(scale), {})
            counts[int(value)] = counts.get(int(value), 0) + 1
    failed = inside[inside["status"] != "converged"]
    worst = pd.concat([failed, ok.sort_values("max_iterations", ascending=False)]).head(8)
    return {
        "cases": len(frame),
        "outside_model": int((frame["reference"] != "converged").sum()),
        "counted": len(inside),
        "converged": len(ok),
        "share_converged": len(ok) / max(len(inside), 1),
        "statuses": {str(k): int(v) for k, v in inside["status"].value_counts().items()},
        # a march (strategy = "sweep") has windows, not continuation stages: none of these counts applies
        "staged": int((ok["stages"] > 0).sum()),
        "within_paper_bound": int((ok["max_iterations"] <= PAPER_MAX_ITERATIONS).sum()),
        "adapted": int((ok["stages"] > ok["scales"].str.split().str.len()).sum()),
        "histogram": {scale: dict(sorted(counts.items())) for scale, counts in sorted(per_stage.items())},
        "worst_height_error": float(ok["height_error"].max()) if len(ok) else np.nan,
        "ranges": RANGES,
        "worst": worst,
    }
