"""``statetime bench``: what the solvers cost, measured in one process.

Timings are taken one after the other in one process, so that their ratios mean something
on a shared machine; nothing here is asserted by the tests. Studies (``--study``):

- ``table`` (default): wall time and memory for the given elements / threads / solvers.
- ``work-precision``: wall time (median of ``--repeats``) against the max height,
  velocity and angular-rate errors, each run measured against a tight SciPy solution
  (DOP853, rtol 1e-13) sampled on the same rows: the state-time solver (newton and sweep,
  k = 1, 2, 3, a refinement sweep each; k = 3 newton also with mesh sequencing), Exudyn (RK44
  at several steps, DOPRI5 at several tolerances) and SciPy (DOP853 at several tolerances);
  and each configuration's cost against SciPy's at the same final height error
  (:func:`matched_cost`).
- ``scaling``: wall time and traced peak memory (a second, traced run) of the state-time solver (newton and
  sweep) against the element count, with the fitted exponent.
- ``breakdown``: where one state-time solve spends its time (initial guess, residuals,
  assembly with factorisation, the sweep recurrence, sampling), per Newton stage.
- ``robustness``: ``--count`` random flights around the scenario's craft, random initial
  guesses, the share that converge and the Newton iterations per stage
  (:mod:`reports.runner.robustness`).

Which options apply to a solver follows from the options its class declares.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from statetime.errors import ScenarioError, UsageError
from statetime.reports.compare.metrics import error_columns, error_statistics, measures
from statetime.running.outputs import prepare_folder, write_csv_atomic, write_text_atomic
from statetime.scenario.load import load_scenario
from statetime.scenario.model import validated
from statetime.solvers import flies, get_solver, requested_solvers, solver_class, solver_names

REFERENCE_RTOL = 1e-13  # the tight SciPy run that every work-precision point is measured against


def bench_cases(solver: str, elements, threads) -> list[dict]:
    """The option sets to time for one solver: every (elements, threads) it accepts."""
    options = solver_class(solver).options
    levels = elements if (elements and "elements_per_interval" in options) else [None]
    counts = threads if (threads and "threads" in options) else [None]
    return [{"elements_per_interval": e, "threads": c} for e in levels for c in counts]


def warm_up(names=None) -> None:
    """Prepare the compiled parts (:meth:`Solver.prepare`) of the solvers ``names`` (default: those a
    suite runs), so that no timed run pays for compiling or loading them. A solver outside the suite
    (diffrax: JAX, multithreaded once loaded) is prepared only when it is asked for."""
    for name in names or [n for n in solver_names() if solver_class(n).in_suite]:
        get_solver(name).prepare()


def run_bench(path, *, elements=None, solvers=("statetime",), threads=None, study: str = "table", repeats: int = 1,
              out=None, quick: bool = False, count: int = 500, seed: int = 1,
              jobs: int | None = None, ranks=(1, 2, 4, 8), settings: dict | None = None,
              executor: str = "processes", families: list[str] | None = None) -> int:  # fmt: skip
    scenario = load_scenario(path, settings)
    solvers = requested_solvers(solvers)
    if study not in ("table", "work-precision") and scenario.craft is None:
        raise UsageError(f"--study {study}: its errors and goals are the rigid body's (the final height); model "
                         f"{scenario.model!r} is timed by the table and work-precision studies so far")  # fmt: skip
    if settings and study == "parallel":
        raise UsageError("--set: the parallel study launches the scenario file under mpiexec; edit the file instead")
    if study != "table" or out:  # a bad --out is bad input before any solving
        out = prepare_folder(Path(out or Path("out") / "bench" / scenario.name))
    warm_up(sorted({*solvers, *(c.solver for c in work_precision_configs(scenario, quick))}) if study in (
        "table", "work-precision") else None)  # fmt: skip
    if study == "table":
        return _table(scenario, elements, solvers, threads, out)
    from statetime.reports.compare.bench_report import (
        write_bench_report,
        write_parallel_report,
        write_robustness_report,
    )

    if study == "parallel":
        from statetime.reports.runner.parallel_bench import parallel_study

        frame, model, facts = parallel_study(Path(path), sorted(set(ranks) | {2}))
        write_csv_atomic(out / "parallel-measured.csv", frame.drop(columns=["per_rank"]))
        write_csv_atomic(out / "parallel-measured-per-rank.csv", frame)
        write_csv_atomic(out / "parallel-model.csv", model)
        write_text_atomic(out / "parallel-facts.json", json.dumps(facts, indent=2, default=float) + "\n")
        print(frame.drop(columns=["per_rank"]).to_string(index=False))
        print(model.to_string(index=False))
        print(json.dumps({k: v for k, v in facts.items() if k != "link"}, indent=1, default=float))
        write_parallel_report(frame, model, facts, scenario, out)
        print(f"wrote {out / 'parallel-measured.csv'}, {out / 'parallel-model.csv'} and {out / 'parallel.html'}")
        return 0 if (frame["status"] == "converged").all() else 1

    if study == "robustness":
        from statetime.reports.compare.bench_report import stage_summary
        from statetime.reports.runner.robustness import robustness, summarise

        frame = robustness(scenario, count=count, seed=seed, jobs=jobs, executor=executor)
        write_csv_atomic(out / "robustness.csv", frame)
        summary = summarise(frame)
        print(f"{summary['cases']} cases, {summary['outside_model']} outside the model (the reference: DOP853 "
              f"compiled); of the {summary['counted']} others {summary['converged']} converged "
              f"({summary['share_converged']:.1%}), statuses {summary['statuses']}; {stage_summary(summary)}; worst "
              "height error against the reference "
              f"{summary['worst_height_error']:.3g} m")  # fmt: skip
        for scale, counts in summary["histogram"].items():
            print(f"  stage at aero scale {scale:g}: iterations {counts}")
        print(summary["worst"].to_string(index=False))
        write_robustness_report(frame, summary, scenario, out)
        print(f"wrote {out / 'robustness.csv'} and {out / 'robustness.html'}")
        return 0 if summary["converged"] == summary["counted"] else 1

    if study == "work-precision":
        frame = work_precision(scenario, repeats=repeats, quick=quick, families=families)
    elif study == "scaling":
        frame = scaling(scenario, levels=elements, quick=quick)
    else:
        frame = breakdown(scenario, threads=(threads or [None])[0])
    write_csv_atomic(out / f"{study}.csv", frame)
    print(frame.to_string(index=False))
    write_bench_report(frame, study, scenario, out)
    print(f"wrote {out / (study + '.csv')} and {out / (study + '.html')}")
    return 0


def timed_and_traced(solver: str, scenario, **options):
    """Solve twice: once timed, once with the heap traced (for solvers that trace it), since
    tracing every allocation slows a solve by up to 1.5x. Returns the timed trajectory with
    the traced run's ``peak_memory_mb`` in its info."""
    traj = get_solver(solver).solve(scenario, **options)
    if solver_class(solver).traces_memory:  # a mesh the checks reject did all its work: its memory is measured too
        traced = get_solver(solver).solve(scenario, trace_memory=True, **options)
        traj.info["peak_memory_mb"] = traced.info.get("peak_memory_mb")
    return traj


def _table(scenario, elements, solvers, threads, out: Path | None = None) -> int:
    """Print one row per solver and case; with ``out``, also write them as table.csv there."""
    rows = []
    print(
        "traced MiB: peak of the solve's own allocations (state-time, from a second, traced run: the wall time is "
        "the untraced run's); process MiB: peak resident size"
    )
    print(f"{'solver':10s} {'elements/interval':>18s} {'threads':>8s} {'unknowns':>10s} {'wall [s]':>9s} "
          f"{'traced MiB':>11s} {'process MiB':>12s} {'Newton':>10s} {'final state':>14s}")  # fmt: skip
    status = 0
    for solver in solvers:
        for case in bench_cases(solver, elements, threads):
            traj = timed_and_traced(solver, scenario, **{k: v for k, v in case.items() if v is not None})
            info = traj.info
            x1 = (f"{traj.x[-1, 0]:.9f}" if traj.rigid else traj.final_words()) if traj.ok else "failed"
            status |= 0 if traj.ok else 1
            epi = info.get("settings", {}).get("elements_per_interval", "-")
            print(f"{solver:10s} {epi:>18} {info.get('threads', '-'):>8} {info.get('unknowns', '-'):>10} "
                  f"{info.get('wall_time_s', float('nan')):9.2f} {info.get('peak_memory_mb', float('nan')):11.0f} "
                  f"{info.get('peak_rss_mb', float('nan')):12.0f} {str(info.get('newton_iterations', '-')):>10s} "
                  f"{x1:>14s}")  # fmt: skip
            rows.append({"solver": solver, "elements_per_interval": epi, "threads": info.get("threads"),
                         "unknowns": info.get("unknowns"), "status": traj.status,
                         "wall_s": info.get("wall_time_s"), "traced_mib": info.get("peak_memory_mb"),
                         "process_mib": info.get("peak_rss_mb"),
                         "newton_iterations": str(info.get("newton_iterations", "-")),
                         "x1_final_m": float(traj.x[-1, 0]) if traj.ok and traj.rigid else None})  # fmt: skip
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_csv_atomic(out / "table.csv", pd.DataFrame(rows))
        print(f"wrote {out / 'table.csv'}")
    return status


@dataclass(frozen=True)
class Config:
    """One point of the work-precision study: a solver, its options, a family label."""

    solver: str
    family: str
    options: dict


def mesh_sequence_for(elements_per_interval: int) -> list[int]:
    """The work-precision study's mesh sequence for a mesh of ``elements_per_interval``: 1/15 and
    1/5 of it (at least one element, coarser than the mesh), [6, 18] for 90 per interval."""
    return sorted({max(elements_per_interval // 15, 1), max(elements_per_interval // 5, 1)} - {elements_per_interval})


def work_precision_configs(scenario, quick: bool = False) -> list[Config]:
    """The configurations of the study, around the scenario's own settings. Every state-time row names its
    formulation: a scenario's own (a dG one's) would otherwise run under a cG family's name."""
    base = scenario.statetime.elements_per_interval
    # k = 4 (nodal order 8, DOP853's): the fewest elements at the march's errors, its fastest setting
    per_order = {1: (base // 2, base, 2 * base), 2: (base // 4, base // 2, base), 3: (base // 8, base // 4, base // 2),
                 4: (base // 16, base // 8, base // 4)}  # fmt: skip
    # the second formulation on the same flights: dG(k) is O(h^(2k+1)) at the nodes, so the same
    # accuracy takes fewer elements than cG(k) (levels: base / 8 .. base for k = 2, 3)
    dg_levels = {2: (base // 8, base // 4, base // 2, base), 3: (base // 16, base // 8, base // 4, base // 2),
                 4: (base // 32, base // 16, base // 8, base // 4)}  # fmt: skip
    configs = []
    for label, formulation, by_order in (("", "cg", per_order), ("dG ", "dg", dg_levels)):
        for strategy in ("newton", "sweep"):
            for order, levels in by_order.items():
                levels = sorted({max(epi, 1) for epi in levels})  # a small base: one element per interval once
                configs += [Config("statetime", f"state-time {label}{strategy} k={order}",
                                   {"formulation": formulation, "order": order, "elements_per_interval": epi,
                                    "strategy": strategy})
                            for epi in (levels[-2:] if quick else levels)]  # fmt: skip
        for epi in (max(e, 1) for e in (by_order[3][-2:] if quick else by_order[3])):
            if sequence := mesh_sequence_for(epi):  # none at 1 per interval: no coarser mesh
                configs.append(Config("statetime", f"state-time {label}newton k=3 sequenced",
                                      {"formulation": formulation, "order": 3, "elements_per_interval": epi,
                                       "strategy": "newton", "mesh_sequence": sequence}))  # fmt: skip
    # a tolerance instead of a mesh: the march, adapted from a starting mesh that resolves the rotation
    tolerances = (1e-7, 1e-8) if quick else (1e-6, 1e-7, 1e-8, 1e-9)
    for family, start in (
        ("state-time adaptive sweep k=3", {"formulation": "cg", "elements_per_interval": max(per_order[3][1], 1)}),
        ("state-time dG adaptive sweep k=3", {"formulation": "dg", "elements_per_interval": max(dg_levels[3][1], 1)}),
    ):
        configs += [Config("statetime", family, {**start, "order": 3, "strategy": "sweep", "tolerance": tol})
                    for tol in tolerances]  # fmt: skip
    if scenario.craft is not None:  # fixed steps that resolve the lightcraft's spin (1047 rad/s), 0.2 .. 0.026 rad
        steps = (1e-4, 5e-5) if quick else (2e-4, 1e-4, 5e-5, 2.5e-5)
        configs += [Config("exudyn", "Exudyn RK44", {"integrator": "RK44", "step": h}) for h in steps]
    tols = (1e-8,) if quick else (1e-6, 1e-8, 1e-10)
    # Exudyn's step is DOPRI5's first and largest: 1 ms on the lightcraft (1 rad of its spin); on another
    # model a twentieth of the shortest stretch between pulses, so that the tolerance, not the cap, sets
    # the steps (the gyrostat at 1 ms: the same 601,000 steps and error at every rtol)
    edges = np.diff([0.0, *scenario.pulses.times, scenario.duration])
    cap = 1e-3 if scenario.craft is not None else float(edges.min()) / 20
    configs += [Config("exudyn", "Exudyn DOPRI5", {"integrator": "DOPRI5", "step": cap, "rtol": r}) for r in tols]
    scipy_tols = (1e-7, 1e-9) if quick else (1e-4, 1e-5, 1e-6, 1e-7, 1e-9, 1e-11)  # a curve: two points at least
    configs += [Config("scipy", "SciPy DOP853", {"rtol": r}) for r in scipy_tols]
    # the same algorithm compiled, and a lower-order pair compiled: the fastest marchers a user could write
    configs += [Config("dop853", COMPILED_DOP853, {"rtol": r}) for r in scipy_tols]
    dp5_tols = (1e-7, 1e-9) if quick else (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
    configs += [Config("dopri5", COMPILED_DOPRI5, {"rtol": r}) for r in dp5_tols]
    flown = {name for name in {c.solver for c in configs} if flies(solver_class(name), scenario.model)}
    return [c for c in configs if c.solver in flown and (c.solver != "statetime" or _takes(scenario, c.options))]


def _takes(scenario, options: dict) -> bool:
    """Whether the state-time solver takes ``options`` on ``scenario``'s model: its discretisation refuses
    what it cannot carry (the generic first-order kernels: a mesh sequence, a tolerance)."""
    settings = {k: v for k, v in options.items() if k != "strategy"}
    try:
        validated(scenario.with_statetime(**settings))
    except ScenarioError:
        return False
    return True


def _errors(traj, reference) -> dict:
    """Max errors (statetime.reports.compare.metrics) of the model's headline quantities (the rigid body:
    height in m, velocity in m/s, angular rate in rad/s), and the final error of the matched one."""
    known = measures(traj.model)
    stats = error_statistics(traj, reference, known.headline)
    first, *rest = ((column, stats[q]["max_abs"]) for q, column in error_columns(traj.model).items())
    return dict([first, (f"final_{known.matched}_err", stats[known.matched]["final"]), *rest])


MATCHED_FAMILY = "SciPy DOP853"  # the work-precision curve every other configuration is priced against
COMPILED_DOP853, COMPILED_DOPRI5 = "compiled DOP853", "compiled Dormand-Prince 5(4)"
# the time-marching families: each row is also priced against the fastest of them at its error (vs_fastest)
MARCHER_FAMILIES = (MATCHED_FAMILY, COMPILED_DOP853, COMPILED_DOPRI5, "Exudyn RK44", "Exudyn DOPRI5")
KEPT_FAMILIES = (MATCHED_FAMILY, COMPILED_DOP853, COMPILED_DOPRI5)  # in every study, whatever --family selects


def roundoff_floor(reference) -> float:
    """The smallest final error of the matched quantity (the rigid body: the height, m) the study can
    tell from the reference's own error: ``REFERENCE_RTOL`` times its largest value over the reference
    flight. Below it an error is round-off of one solver or the other, and its last bits differ from
    machine to machine (a parabolic flight is exact for every solver, and its errors are 0 or a few ulp)."""
    known = measures(reference.model)
    _, value = known.quantities[known.matched].error(reference, reference)
    return REFERENCE_RTOL * float(np.max(np.abs(value)))


def matched_cost(frame: pd.DataFrame, family: str = MATCHED_FAMILY, marchers: tuple[str, ...] = MARCHER_FAMILIES,
                 matched: str = "height", unit: str = "m") -> pd.DataFrame:  # fmt: skip
    """``frame`` with ``matched_s``: the wall time of ``family`` at each row's final error of the quantity
    ``matched`` (column ``final_<matched>_err``, in ``unit``; log-log interpolation on its work-precision
    curve; never extrapolated), ``vs_matched`` = wall_s / matched_s (below 1, that row is cheaper than
    ``family`` at the same accuracy), and ``price_note``: why a row has no price, empty where it has one;
    and ``fastest_s``, ``fastest``, ``vs_fastest``: the same against the cheapest of the time-marching
    ``marchers`` measured in this run at that error (each read off its own curve, where the error lies
    inside it).

    A curve is a family's points above round-off and, where the family also reached round-off, its
    cheapest such point at the floor (its error is at most the floor: a bound, where the value's last bits
    would decide whether the curve reaches a row's error, and so which marcher is the fastest there).

    A row is left unpriced, with its reason, when its run failed, when its error is at or below
    its ``final_<matched>_floor`` (round-off: :func:`roundoff_floor`; rows without that column have
    a floor of 0), when it lies outside the range of ``family``'s curve, or when ``family``'s curve has
    fewer than two points (no curve to read)."""
    frame = frame.copy()
    column, floor_column, words = f"final_{matched}_err", f"final_{matched}_floor", matched.replace("_", " ")
    if column not in frame:  # nothing converged
        frame[column] = np.nan
    if floor_column not in frame:
        frame[floor_column] = 0.0
    error, floor = frame[column], frame[floor_column].fillna(0.0)
    measured = error.gt(floor) & error.gt(0)
    curve_errors, _ = _curve(frame, family, measured, column, floor)
    frame["matched_s"] = np.nan
    note = pd.Series("", index=frame.index, dtype=object)
    note[error.isna()] = "no error measured (the run failed)"
    at_roundoff = error.notna() & ~measured
    note[at_roundoff] = [f"at round-off: final {words} error {e:.2g} {unit} <= floor {f:.2g} {unit}"
                         for e, f in zip(error[at_roundoff], floor[at_roundoff], strict=True)]  # fmt: skip
    if len(curve_errors) >= 2:
        frame["matched_s"] = _curve_price(frame, family, measured, column, floor)
        outside = measured & frame["matched_s"].isna()
        note[outside] = (f"outside {family}'s curve ({np.exp(curve_errors[0]):.2g} .. "
                         f"{np.exp(curve_errors[-1]):.2g} {unit}): not extrapolated")  # fmt: skip
    else:
        note[measured] = f"{family}'s curve has {len(curve_errors)} point(s): no curve to price against"
    frame["vs_matched"] = frame["wall_s"] / frame["matched_s"]
    frame["price_note"] = note
    prices = pd.DataFrame({name: _curve_price(frame, name, measured, column, floor) for name in marchers},
                          index=frame.index)  # fmt: skip
    priced = prices.notna().any(axis=1)
    frame["fastest_s"] = prices.min(axis=1, skipna=True).where(priced)
    frame["fastest"] = prices.where(priced, np.inf).fillna(np.inf).idxmin(axis=1).where(priced, "")
    frame["vs_fastest"] = frame["wall_s"] / frame["fastest_s"]
    return frame


def _curve(frame: pd.DataFrame, family: str, measured: pd.Series, column: str, floor: pd.Series):
    """``family``'s work-precision curve, (log errors, log wall times) in increasing error: its points above
    round-off (``measured``), and its cheapest point at round-off placed at its floor, where it has one
    below them (:func:`matched_cost`)."""
    rows = frame["family"] == family
    points = frame.loc[rows & measured, [column, "wall_s"]]
    at_roundoff = frame[rows & ~measured & frame[column].notna() & floor.gt(0)]
    if len(at_roundoff):
        cheapest = at_roundoff["wall_s"].idxmin()
        if points.empty or floor[cheapest] < points[column].min():
            points = pd.concat([points, pd.DataFrame({column: [floor[cheapest]],
                                                      "wall_s": [frame.at[cheapest, "wall_s"]]})])  # fmt: skip
    points = points.sort_values(column)
    return np.log(points[column].to_numpy(dtype=float)), np.log(points["wall_s"].to_numpy(dtype=float))


def _curve_price(frame: pd.DataFrame, family: str, measured: pd.Series, column: str, floor: pd.Series) -> pd.Series:
    """The wall time of ``family`` at each measured row's error in ``column`` (log-log interpolation on
    its curve, :func:`_curve`; NaN outside it or where it has fewer than two points)."""
    errors, walls = _curve(frame, family, measured, column, floor)
    price = pd.Series(np.nan, index=frame.index)
    if len(errors) < 2:
        return price
    target = np.log(frame[column].where(measured))
    inside = target.between(errors[0], errors[-1])
    price[inside] = np.exp(np.interp(target[inside], errors, walls))
    return price


def work_precision(scenario, *, repeats: int = 3, quick: bool = False,
                   families: list[str] | None = None) -> pd.DataFrame:  # fmt: skip
    """Every configuration (or those whose family contains one of ``families``; SciPy's, the
    matched curve, always): median wall time over ``repeats`` and its errors against a tight
    SciPy run on the same sample rows (the state-time mesh changes the rows, so the
    reference is solved once per mesh). The repeats are rounds: every configuration once per round, in
    turn, so that a shared machine's drift (its speed moves by a quarter within minutes) falls on every row
    alike rather than on the rows that happened to run in a slow spell."""
    references: dict = {}
    known = measures(scenario.model)
    unit = known.quantities[known.matched].unit
    configs = work_precision_configs(scenario, quick)
    if families:
        configs = [c for c in configs if c.family in KEPT_FAMILIES or any(f in c.family for f in families)]
    plan = []  # each configuration's solver class, the scenario it solves and its reference's key
    for config in configs:
        mesh = {k: v for k, v in config.options.items() if k in ("elements_per_interval",)}
        grid = scenario.with_statetime(**mesh) if mesh else scenario
        key = mesh.get("elements_per_interval")
        if key not in references:
            references[key] = get_solver("scipy").solve(grid, rtol=REFERENCE_RTOL, throw=True)
        plan.append((solver_class(config.solver), grid if config.solver != "statetime" else scenario, key))
    walls, rows = [[] for _ in configs], [None] * len(configs)
    rounds = max(repeats, 1)
    for round_ in range(rounds):
        for i, (config, (cls, solved, key)) in enumerate(zip(configs, plan, strict=True)):
            if rows[i] is not None:  # failed in an earlier round
                continue
            traj = cls().solve(solved, **config.options)
            if traj.ok:
                walls[i].append(traj.info["wall_time_s"])
            if traj.ok and round_ < rounds - 1:
                continue
            row = rows[i] = {"solver": config.solver, "family": config.family, "options": _describe(config.options),
                             "status": traj.status, "wall_s": statistics.median(walls[i]) if walls[i] else np.nan,
                             "repeats": len(walls[i]), "unknowns": traj.info.get("unknowns", np.nan),
                             "newton_iterations": str(traj.info.get("newton_iterations", "-"))}  # fmt: skip
            row.update(_errors(traj, references[key]) if traj.ok else {})
            row[f"final_{known.matched}_floor"] = roundoff_floor(references[key])
            print(f"  {config.family:28s} {row['options']:40s} {row['wall_s']:8.2f} s  final {known.matched} "
                  f"error {row.get(f'final_{known.matched}_err', np.nan):.2e} {unit}", flush=True)  # fmt: skip
    return matched_cost(pd.DataFrame(rows), matched=known.matched, unit=unit)


def scaling(scenario, *, levels=None, quick: bool = False) -> pd.DataFrame:
    """Wall time and traced peak memory against the element count (newton and sweep), and
    the least-squares exponent of wall time in the element count per strategy (over every
    solve that converged, whether or not the checks found its mesh fine enough: the study
    measures cost; the status column says which meshes resolve the flight)."""
    base = scenario.statetime.elements_per_interval
    levels = levels or sorted({max(1, base // f) for f in ((2, 1) if quick else (120, 36, 12, 4, 1))})
    rows = []
    for strategy in ("newton", "sweep"):
        for epi in levels:
            traj = timed_and_traced("statetime", scenario, elements_per_interval=epi, strategy=strategy)
            info = traj.info
            rows.append(
                {
                    "strategy": strategy,
                    "elements_per_interval": epi,
                    "elements": info.get("elements"),
                    "unknowns": info.get("unknowns"),
                    "status": traj.status,
                    "wall_s": info["wall_time_s"],
                    "peak_traced_mib": info.get("peak_memory_mb"),
                    "peak_rss_mib": info.get("peak_rss_mb"),
                }
            )
            print(f"  {strategy:7s} {info.get('elements', 0):8d} elements {info['wall_time_s']:8.2f} s "
                  f"{info.get('peak_memory_mb', 0):8.0f} MiB", flush=True)  # fmt: skip
    frame = pd.DataFrame(rows)
    frame["exponent"] = np.nan
    for _strategy, part in frame.groupby("strategy"):
        # cost is what is fitted: a mesh the checks flag as too coarse (unresolved) did all its work
        ok = part[part["status"].isin(["converged", "unresolved"])]
        if len(ok) >= 2:
            slope = np.polyfit(np.log(ok["elements"].astype(float)), np.log(ok["wall_s"]), 1)[0]
            frame.loc[part.index, "exponent"] = round(float(slope), 3)
    return frame


def breakdown(scenario, *, threads=None) -> pd.DataFrame:
    """One whole-flight solve: where its time goes, per stage and overall."""
    traj = get_solver("statetime").solve(scenario, threads=threads, throw=True)
    info = traj.info
    parts = info["breakdown"]
    rows = [{"part": "initial guess", "stage": "-", "seconds": parts["initial_guess_s"]}]
    for i, stage in enumerate(info["stages"]):
        label = f"{i} (scale {stage['aero_scale']:g}, {stage['iterations']} iterations)"
        rows += [{"part": "residual evaluations", "stage": label, "seconds": stage["residual_s"]},
                 {"part": "linear steps", "stage": label, "seconds": stage["step_s"]}]  # fmt: skip
    linear = info["linear"].get("seconds", {})
    rows += [
        {"part": f"of the linear steps: {name}", "stage": "all", "seconds": value} for name, value in linear.items()
    ]
    rows += [{"part": "recovery and sampling", "stage": "-", "seconds": parts["sampling_s"]},
             {"part": "total (wall)", "stage": "-", "seconds": info["wall_time_s"]}]  # fmt: skip
    return pd.DataFrame(rows)


def _describe(options: dict) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in options.items())
