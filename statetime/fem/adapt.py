"""A tolerance instead of a mesh: solve, estimate the goal's error, refine, until the estimate is
below ``[statetime] tolerance`` (goal ``tolerance_goal``).

Each cycle solves the flight on the current mesh (the first on ``elements_per_interval``'s, every
later one from the previous solution's polynomials: one Newton stage at full aerodynamics, or the
march again), estimates the goal's error by the dual-weighted residual
(the formulation's :meth:`statetime.fem.formulation.Formulation.goal_error`; the rigid body's is
:func:`statetime.fem.rigid_body.estimate.goal_error`) and, while the estimate is above the tolerance, re-draws
every inter-pulse interval (every window of the march) with equal elements, as many as its share of
the goal's error asks for (:func:`adapted`; a share falls as h^(p+1), p the nodal order: cG 2k, dG
2k + 1; at most MAX_SPLIT times its elements per cycle): more where the shares are large, fewer where
they are small, never longer than the starting mesh's elements (the a-posteriori checks judge the
rotation on them). Pulses stay element boundaries; the starting mesh's other boundaries need not
(its sample rows are then read inside elements, from the polynomials).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from statetime.errors import ConvergenceError, StatetimeError
from statetime.fem.problem import problem_for
from statetime.running import resources
from statetime.sampling import breakpoints, element_boundaries
from statetime.scenario.model import GOALS


@dataclass(frozen=True)
class GoalEstimate:
    """The estimated error of one goal of a state-time solution.

    Attributes
    ----------
    goal : str - a key of :data:`statetime.scenario.model.GOALS`; every quantity below is in the goal's unit
        (m, rad/s or rad).
    value : float - the goal of the discrete solution, J(Y) (a vector goal: its norm; the attitude: the tilt).
    estimate : float - the estimated error |J(y) - J(Y)|; for a scalar goal also signed in ``signed``.
    signed : ndarray, shape (q,) - the estimated J(y) - J(Y) per goal component.
    indicators : ndarray, shape (n_e,) - |eta_e|, each element's share: what refinement reads.
    shares : ndarray, shape (n_e,) - eta_e with its sign (the first component's for a vector goal).
    time : float - where the goal is taken (s): the final time or the apogee.
    points : int - Gauss points per element of the residual and the adjoint.
    seconds : float - wall time of the estimate.
    """

    goal: str
    value: float
    estimate: float
    signed: NDArray
    indicators: NDArray
    shares: NDArray
    time: float
    points: int
    seconds: float


# The refined mesh aims at SAFETY x tolerance: its estimate is known only after it is solved.
SAFETY = 0.5
MAX_SPLIT = 8  # an interval's elements grow at most this much per cycle: beyond it h^(p+1) is not to be trusted


def adapted(mesh, shares: NDArray, estimate: float, tolerance: float, longest: NDArray) -> NDArray:
    """The element boundaries of the next mesh: each inter-pulse interval re-drawn with equal elements,
    as many as its share of the goal's error asks for, so that the predicted estimate is SAFETY x
    ``tolerance``; from the signed element shares eta_e (``shares`` (n_e,), m) and the estimate
    |sum eta_e| (m); no element longer than ``longest`` (P + 1,) s per interval (the starting mesh's:
    the rotation stays resolved).

    The shares cancel: on type200-3s neighbouring elements' shares alternate in sign and the intervals'
    sum to 2e-6 m from +-1e-7 m each. Equidistributing |eta_e| element by element chases that noise
    (measured: 8 cycles to 104,338 elements where a uniform mesh needs 58,000), and a prediction from
    the signed interval shares weighted by unequal factors is a cancellation of its own (measured: 10x
    below the aim). So each interval is re-drawn with equal elements, which scales its shares alike:
    f_j times its elements divides its share magnitude E_j = sum |eta_e| by f_j^p (p + 1 the power of h
    in a share). Its density g_j = (E_j per element)^(1 / (p + 1)) (the equidistribution's) sets
    f_j = c g_j, with c such that sum_j E_j f_j^-p is SAFETY x ``tolerance`` times the cancellation the
    signed sum shows now (sum_j E_j / estimate): a uniform density gives the uniform factor
    (estimate / (SAFETY x tolerance))^(1/p) exactly."""
    power = mesh_power(mesh) - 1
    first = mesh.interval_first_element
    counts = np.diff(np.append(first, mesh.n_elements))
    magnitude = np.zeros(len(first))
    np.add.at(magnitude, mesh.element_interval, np.abs(shares))
    density = (magnitude / counts) ** (1.0 / (power + 1))
    density = np.where(density > 0, density, np.max(density, initial=0.0) or 1.0)
    # sum_j E_j (c g_j)^-p = SAFETY x tolerance x sum_j E_j / estimate: the magnitudes' sum, at the
    # cancellation the signed sum shows now (a uniform density gives the uniform factor exactly)
    goal = SAFETY * tolerance * float(magnitude.sum()) / max(estimate, np.finfo(float).tiny)
    scale = (float(np.sum(magnitude * density**-power)) / goal) ** (1.0 / power)
    lengths = np.diff(mesh.boundaries[np.append(first, mesh.n_elements)])
    wanted = np.ceil(counts * np.minimum(scale * density, MAX_SPLIT) - 1e-9)
    per_interval = np.maximum(wanted, np.ceil(lengths / longest - 1e-9)).astype(int)
    within = np.arange(int(per_interval.sum())) - np.repeat(np.cumsum(per_interval) - per_interval, per_interval)
    starts = np.repeat(mesh.boundaries[first], per_interval)
    boundaries = np.append(starts + np.repeat(lengths / per_interval, per_interval) * within, mesh.boundaries[-1])
    return boundaries


def mesh_power(mesh) -> int:
    """The power of h in one element's share of the goal's error: the formulation's per-element error power."""
    from statetime.scenario.model import formulation

    return formulation(mesh.formulation).error_power(mesh.order)


def mesh_memory(scenario, n_elements: float, bytes_per_element: float) -> float:
    """Bytes a solve on ``n_elements`` elements holds, as the check before a run counts them."""
    return resources.BASE_BYTES + resources.sample_demand(scenario).nbytes + bytes_per_element * n_elements


def solve_adaptive(scenario, solve_mesh, info: dict, bytes_per_element: float = 0.0):
    """The solution whose estimated goal error is below the scenario's tolerance, and its estimate.

    ``solve_mesh(problem, previous, cycle_info) -> StateTimeSolution`` solves the flight on ``problem``
    (``previous``: the last cycle's solution, to start from, or None). ``info`` receives
    ``adaptivity`` (tolerance, goal, reached, every cycle's elements, unknowns, estimate and seconds)
    and the final cycle's solve record. Raises ConvergenceError when ``max_adapt_cycles`` cycles end
    above the tolerance (the run fails: an estimate above the tolerance is no result of it), and before
    a cycle whose mesh would not fit the memory (``bytes_per_element``: the solver's linear algebra per
    element; the previous cycle's solution is held while the next is solved)."""
    st = scenario.statetime
    boundaries = element_boundaries(scenario)
    starting_lengths = np.diff(breakpoints(scenario)) / st.elements_per_interval  # per inter-pulse interval
    record = info.setdefault("adaptivity", {"tolerance": st.tolerance, "goal": st.tolerance_goal, "cycles": []})
    unit = GOALS[st.tolerance_goal][1]
    previous = None
    for cycle in range(st.max_adapt_cycles):
        started = time.perf_counter()
        problem = problem_for(scenario, boundaries)
        cycle_info: dict = {}
        solution = solve_mesh(problem, previous, cycle_info)
        solved = time.perf_counter()
        estimate = problem.formulation.goal_error(problem, solution.nodal, st.tolerance_goal)
        mesh = problem.mesh
        record["cycles"].append({
            "cycle": cycle, "elements": mesh.n_elements, "unknowns": mesh.n_unknowns,
            "estimate": estimate.estimate, "signed": [float(v) for v in estimate.signed],
            "newton_iterations": [s["iterations"] for s in cycle_info.get("stages", [])],
            "solve_s": solved - started, "estimate_s": estimate.seconds,
            "min_element": float(np.min(mesh.lengths)), "max_element": float(np.max(mesh.lengths)),
        })  # fmt: skip
        record["element_lengths"] = element_runs(mesh)  # the latest mesh's, as runs of equal elements
        if estimate.estimate <= st.tolerance:
            record["reached"] = True
            info.update({k: v for k, v in cycle_info.items() if k != "adaptivity"})
            info["error_estimate"] = estimate_record(estimate, mesh)
            return solution, estimate
        boundaries = adapted(mesh, estimate.shares, estimate.estimate, st.tolerance, starting_lengths)
        need = mesh_memory(scenario, len(boundaries) - 1 + mesh.n_elements, bytes_per_element)
        if bytes_per_element and need > (have := resources.available_memory()):
            unreached(record, info, estimate, mesh,
                      f"statetime.tolerance: after {cycle + 1} cycles the estimate is {estimate.estimate:.3g} {unit}, "
                      f"above tolerance = {st.tolerance:g} {unit}, and the next mesh ({len(boundaries) - 1} elements) "
                      f"would need about {resources.gib(need)}; this machine has {resources.gib(have)} available: "
                      "loosen the tolerance or raise the order")  # fmt: skip
        previous = solution
    unreached(record, info, estimate, mesh,
              f"statetime.tolerance: the estimated error of the {st.tolerance_goal.replace('_', ' ')} is "
              f"{estimate.estimate:.3g} {unit} after {st.max_adapt_cycles} cycles ({mesh.n_elements} elements), "
              f"above tolerance = {st.tolerance:g} {unit}; raise max_adapt_cycles, loosen the tolerance or raise the "
              "order")  # fmt: skip


def unreached(record: dict, info: dict, estimate: GoalEstimate, mesh, message: str) -> None:
    """Record the adaptation as not reached, with its last estimate, and raise ConvergenceError(message)."""
    record["reached"] = False
    info["error_estimate"] = estimate_record(estimate, mesh)
    raise ConvergenceError(message)


def estimate_record(estimate: GoalEstimate, mesh) -> dict:
    """run.json's ``error_estimate``: the goal, its value, the estimate (m), where and how it was taken,
    and each inter-pulse interval's share of the signed estimate (m; the march's windows are these
    intervals: a window's contribution to the goal's error)."""
    shares = np.zeros(len(mesh.interval_first_element))
    np.add.at(shares, mesh.element_interval, estimate.shares)
    return {"goal": estimate.goal, "value": estimate.value, "estimate": estimate.estimate,
            "signed": [float(v) for v in estimate.signed], "time": estimate.time, "points": estimate.points,
            "seconds": round(estimate.seconds, 4), "interval_shares": [float(v) for v in shares]}  # fmt: skip


def element_runs(mesh) -> list[list[float]]:
    """The mesh's element lengths as runs of equal lengths: [[start time (s), length (s), count], ...]
    (a refined element's pieces are one run: a few hundred runs where there are 1e5 elements)."""
    lengths = mesh.lengths
    change = np.flatnonzero(~np.isclose(lengths[1:], lengths[:-1], rtol=1e-9, atol=0.0)) + 1
    starts = np.concatenate(([0], change))
    counts = np.diff(np.append(starts, len(lengths)))
    return [[float(mesh.boundaries[i]), float(lengths[i]), int(c)] for i, c in zip(starts, counts, strict=True)]


# Measured seconds per element of the estimate (type200-3s, cG(2), 4 points: 1.03 s for 14,592 elements
# and 4.18 s for 52,899 on 2 cores), scaled like the solve's by the unknowns per element: a guide for
# ``statetime check``.
ESTIMATE_SECONDS_PER_ELEMENT = 7.5e-5
PROBE_FRACTION = 4  # the probe solve of ``statetime check``: elements_per_interval / this


def predicted_cost(scenario, seconds_per_element: float, solve_nodal, unknowns_per_element: int,
                   bytes_per_element: float = 0.0, problems: list | None = None) -> list[str]:  # fmt: skip
    """What a tolerance is predicted to cost, in words (``statetime check``): the goal's error of a probe
    solve (``solve_nodal(scenario)``, the solver's: this module sits below it) on a quarter of the starting
    mesh's elements per interval, scaled by h^p to the starting mesh and to the mesh that meets the
    tolerance (refinement is near uniform where the errors are spread evenly, as on the bundled flights),
    and the time of the cycles at ``seconds_per_element`` (s) for a solve plus the estimate's
    (``unknowns_per_element`` scales the latter). A probe that fails says so instead. A tolerance
    predicted out of reach (more cycles than ``max_adapt_cycles``, or a final mesh that would not fit
    the memory at ``bytes_per_element``) is said in ``problems``, naming the key."""

    st = scenario.statetime
    probe_m = max(1, st.elements_per_interval // PROBE_FRACTION)
    probe = scenario.with_statetime(elements_per_interval=probe_m, tolerance=0.0)
    started = time.perf_counter()
    try:
        solution = solve_nodal(probe)
        estimate = solution.problem.formulation.goal_error(solution.problem, solution.nodal, st.tolerance_goal)
    except StatetimeError as error:
        return [f"tolerance: no prediction: the probe solve on {probe_m} elements per interval failed ({error})"]
    probe_s = time.perf_counter() - started
    power = mesh_power(solution.problem.mesh) - 1
    n_probe = solution.problem.mesh.n_elements
    n_start = n_probe * st.elements_per_interval // probe_m
    at_start = estimate.estimate * (probe_m / st.elements_per_interval) ** power
    n_final = max(float(n_start), np.ceil(n_probe * (estimate.estimate / (SAFETY * st.tolerance)) ** (1.0 / power)))
    cycles = 1 if at_start <= st.tolerance else 1 + int(np.ceil(np.log(n_final / n_start) / np.log(MAX_SPLIT)))
    estimate_s = ESTIMATE_SECONDS_PER_ELEMENT * (unknowns_per_element / 30) ** 1.5
    # a later cycle's Newton starts from the previous polynomials: one stage of the continuation (the
    # march marches again)
    later_s = seconds_per_element / len(st.continuation) if st.strategy == "newton" else seconds_per_element
    seconds = (seconds_per_element + estimate_s) * n_start + (later_s + estimate_s) * n_final * (cycles - 1)
    goal, unit = st.tolerance_goal.replace("_", " "), GOALS[st.tolerance_goal][1]
    need = mesh_memory(scenario, 2 * n_final, bytes_per_element)  # the last two cycles' meshes at once
    if problems is not None and cycles > st.max_adapt_cycles:
        problems.append(f"statetime.tolerance: {st.tolerance:g} {unit} is predicted to need {cycles} cycles (about "
                        f"{n_final:.3g} elements), more than max_adapt_cycles = {st.max_adapt_cycles}; loosen the "
                        "tolerance, raise the order or max_adapt_cycles")  # fmt: skip
    elif problems is not None and bytes_per_element and need > resources.available_memory():
        problems.append(f"statetime.tolerance: {st.tolerance:g} {unit} is predicted to need about {n_final:.3g} "
                        f"elements ({resources.gib(need)}); this machine has "
                        f"{resources.gib(resources.available_memory())} available: loosen the tolerance or raise the "
                        "order")  # fmt: skip
    return [
        f"tolerance {st.tolerance:g} {unit} on the {goal}: the probe ({probe_m} elements per interval, {probe_s:.2g} "
        f"s) estimates {estimate.estimate:.3g} {unit}, so the starting mesh about {at_start:.3g} {unit}",
        f"predicted: about {n_final:.3g} elements ({n_final * unknowns_per_element:.3g} unknowns) after {cycles} "
        f"cycle{'s' if cycles > 1 else ''}, about {seconds:.3g} s on 2 cores (a guide, not a promise)",
    ]
