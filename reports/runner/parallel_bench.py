"""``statetime bench SCENARIO --study parallel --ranks 1 2 4 8``: parallel in time, measured
and projected.

Measured (one after the other, on this machine): the distributed whole-flight Newton and
Parareal under ``mpiexec -n P`` for each P (wall, peak memory per rank, the time each rank
spends in assembly, the propagator sweep, the interface, the second sweep, the residual and
the ghost exchange; agreement with the serial solve); the serial baselines in one process
(the whole-flight Newton, the march, SciPy at a tolerance at least as accurate in height as
the state-time mesh); the link (mpi4py ping-pong: latency and bandwidth). Runs with P above
the core count share cores: they check correctness, their times are not scaling.

Projected (:func:`project`): a critical-path model built from those per-element costs and
message costs, for P = 10 ... 10^5, for both methods, against the march (the honest serial
baseline) and SciPy.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

from statetime.fem.distributed import active_interface
from statetime.fem.formulation import formulation
from statetime.reference.marching import IntervalIntegrator, ScipyStepper
from statetime.reference.parareal import COARSE_RTOL
from statetime.results.trajectory import Trajectory
from statetime.running.budget import unlimited
from statetime.scenario.load import load_scenario
from statetime.solvers import get_solver

SCIPY_MATCHED_RTOL = 1e-7  # height error 2.6e-9 m on type200-3s, 1e-8 m at 15 s: below the state-time meshes'
PROJECTED = (10, 100, 1_000, 10_000, 100_000)
FLOP_S = 2e-9  # s per multiply-add in the interface products, measured below and kept if faster


def _mpirun(ranks: int, path: Path, solver: str, out: Path) -> dict:
    binary = Path(sys.executable).parent
    cmd = [str(binary / "mpiexec"), "-n", str(ranks), str(binary / "statetime"), "run", str(path), "--solver", solver,
           "--out", str(out)]  # fmt: skip
    if ranks == 1:
        cmd = cmd[3:]
    started = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    record = json.loads((out / "run.json").read_text()) if (out / "run.json").exists() else {}
    record["process_wall_s"] = time.perf_counter() - started
    record["returncode"] = done.returncode
    return record


def link() -> dict:
    """Latency and bandwidth between two ranks of this machine (statetime.running.parallel)."""
    binary = Path(sys.executable).parent
    done = subprocess.run([str(binary / "mpiexec"), "-n", "2", sys.executable, "-m", "statetime.running.parallel"],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def _agreement(a: Trajectory, b: Trajectory) -> float:
    worst = 0.0
    for name in ("x", "v", "omega", "dcm"):
        x, y = getattr(a, name), getattr(b, name)
        worst = max(worst, float(np.max(np.abs(x - y))) / max(float(np.max(np.abs(x))), 1e-12))
    return worst


def _stage_counts(record: dict) -> tuple[int, int]:
    """(linear solves, residual evaluations) of a whole-flight run, from its stages."""
    stages = record.get("stages", [])
    return sum(s["iterations"] for s in stages), sum(len(s["residuals"]) for s in stages)


INTERFACES = ("pipeline", "propagator", "prefix")  # [statetime] slab_interface: each is measured at every P > 1


def _with_interface(scenario, interface: str, folder: Path) -> Path:
    """``scenario`` as a self-contained TOML file (pulses inline) with ``slab_interface`` set."""
    import tomli_w

    document = scenario.to_document()
    document["statetime"]["slab_interface"] = interface
    path = folder / f"{scenario.name}-{interface}.toml"
    path.write_text(tomli_w.dumps(document))
    return path


def measure(path: Path, ranks: list[int]) -> tuple[pd.DataFrame, dict]:
    """One row per (method, interface, P); and the serial baselines and link."""
    scenario = load_scenario(path)
    cores = os.cpu_count() or 1
    baselines = {}
    for label, solver, options in (("newton", "statetime", {}), ("sweep", "statetime", {"strategy": "sweep"}),
                                   ("scipy", "scipy", {"rtol": SCIPY_MATCHED_RTOL}),
                                   ("fastest", "dop853", {"rtol": SCIPY_MATCHED_RTOL}),
                                   ("fine", "scipy", {})):  # fmt: skip
        started = time.perf_counter()
        traj = get_solver(solver).solve(scenario, throw=True, **options)
        baselines[label] = {"wall_s": time.perf_counter() - started, "trajectory": traj}
    coarse = IntervalIntegrator(scenario, ScipyStepper("DOP853"), COARSE_RTOL, unlimited("coarse", scenario.duration))
    started = time.perf_counter()
    coarse.run(coarse.body.initial_state(), 0, scenario.pulses.count + 1)
    baselines["coarse"] = {"wall_s": time.perf_counter() - started}
    reference = baselines["newton"]["trajectory"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        files = {interface: _with_interface(scenario, interface, Path(tmp)) for interface in INTERFACES}
        runs = [
            ("statetime", "-" if p == 1 else interface, p)
            for p in ranks
            for interface in (INTERFACES[:1] if p == 1 else INTERFACES)
        ]
        runs += [("parareal", "-", p) for p in ranks if p > 1]
        for method, interface, p in runs:
            out = Path(tmp) / f"{method}-{interface}-{p}"
            record = _mpirun(p, files.get(interface, path) if method == "statetime" else path, method, out)
            ok = record.get("status") == "converged"
            traj = Trajectory.read(out) if ok else None
            against = reference if method == "statetime" else baselines["fine"]["trajectory"]
            per_rank = record.get("distributed", {}).get("per_rank", [])
            solves, evaluations = _stage_counts(record)
            rows.append({
                    "method": method, "interface": interface, "ranks": p, "status": record.get("status", "no result"),
                    "timing": "scaling" if p <= cores else "correctness only (oversubscribed)",
                    "wall_s": record.get("wall_time_s", np.nan), "process_wall_s": record["process_wall_s"],
                    "peak_rss_mb_per_rank": max((r["peak_rss_mb"] for r in per_rank), default=record.get(
                        "peak_rss_mb", np.nan)),
                    "agreement": _agreement(against, traj) if ok else np.nan,
                    "newton_solves": solves, "residual_evaluations": evaluations,
                    "parareal_iterations": record.get("parareal_iterations", np.nan),
                    "interface_at_end": record.get("distributed", {}).get("interface_at_end", interface),
                    "prefix_amplification": record.get("distributed", {}).get("prefix_amplification", np.nan),
                    "per_rank": json.dumps(per_rank),
                })  # fmt: skip
    post = reference.info.get("breakdown", {}).get("sampling_s", 0.0)
    baselines = {k: {"wall_s": v["wall_s"]} for k, v in baselines.items()}
    baselines["post_s"] = post
    baselines["link"] = link()
    baselines["elements"] = int(reference.info["elements"])
    baselines["order"] = scenario.statetime.order
    layout = formulation(scenario.statetime.formulation)
    baselines["node_size"] = layout.node_size
    baselines["stride"] = layout.stride(scenario.statetime.order)
    # the part of the slab interface that the slabs exchange and compose (SlabSweep's n_a)
    baselines["interface_size"] = len(
        active_interface(layout.node_size, baselines["stride"], layout.shared_rows, layout.sliding_size)
    )
    baselines["intervals"] = scenario.pulses.count + 1
    baselines["flop_s"] = _flop_time()
    frame = pd.DataFrame(rows)
    baselines["parareal_iterations"] = float(frame.loc[frame["method"] == "parareal", "parareal_iterations"].max())
    return frame, baselines


def _rank_costs(frame: pd.DataFrame, interface: str) -> tuple[pd.Series, dict, int]:
    """The 2-rank distributed run with ``interface``: its row, its rank 1's record, rank 1's elements."""
    row = frame[(frame["method"] == "statetime") & (frame["ranks"] == 2) & (frame["interface"] == interface)].iloc[0]
    rank1 = json.loads(row["per_rank"])[1]
    return row, rank1, rank1["slab"][1] - rank1["slab"][0]


def per_element_costs(frame: pd.DataFrame) -> dict:
    """Seconds per element and Newton step on a rank with an incoming interface (rank 1 of the
    2-rank runs): with the propagator form, assembly (kernels + block LU), the (1 + n_z)-column
    propagator sweep and the second sweep; with the pipeline, assembly and the single sweep;
    the residual (per evaluation)."""
    row, rank1, elements = _rank_costs(frame, "propagator")
    sec, solves, evaluations = rank1["seconds"], row["newton_solves"], row["residual_evaluations"]
    pipe_row, pipe, pipe_elements = _rank_costs(frame, "pipeline")
    per_pipe_step = pipe_elements * pipe_row["newton_solves"]
    return {"assembly": sec["assembly"] / (elements * solves), "columns": sec["sweep"] / (elements * solves),
            "second": sec["second_sweep"] / (elements * solves), "residual": sec["residual"] / (elements * evaluations),
            "pipeline_assembly": pipe["seconds"]["assembly"] / per_pipe_step,
            "single": pipe["seconds"]["sweep"] / per_pipe_step,
            "exchange_s": sec["exchange"] / max(evaluations + solves, 1), "solves": int(solves),
            "evaluations": int(evaluations), "propagator_norm": rank1["propagator_norm_max"]}  # fmt: skip


VARIANTS = {
    "propagator": "state-time (root recurrence, as built)",
    "pipeline": "state-time (pipeline)",
    "prefix": "state-time (parallel prefix)",
}


def model_checks(frame: pd.DataFrame, costs: dict, baselines: dict) -> dict:
    """The model against the measurements: its wall time at P = 2 against each 2-rank run
    (``wall_ratio`` = predicted / measured), and its per-rank compute terms (assembly, sweeps,
    residuals, from the per-element costs) against the CPU time every rank spent in those parts
    at each measured P > 2 (oversubscribed runs measure CPU time, not speed; a rank waiting in
    MPI may spin, so its waits are not counted): the largest relative deviation per (interface, P)."""
    checks: dict = {"p2": {}, "cpu": {}}
    predicted = project(costs, baselines, ranks=(2,)).set_index("method")["wall_s"]
    for interface, variant in VARIANTS.items():
        row = frame[(frame["method"] == "statetime") & (frame["ranks"] == 2) & (frame["interface"] == interface)]
        if len(row) and row["status"].iloc[0] == "converged":
            measured = float(row["wall_s"].iloc[0])
            checks["p2"][interface] = {"predicted_s": float(predicted[variant]), "measured_s": measured,
                                       "wall_ratio": float(predicted[variant]) / measured}  # fmt: skip
        for _, run in frame[(frame["method"] == "statetime") & (frame["interface"] == interface)
                            & (frame["ranks"] > 2)].iterrows():  # fmt: skip
            if run["status"] != "converged":
                continue
            deviations = []
            for p, rank in enumerate(json.loads(run["per_rank"])):
                n = rank["slab"][1] - rank["slab"][0]
                if interface == "pipeline" or run.get("interface_at_end") == "pipeline":
                    step = costs["pipeline_assembly"] + costs["single"]
                else:  # the propagator columns on every rank but the first: the root recurrence and the prefix
                    step = costs["assembly"] + (costs["single"] if p == 0 else costs["columns"] + costs["second"])
                model = n * (run["newton_solves"] * step + run["residual_evaluations"] * costs["residual"])
                cpu = rank["cpu_seconds"]
                measured = cpu["assembly"] + cpu["sweep"] + cpu["second_sweep"] + cpu["residual"]
                deviations.append(model / measured - 1.0)
            checks["cpu"][f"{interface}, P = {run['ranks']}"] = {
                "worst_relative_deviation": float(max(deviations, key=abs)),
                "per_rank": [round(d, 3) for d in deviations]}  # fmt: skip
    return checks


def _flop_time() -> float:
    a = np.random.default_rng(0).standard_normal((47, 47))
    started = time.perf_counter()
    for _ in range(2000):
        a @ a
    return max(min((time.perf_counter() - started) / 2000 / 47**3, FLOP_S), 1e-12)


def project(costs: dict, baselines: dict, ranks=PROJECTED) -> pd.DataFrame:
    """The critical path of one distributed solve at P ranks (see the module docstring):

    T(P) = S [ (n_e/P)(c_asm + c_col + c_2nd) + T_iface(P) + 2 T_red(P) ]
           + E [ (n_e/P) c_res + T_exch + T_red(P) ] + T_post

    (the pipeline: S [ (n_e/P) c_asm + n_e c_single + (P - 1)(alpha + 8 n_z / beta) + 2 T_red(P) ]
    + the same E and T_post terms)

    with S Newton solves and E residual evaluations (measured), T_red = t_red log2 P (an allreduce
    by recursive doubling, t_red the allreduce measured on 2 ranks; 2 alpha where a study did not
    measure it), T_exch = alpha + 2 (k + 1) n_s 8 B / beta, T_post the sampling and recovery
    (measured serially, spread over the slabs: / P) and the gathering of the nodal solution and
    the sampled rows by every rank ((n_s s n_e + 18 n_rows) 8 B / beta, s the mesh's node stride), and
    the interface either as built (rank 0 receives P propagators and runs the recurrence: (P - 1)
    (8 n_z^2 / beta + 2 n_z^2 flops) + 2 alpha log2 P) or as a parallel prefix (an inclusive scan:
    log2 P rounds of one exchange of a (Phi, a) pair and one composition, then one exchange of a
    vector: log2 P (t_x + 8 (n_z^2 + n_z) / beta + 2 n_z^3 flops) + t_x + 8 n_z / beta, t_x the
    Sendrecv exchange measured on 2 ranks; its failure flag and growth reach every rank in one of
    the solve's two reductions). Slabs need at least
    2 elements: P is capped at n_e / 2. Parareal: T(P) = (K + 1) T_G + (K + 1) T_F / P with
    the measured coarse and fine times and K, the largest K measured (held beyond). Every
    input is a measurement in ``costs`` and ``baselines``: the projection is reproducible.
    """
    latency, bandwidth = baselines["link"]["latency_s"], baselines["link"]["bandwidth_bytes_per_s"]
    # an allreduce of a few doubles by recursive doubling: log2 P exchanges, each as long as the one measured
    # on 2 ranks (studies measured before it was: 2 alpha per level, a reduce and a broadcast); a prefix
    # round is one Sendrecv exchange
    per_level = baselines["link"].get("allreduce_s", 2 * latency)
    exchange_latency = baselines["link"].get("sendrecv_s", latency)
    n_e, k = baselines["elements"], baselines["order"]
    n_z = baselines.get("interface_size", 15 * k + 17)  # studies measured before it was recorded: cG's
    node_size, stride = baselines.get("node_size", 15), baselines.get("stride", k)
    flop = baselines["flop_s"]
    solves, evaluations = costs["solves"], costs["evaluations"]
    per_step = costs["assembly"] + costs["columns"] + costs["second"]
    intervals = baselines.get("intervals", 1)
    k_para = baselines["parareal_iterations"]
    rows = []
    for p in ranks:
        usable = min(p, n_e // 2)
        log_p = math.log2(max(usable, 1))
        reduce = per_level * log_p
        exchange = latency + 2 * (k + 1) * node_size * 8 / bandwidth
        root = (usable - 1) * (8 * n_z**2 / bandwidth + 2 * n_z**2 * flop) + 2 * latency * log_p
        prefix = (log_p * (exchange_latency + 8 * (n_z**2 + n_z) / bandwidth + 2 * n_z**3 * flop) + exchange_latency
                  + 8 * n_z / bandwidth)  # fmt: skip
        # sampling and recovery are spread over the slabs (fem/solver.py: sample_slabs); every rank
        # gathers the nodal solution and the sampled rows (18 values each)
        post = (
            baselines.get("post_s", 0.0) / usable + (node_size * stride * n_e + 18 * (n_e + intervals)) * 8 / bandwidth
        )
        local = solves * (n_e / usable) * per_step + evaluations * ((n_e / usable) * costs["residual"] + exchange
                                                                     + reduce)  # fmt: skip
        for variant, interface in ((VARIANTS["propagator"], root), ("state-time (parallel prefix)", prefix)):
            wall = local + solves * (interface + 2 * reduce) + post
            rows.append({"method": variant, "ranks": p, "usable_ranks": usable, "wall_s": wall})
        # the pipeline: assembly in parallel, every element's single sweep on the critical path, and
        # one interface message per slab boundary
        pipe_step = (
            (n_e / usable) * costs["pipeline_assembly"]
            + n_e * costs["single"]
            + (usable - 1) * (latency + 8 * n_z / bandwidth)
        )
        residuals = evaluations * ((n_e / usable) * costs["residual"] + exchange + reduce)
        wall = solves * (pipe_step + 2 * reduce) + residuals + post
        rows.append({"method": VARIANTS["pipeline"], "ranks": p, "usable_ranks": usable, "wall_s": wall})
        wall = (k_para + 1) * baselines["coarse"]["wall_s"] + (k_para + 1) * baselines["fine"]["wall_s"] / p
        rows.append({"method": f"Parareal (K = {k_para:g})", "ranks": p, "usable_ranks": p, "wall_s": wall})
    out = pd.DataFrame(rows)
    out["speedup_vs_sweep"] = baselines["sweep"]["wall_s"] / out["wall_s"]
    out["speedup_vs_scipy"] = baselines["scipy"]["wall_s"] / out["wall_s"]
    # the fastest serial marcher: SciPy's DOP853 compiled, at the same tolerance
    out["speedup_vs_fastest"] = baselines["fastest"]["wall_s"] / out["wall_s"]
    return out


def break_even(costs: dict, baselines: dict, column: str) -> dict:
    """Smallest P (searched over 2 .. 10^6) at which each method beats the baseline."""
    grid = np.unique(np.round(np.logspace(0.3, 6, 200)).astype(int))
    dense = project(costs, baselines, ranks=grid)
    found = {}
    for method, part in dense.groupby("method"):
        wins = part[part[column] > 1.0]
        found[method] = int(wins["ranks"].iloc[0]) if len(wins) else None
    return found


def parallel_study(path: Path, ranks: list[int]) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    frame, baselines = measure(path, ranks)
    costs = per_element_costs(frame)
    model = project(costs, baselines)
    baselines["costs"] = costs
    baselines["model_check"] = model_checks(frame, costs, baselines)
    baselines["break_even_vs_sweep"] = break_even(costs, baselines, "speedup_vs_sweep")
    baselines["break_even_vs_scipy"] = break_even(costs, baselines, "speedup_vs_scipy")
    baselines["break_even_vs_fastest"] = break_even(costs, baselines, "speedup_vs_fastest")
    return frame, model, baselines
