"""The state-time solver: one sparse nonlinear system over the whole flight.

The initial guess is the analytic solution of the unforced problem (no gravity, no
aerodynamics, pulses included; ``statetime.models.rigid_body.analytic``); then the paper's continuation over
the aerodynamic scale c0 = 0 .. cn = 1. Every stage runs Newton on all 15 k n_e unknowns
with the exact Jacobian.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import numpy as np
from numpy.typing import NDArray

import statetime.running.resources as resources
from statetime.errors import ScenarioError, UsageError
from statetime.fem import adapt, assembly, sequencing
from statetime.fem.band import bandwidths
from statetime.fem.distributed import solve_distributed, warm_slab_columns
from statetime.fem.formulation import BOUNDARY_MATCH, formulation
from statetime.fem.linear import BACKENDS, BlockSweepSolver, make_linear_solver
from statetime.fem.march import march
from statetime.fem.newton import newton_stage
from statetime.fem.problem import problem_for
from statetime.fem.solution import StateTimeSolution
from statetime.models import Model
from statetime.results.continuous import ELEMENT_POLYNOMIALS
from statetime.running.parallel import world
from statetime.sampling import sample_grid
from statetime.scenario.studies import order_study
from statetime.solvers import Run, Solver, States


class StateTimeSolver(Solver):
    """Galerkin finite elements in time over the whole flight, Newton with continuation."""

    name = "statetime"
    label = "state-time"
    style = {"color": "C0", "lw": 1.6}
    role = "state-time"
    gated = True
    traces_memory = True
    distributed = True
    models = ("rigid_body",)  # and every model with a compiled point law (flies_model)
    options = {
        "formulation": "statetime.formulation", "order": "statetime.order", "pulse_offset": "statetime.pulse_offset",
        "elements_per_interval": "statetime.elements_per_interval",
        "kinematics": "statetime.kinematics", "linear_solver": "statetime.linear_solver",
        "scan_engine": "statetime.scan_engine", "quadrature_points": "statetime.quadrature_points",
        "newton": "statetime.newton",
        "newton_tol": "statetime.newton_tol", "max_newton": "statetime.max_newton",
        "continuation": "statetime.continuation", "strategy": "statetime.strategy",
        "mesh_sequence": "statetime.mesh_sequence", "tolerance": "statetime.tolerance",
        "tolerance_goal": "statetime.tolerance_goal", "max_adapt_cycles": "statetime.max_adapt_cycles", "threads": None,
        "guess_noise": None, "guess_seed": None,
    }  # fmt: skip
    run_options = {
        "threads": ("int", None, "-", "assembly threads (None: $STATETIME_THREADS, else every core)"),
        "guess_noise": ("float", 0.0, "-", "perturb the initial guess by this x N(0, 1) in Newton's column scales"),
        "guess_seed": ("int", None, "-", "seed of guess_noise"),
    }

    @classmethod
    def flies_model(cls, model) -> bool:
        """The rigid body by its own kernels; any other model that gives a compiled point law by the generic
        first-order kernels (statetime.fem.first_order)."""
        return super().flies_model(model) or model.point_law is not Model.point_law

    @classmethod
    def flown(cls) -> str:
        return f"{super().flown()} and any model with a compiled point law (Model.point_law)"

    def check_resources(self, scenario) -> None:
        """Also the backend's capabilities: modified Newton needs one that keeps its factorisation."""
        st = scenario.statetime
        backend = BACKENDS[st.linear_solver]
        if st.newton == "modified" and st.strategy == "newton" and not backend.keeps_factorization:
            keeping = ", ".join(name for name, cls in BACKENDS.items() if cls.keeps_factorization)
            raise ScenarioError(scenario.source, "statetime.newton",
                                f"'modified' reuses a factorisation, which linear_solver = {st.linear_solver!r} "
                                f"does not keep: use one of {keeping}")  # fmt: skip
        if st.linear_solver == "scan" and st.scan_engine == "jax":
            from statetime.fem.scan import jax_available

            if not jax_available():
                raise ScenarioError(scenario.source, "statetime.scan_engine",
                                    "'jax' needs JAX, which is not installed: pip install -e '.[accel]'")  # fmt: skip
        super().check_resources(scenario)

    def warm_up(self) -> None:
        """Both strategies once on the smallest study problem (the element kernel, the loads, the
        block sweep and the march are then compiled or loaded from numba's cache)."""
        tiny = order_study(order=2, elements_per_interval=1)
        for strategy in ("newton", "sweep"):  # serially, on every rank of an MPI launch too
            solution = solve_nodal(tiny.with_statetime(strategy=strategy), threads=1)
            t, side = sample_grid(tiny)
            sample(solution, t, side)
        # the kernels that only the time slabs (the propagator columns) and the element scan run: compiled
        # here, not inside the first timed Newton step of a distributed solve
        solve_nodal(tiny.with_statetime(linear_solver="scan"), threads=1)
        warm_slab_columns(solution)

    def demands(self, scenario) -> list[resources.Demand]:
        """The sample rows and the state-time unknowns' linear algebra: the one memory estimate, which
        the check before a run and ``statetime check`` (:func:`estimate`) both read."""
        st = scenario.statetime
        unknowns = unknowns_per_element(st, scenario.model) * resources.element_count(scenario)
        memory = memory_per_element(st, scenario.model) * resources.element_count(scenario)
        return [
            *super().demands(scenario),
            resources.Demand("statetime.elements_per_interval", f"{unknowns:.3g} unknowns", nbytes=memory),
        ]

    def settings(self, run: Run) -> dict:
        st = run.scenario.statetime
        return {"formulation": st.formulation, "order": st.order, "pulse_offset": st.pulse_offset,
                "elements_per_interval": st.elements_per_interval, "kinematics": st.kinematics,
                "continuation": list(st.continuation), "newton_tol": st.newton_tol, "max_newton": st.max_newton,
                "linear_solver": st.linear_solver, "newton": st.newton, "strategy": st.strategy,
                "aero_linearization": run.scenario.aero.linearization, "tolerance": st.tolerance,
                "tolerance_goal": st.tolerance_goal}  # fmt: skip

    def _solve(self, run: Run, info: dict) -> States:
        resources.keep_freed_memory()
        threads = run.options.get("threads")
        started = time.perf_counter()
        noise = (run.options.get("guess_noise", 0.0), run.options.get("guess_seed"))
        comm = world()
        form = formulation(run.scenario.statetime.formulation, run.scenario.model)
        if comm is not None and not form.distributed:
            raise UsageError(f"model {run.scenario.model!r}: its {form.label} discretisation is solved serially; "
                             "run it without mpiexec")  # fmt: skip
        if comm is not None:  # mpiexec -n P: time slabs over the ranks
            if run.scenario.statetime.strategy != "newton":
                raise UsageError("statetime.strategy: the march ('sweep') is serial; run it without mpiexec")
            if run.scenario.statetime.tolerance:
                raise UsageError("statetime.tolerance: the adapted mesh is solved serially; run it without mpiexec")
            solution = solve_distributed(run.scenario, comm, threads=threads, info=info, budget=run.budget)
        else:
            solution = solve_nodal(run.scenario, threads=threads, info=info, budget=run.budget, guess_noise=noise)
        solved = time.perf_counter()
        problem, mesh = solution.problem, solution.problem.mesh
        if comm is not None:
            states, jumps = sample_slabs(solution, run.t, run.side, comm, info["distributed"]["per_rank"])
        else:
            states, jumps = sample(solution, run.t, run.side), form.mesh_indicators(solution)
        info.update(
            threads=assembly.resolve_threads(threads),
            unknowns=mesh.n_unknowns, elements=mesh.n_elements, nodes=mesh.n_nodes,
            quadrature_points=len(problem.tables.weights), formulation=mesh.formulation,
            bandwidths=list(bandwidths(mesh.order, mesh.node_size)) if problem.formulation.banded else None,
            newton_iterations=[r.iterations for r in solution.stages if r.converged],
            final_residual=(solution.stages[-1].residuals[-1] if solution.stages
                            else info["sweep"]["max_final_residual"]),
            linear=solution.linear_stats,
        )  # fmt: skip
        iterations = sum(r.iterations for r in solution.stages) if solution.stages else info["sweep"][
            "newton_iterations_total"]  # fmt: skip
        factorizations = solution.linear_stats.get("factorizations")
        info["counts"] = {"nfev": sum(r.residual_evaluations for r in solution.stages) if solution.stages else None,
                          "njev": factorizations, "nlu": factorizations, "newton_iterations": iterations}  # fmt: skip
        swept = solution.linear_stats.get("swept_steps", 0)
        if swept:  # the element scan gave way to the block sweep where composing would lose the step
            info.setdefault("warnings", []).append(
                f"linear_solver 'scan': {swept} Newton steps swept instead (their element maps amplify rounding by "
                f"{solution.linear_stats['scan_amplification']:.3g} when composed)"
            )
        info.update(form.diagnostics(states))
        info["mesh"] = {"order": mesh.order, "formulation": mesh.formulation, "elements": mesh.n_elements,
                        "element_length": float(np.max(mesh.lengths))}  # fmt: skip
        info["mesh"].update(jumps)
        if run.scenario.statetime.tolerance:  # an adapted mesh: its rotation is judged on its own lengths
            info["mesh"]["phase_length"] = phase_length(mesh)
        info.setdefault("breakdown", {}).update(solve_s=solved - started, sampling_s=time.perf_counter() - solved)
        return dataclasses.replace(states, dense=(functools.partial(states_at, solution), mesh.boundaries,
                                                  ELEMENT_POLYNOMIALS))  # fmt: skip


def phase_length(mesh) -> float:
    """The one element length (s) whose n_e copies make the rotation error of ``mesh``'s elements: the
    mean of h_e^p to the power 1/p, p the formulation's error power (the largest length on a uniform
    mesh; an adapted mesh's small elements add little of it)."""
    power = formulation(mesh.formulation).error_power(mesh.order)
    return float(np.mean((mesh.lengths / mesh.lengths.max()) ** power) ** (1.0 / power) * mesh.lengths.max())


def initial_guess(scenario, problem, budget=None) -> NDArray:
    """Unknowns (n_s N,) of the formulation's first guess (the rigid body's: the unforced closed form, no
    gravity, no aerodynamics, pulses); ``budget`` is spent while it is built (a flight of many pulses)."""
    return problem.formulation.first_guess(scenario, problem, budget)


def solve_nodal(scenario, *, threads: int | None = None, info: dict | None = None, budget=None,
                guess_noise: tuple[float, int | None] = (0.0, None),
                polish: bool = True) -> StateTimeSolution:  # fmt: skip
    """Solve a resolved scenario and return the nodal solution.

    Continuation runs the stages of ``[statetime] continuation``; a stage that has not
    converged after ADAPT_AFTER iterations while contracting by less than ADAPT_RATIO per
    step is abandoned and its step in the aerodynamic scale halved (at most
    MAX_HALVINGS times per step), restarting from the last converged stage. ``info`` (the
    run record) receives every stage as it ends, so a failed run keeps its history.
    ``budget`` (statetime.running.budget.Budget) counts Newton iterations. ``guess_noise`` (amplitude,
    seed) perturbs the initial guess by amplitude x a standard normal in the units of Newton's
    column scales (the robustness study's "fairly random initial guesses"). With ``[statetime]
    tolerance`` the mesh is adapted until the goal's estimated error is below it
    (:func:`statetime.fem.adapt.solve_adaptive`). ``polish`` False: the last stage is not polished
    (a coarser mesh of a sequence, whose solution is only a guess). Raises ConvergenceError if a stage fails (or the
    tolerance is not reached), BudgetError if the budget is spent.
    """
    info = info if info is not None else {}
    options = {"threads": threads, "budget": budget, "guess_noise": guess_noise, "polish": polish}
    if scenario.statetime.tolerance:
        from statetime.fem.adapt import solve_adaptive

        def solve_mesh(problem, previous, cycle_info):
            return solve_problem(scenario, problem, info=cycle_info, previous=previous, **options)

        return solve_adaptive(scenario, solve_mesh, info, memory_per_element(scenario.statetime, scenario.model))[0]
    return solve_problem(scenario, problem_for(scenario), info=info, **options)


def solve_problem(scenario, problem, *, threads: int | None = None, info: dict, budget=None,
                  guess_noise: tuple[float, int | None] = (0.0, None), previous=None,
                  polish: bool = True) -> StateTimeSolution:  # fmt: skip
    """:func:`solve_nodal` on the discretisation ``problem`` of ``scenario`` (its mesh the scenario's or
    an adapted one); ``previous``: a solution on another mesh to start from (its polynomials at this
    mesh's nodes, then one Newton stage at full aerodynamics), else the scenario's first guess."""
    st = scenario.statetime
    if st.strategy == "sweep":
        u = march(problem, tol=st.newton_tol, max_iter=st.max_newton, threads=threads, info=info, budget=budget)
        return StateTimeSolution(problem=problem, nodal=assembly.nodal_values(problem, u), stages=[],
                                 linear_stats={"strategy": "sweep"})  # fmt: skip
    linear = make_linear_solver(st)

    def coarse_solve(coarse, coarse_info):  # the coarser meshes first (the coarsest from the perturbed closed form)
        return solve_nodal(coarse, threads=threads, info=coarse_info, budget=budget, guess_noise=guess_noise,
                           polish=False)  # fmt: skip

    def closed_form() -> NDArray:
        return assembly.nodal_values(problem, closed_form_guess(scenario, problem, budget, guess_noise))

    if previous is None:
        nodal, prolonged = sequencing.first_guess(scenario, problem.mesh, info, coarse_solve, closed_form)
        u = nodal[1:].ravel()
    else:
        prolonged = True
        started = time.perf_counter()
        u = previous.problem.formulation.prolong(previous.problem.mesh, previous.nodal, problem.mesh)[1:].ravel()
        info.setdefault("breakdown", {})["initial_guess_s"] = time.perf_counter() - started
    initial = u
    floor = functools.cache(lambda: residual_floor(problem, initial, info))  # asked for only if Newton stagnates

    def run_stage(u, scale, record, polish, adapt_after):
        return newton_stage(problem, u, scale, linear, tol=st.newton_tol, max_iter=st.max_newton, record=record,
                            floor=floor,
                            reuse=st.newton == "modified", polish=polish, adapt_after=adapt_after, threads=threads,
                            budget=budget)  # fmt: skip

    u, records = sequencing.stages(
        st,
        u,
        run_stage,
        info,
        restart=lambda: closed_form_guess(scenario, problem, budget, guess_noise),
        prolonged=prolonged,
        polish=polish,
        aerodynamic=problem.aero(1.0).enabled,
    )
    if any(r.at_floor for r in records):
        info.setdefault("warnings", []).append(
            f"Newton stopped on the scaled residual's round-off floor (about {floor():.2g} for "
            f"{problem.mesh.n_elements} elements of h >= {float(np.min(problem.mesh.lengths)):.3g} s) above "
            f"newton_tol = {st.newton_tol:g}; fewer, longer elements lower the floor"
        )
    nodal = assembly.nodal_values(problem, u)
    return StateTimeSolution(problem=problem, nodal=nodal, stages=records, linear_stats=linear.stats())


def closed_form_guess(scenario, problem, budget=None,
                      guess_noise: tuple[float, int | None] = (0.0, None)) -> NDArray:  # fmt: skip
    """:func:`initial_guess`, perturbed by ``guess_noise`` (see :func:`solve_nodal`)."""
    u = initial_guess(scenario, problem, budget)
    amplitude, seed = guess_noise
    if amplitude:
        u = (
            u
            + amplitude * np.random.default_rng(seed).standard_normal(u.shape) / problem.formulation.scales(problem)[1]
        )
    return u


def residual_floor(problem, u: NDArray, info: dict) -> float:
    """The scaled residual's round-off floor at the initial guess (recorded in run.json as
    ``residual_floor``): Newton accepts a residual stalled within a few times it (newton_solve)."""
    from statetime.fem.system import DiscreteSystem

    system = DiscreteSystem(problem, problem.aero(0.0), assembly.nodal_values(problem, u))
    info["residual_floor"] = floor = system.roundoff_floor(u)
    return floor


def sample_slabs(solution: StateTimeSolution, t: NDArray, side: NDArray, comm,
                 per_rank: list[dict]) -> tuple[States, dict]:  # fmt: skip
    """:func:`sample` and the mesh's indicators spread over the ranks of a distributed solve
    (every rank holds the whole nodal solution): rank p recovers the rates of its slab's
    elements and of the element before it, samples the rows from its slab's start (a row on the
    boundary included: its post-pulse rate is the slab's first element's) to the next slab's,
    and every rank gathers all rows in time order. ``per_rank``: the ranks' slabs."""
    from mpi4py import MPI

    mesh, rank = solution.problem.mesh, comm.Get_rank()
    lo, hi = per_rank[rank]["slab"]
    tol = BOUNDARY_MATCH * t[-1]
    start = -np.inf if rank == 0 else mesh.boundaries[lo] - tol
    stop = np.inf if rank == comm.Get_size() - 1 else mesh.boundaries[hi] - tol
    rows = (t >= start) & (t < stop)
    part = dataclasses.replace(solution, elements=slice(max(lo - 1, 0), hi))
    mine = sample(part, t[rows], side[rows])
    # the slab's own elements, from the rates just recovered
    jumps = solution.problem.formulation.mesh_indicators(part, slice(lo, hi))
    parts = comm.allgather((mine.x, mine.v, mine.omega, mine.dcm))
    x, v, omega, dcm = (np.concatenate(field) for field in zip(*parts, strict=True))
    states = States(x=x, v=v, omega=omega, dcm=dcm, expansions=mine.expansions)  # the intervals': on every rank
    return states, {name: comm.allreduce(value, op=MPI.MAX) for name, value in jumps.items()}


def states_at(solution: StateTimeSolution, t: NDArray, side: NDArray) -> NDArray:
    """The model's states (n, n_y) at rows (t, side): the continuous solution of a state-time run."""
    return sample(solution, t, side).rows(solution.problem.state)


def sample(solution: StateTimeSolution, t: NDArray, side: NDArray) -> States:
    """States at sample rows (t, side), as the formulation reads its nodal solution
    (:meth:`statetime.fem.formulation.Formulation.sample`)."""
    return solution.problem.formulation.sample(solution, t, side)


# Measured seconds per element of one state-time solve on 2 cores (type200-15s, k = 2: 135,360
# elements, whole-flight Newton 18 s, march 5 s), scaled by the unknowns per element relative to its
# 30 (see estimate): a rough guide for ``statetime check``, not a promise.
SECONDS_PER_ELEMENT = {"newton": 1.35e-4, "sweep": 3.8e-5}


def memory_per_element(settings, model: str | None = None) -> float:
    """Bytes of linear algebra per element of ``[statetime]`` ``settings`` (the march sweeps blocks)."""
    backend = BACKENDS[settings.linear_solver] if settings.strategy == "newton" else BlockSweepSolver
    return backend.bytes_per_unknown * unknowns_per_element(settings, model)


def unknowns_per_element(settings, model: str | None = None) -> int:
    """Unknowns per element of ``[statetime]`` ``settings`` for ``model`` (None: the rigid body): 15 k (cG), 18 (k + 1)
    (dG); a generic formulation n_y k and n_y (k + 1)."""
    return formulation(settings.formulation, model).unknowns_per_element(settings.order)


def estimate(scenario, problems: list | None = None) -> list[str]:
    """What a state-time run of ``scenario`` needs, in words: mesh, unknowns, memory, time; what would
    make the run fail although the scenario is valid (a tolerance out of reach) goes into ``problems``."""
    st = scenario.statetime
    elements = resources.element_count(scenario)
    per_element = unknowns_per_element(st, scenario.model)
    unknowns = per_element * elements
    memory = resources.BASE_BYTES + sum(d.nbytes for d in StateTimeSolver().demands(scenario))  # as the run checks
    # per element the cost grows as its unknowns^1.5 (30 for the measured cG(2)): measured per element on
    # type200-3s, cG(3) / cG(2) 1.6 and dG(2) / cG(2) 2.3 (whole flight)
    seconds = SECONDS_PER_ELEMENT[st.strategy] * elements * (per_element / 30) ** 1.5
    return [
        f"mesh: {scenario.pulses.count + 1} intervals x {st.elements_per_interval} elements of order {st.order} = "
        f"{elements} elements",
        f"state-time unknowns: {unknowns} ({formulation(st.formulation, scenario.model).unknowns_formula} per element)",
        f"memory: about {resources.gib(memory)} ({st.linear_solver if st.strategy == 'newton' else 'block'} backend, "
        f"strategy {st.strategy}); this machine has {resources.gib(resources.available_memory())} available",
        f"time: about {seconds:.3g} s on 2 cores (from the measured 15 s flight; a guide, not a promise)",
        *(
            adapt.predicted_cost(
                scenario, seconds / elements, solve_nodal, per_element, memory_per_element(st, scenario.model), problems
            )
            if st.tolerance
            else []
        ),
    ]
