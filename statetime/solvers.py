"""The solver interface and the registry of solvers by name.

Every solver of the project, state-time or time-marching, is a subclass of :class:`Solver`
and meets this contract (numbered, as SciPy's ``OdeSolver`` does):

1. It lives in one module and has one line in :data:`BUILTIN` (``name: "module:Class"``), or
   an entry point of its distribution in the group ``statetime.solvers``. Nothing else names
   it: the command line, the suite, the figures and the gates read its class attributes. A
   plugin's class is checked against this contract when it is first loaded (its ``name`` is
   its entry point's; it takes neither gate role; its options override scenario keys that
   exist); one that breaks it is skipped with a warning (:mod:`statetime.running.plugins`).
2. Class attributes: ``name`` (registry key, output folder), ``label`` (legend text),
   ``style`` (matplotlib line keywords), ``role`` (``"state-time"`` or ``"reference"``),
   ``gate_reference`` (the gates compare against it: exactly one solver), ``gated`` (its
   result is what the gates judge: exactly one solver), ``options`` (each keyword option
   and the scenario setting it overrides, ``"section.key"``, or None for a run option that
   is not part of the scenario, like assembly threads), ``traces_memory`` (its solve can
   record the traced heap peak when asked, ``solve(..., trace_memory=True)``: tracing every
   allocation slows a solve by up to 1.5x, so no timed run traces).
3. :meth:`Solver._solve` solves the model of ``docs/formulation.md`` for
   ``run.scenario``, applies the pulse jumps, and returns :class:`States` at the run's
   sample rows (both one-sided limits at a pulse). It records solver facts (iterations,
   evaluations, unknowns) into ``info``. It raises :class:`ConvergenceError` or
   :class:`SolverError` on failure and never returns a failed solve as states.
4. :meth:`Solver.solve` is the template and is not overridden: it resolves the options
   once into a frozen :class:`Run` (an option that overrides a scenario setting is applied
   to the scenario itself and validated like the file, so the mesh, the sample grid and
   run.json all see it), measures wall time and memory, adds the aerodynamic columns, and
   turns a failure into ``Trajectory.failed`` (or raises, with ``throw=True``).
5. Before any work the template checks what the run will need (:meth:`Solver.demands`,
   checked by :mod:`statetime.running.resources`: memory against what the machine has, fixed step
   counts against ``[limits] max_steps``) and rejects what cannot fit with a ScenarioError
   naming the key. During the solve, ``run.budget`` (:class:`statetime.running.budget.Budget`)
   counts the solver's steps and wall time: a solver calls ``run.budget.spend`` per unit
   of work and stops with :class:`BudgetError` when ``[limits]`` is spent.
6. The template then runs the a-posteriori checks of :mod:`statetime.results.checks` on the result
   (finite states, the flight inside the aerodynamic model's range and, for a solver that
   records ``info["mesh"]``, a mesh that resolves the motion): a result that fails them is
   reported with status "unresolved", "out_of_model" or "failed", never as converged. Before
   that, the states themselves must be states: ``States`` of the run's row count, each array
   of its shape and finite (:func:`statetime.results.checks.states_problem`); a solver that returns
   anything else has failed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import threading
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

import statetime.running.resources as resources
from statetime.errors import (
    CallerError,
    ConvergenceError,
    ResultError,
    ScenarioError,
    SolverError,
    StatetimeError,
    UnknownSolverError,
    UsageError,
    did_you_mean,
)
from statetime.models import model_class
from statetime.results.checks import assess, result_problem, states_problem
from statetime.results.continuous import ContinuousSolution
from statetime.results.events import as_events, locate, truncated
from statetime.results.postprocess import trajectory_from_states
from statetime.results.trajectory import RIGID_FIELDS, Trajectory
from statetime.running.budget import Budget, watchdog
from statetime.running.plugins import Plugin, PluginError, load, plugins, warn
from statetime.running.runinfo import measured
from statetime.sampling import requested_rows, requested_times, sample_grid, with_pulse_sides
from statetime.scenario.load import load_scenario, with_settings
from statetime.scenario.model import Scenario

# name -> "module:Class", in run and report order. Adding a solver: one module, one line; or,
# from a distribution of one's own, an entry point in the group "statetime.solvers"
# (``radau = mypackage.radau:RadauSolver``), which the command line, the suite and the pages see.
BUILTIN: dict[str, str] = {
    "statetime": "statetime.fem.solver:StateTimeSolver",
    "scipy": "statetime.reference.scipy_ref:ScipySolver",
    "exudyn": "statetime.reference.exudyn_ref:ExudynSolver",
    "parareal": "statetime.reference.parareal:PararealSolver",
    "dop853": "statetime.reference.compiled:CompiledDOP853Solver",
    "dopri5": "statetime.reference.compiled:CompiledRK45Solver",
    "diffrax": "statetime.reference.diffrax_ref:DiffraxSolver",
}
PLUGIN_GROUP = "statetime.solvers"


def plugin_solvers() -> dict[str, Plugin]:
    """The installed solver plugins whose names may be used (statetime.running.plugins), not yet imported."""
    return plugins(PLUGIN_GROUP, tuple(BUILTIN))


def registry() -> dict[str, str]:
    """name -> "module:Class": the built-ins, then the plugins (whose classes are checked when first
    loaded: :func:`solver_class`)."""
    return {**BUILTIN, **{name: plugin.target for name, plugin in plugin_solvers().items()}}


WARMED: set[type] = set()  # the solver classes whose compiled parts this process has prepared


@dataclass(frozen=True)
class Run:
    """One resolved run: the scenario with every override applied, the sample rows and the
    run options that are not scenario settings. Built once by :meth:`Solver.resolve`.

    t : ndarray, shape (n,) - sample times, s (a pulse time twice); side : (n,) int.
    """

    scenario: Any
    t: NDArray
    side: NDArray
    options: dict = field(default_factory=dict)
    budget: Budget | None = None
    # the indices of the rows the caller asked for (t_eval), or None: all of them. The solver samples the
    # scenario's own grid as well, so that the checks see the whole flight
    keep: NDArray | None = None
    dense: bool = False  # the caller wants the solver's dense output (dense_output=True, or events)


@dataclass(frozen=True)
class States:
    """Sampled states that :meth:`Solver._solve` returns, time-first: the model's states ``y``
    (n, n_y) in its fields' order; or, for the rigid body (the fields x, v, C, w), its fields by name:
    x, v (n, 3) in N; omega (n, 3) in D; dcm (n, 3, 3). ``expansions`` (P + 1, 4): the sliding
    expansion point (v_h, c_h) of every interval, or None when the model does not slide."""

    x: NDArray | None = None
    v: NDArray | None = None
    omega: NDArray | None = None
    dcm: NDArray | None = None
    expansions: NDArray | None = None
    # the solver's continuous solution, if it has one: (evaluate, breaks, kind) of
    # statetime.results.continuous.ContinuousSolution
    dense: tuple | None = None
    y: NDArray | None = None

    def rows(self, layout) -> NDArray:
        """The states as rows of the model's state ``layout`` (n, n_y)."""
        if self.y is not None:
            return np.asarray(self.y, dtype=float)
        n = len(np.asarray(self.x))
        y = np.empty((n, layout.size))
        for name, value in zip(RIGID_FIELDS, (self.x, self.v, self.dcm, self.omega), strict=True):
            y[:, layout[name]] = np.asarray(value, dtype=float).reshape(n, -1)
        return y


class Solver:
    """Base class of every solver (see the module docstring for the contract)."""

    name: ClassVar[str]
    label: ClassVar[str]
    style: ClassVar[dict]
    role: ClassVar[str] = "reference"
    gate_reference: ClassVar[bool] = False
    gated: ClassVar[bool] = False
    options: ClassVar[dict[str, str | None]] = {}
    # the options that are not scenario settings: name -> (type, default, unit, meaning)
    run_options: ClassVar[dict[str, tuple[str, Any, str, str]]] = {}
    traces_memory: ClassVar[bool] = False
    distributed: ClassVar[bool] = False  # runs on every rank of an MPI launch (mpiexec -n P)
    in_suite: ClassVar[bool] = True  # run by a suite that names no solvers (False: only when asked for)
    # the models (statetime.models.MODELS) it can fly; None: any, through the Model interface alone
    models: ClassVar[tuple[str, ...] | None] = ("rigid_body",)

    # -- to implement
    @classmethod
    def flown(cls) -> str:
        """The models it flies, in words (its refusal of another says them)."""
        return ", ".join(map(repr, cls.models)) if cls.models is not None else "any model"

    @classmethod
    def flies_model(cls, model) -> bool:
        """Whether it can fly the model class ``model`` (default: :attr:`models` names it, or is None)."""
        return cls.models is None or model.name in cls.models

    def _solve(self, run: Run, info: dict) -> States:
        raise NotImplementedError

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) what this solver's first solve would, on a tiny
        problem, so that the timed solve is the solve. Called once per process and class."""

    def settings(self, run: Run) -> dict:
        """The settings that shaped the result, for run.json."""
        return {}

    def demands(self, scenario) -> list[resources.Demand]:
        """What a run of ``scenario`` will need (memory, fixed step counts), before any work."""
        return [resources.sample_demand(scenario)]

    # -- the template
    def resolve(self, scenario, options: dict, progress=None, *, t_eval=None, dense: bool = False) -> Run:
        """Apply ``options`` once: scenario overrides into a validated copy of the scenario,
        the rest into the run options; check the run's demands; the sample rows: the scenario's
        grid, and the times of ``t_eval`` among them. Unknown options raise ``TypeError``; a run
        that cannot fit raises ScenarioError; a bad ``t_eval`` UsageError."""
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            hints = [f"{name!r}{did_you_mean(name, self.options)}" for name in unknown]
            raise CallerError(f"{self.name} takes no option {', '.join(hints)}; its options: {', '.join(self.options)}")
        overrides = {self.options[k]: v for k, v in options.items() if v is not None and self.options[k]}
        run_options = {k: v for k, v in options.items() if v is not None and not self.options[k]}
        scenario = with_overrides(scenario, overrides)
        self.check_resources(scenario)
        t, side = sample_grid(scenario)
        keep = None
        if t_eval is not None:
            wanted, pulse_times = requested_times(scenario, t_eval), np.asarray(scenario.pulses.times, dtype=float)
            t, side = with_pulse_sides(np.union1d(t, wanted), pulse_times)
            keep = requested_rows(t, wanted, pulse_times)
        budget = Budget(scenario.limits, self.name, scenario.duration, progress)
        return Run(scenario=scenario, t=t, side=side, options=run_options, budget=budget, keep=keep, dense=dense)

    def check_resources(self, scenario) -> None:
        """Raise ScenarioError if this solver cannot fly ``scenario``'s model or a run of it cannot fit
        (statetime.running.resources)."""
        if not flies(type(self), scenario.model):
            flown = ", ".join(n for n in solver_names() if flies(solver_class(n), scenario.model))
            theirs = self.flown()
            raise ScenarioError(scenario.source, "model", f"solver {self.name!r} flies {theirs}, not "
                                f"{scenario.model!r}; the solvers that fly it: {flown}")  # fmt: skip
        resources.check(scenario, self.name, self.demands(scenario))

    def prepare(self, progress=None) -> float:
        """:meth:`warm_up` once per process and class; returns the seconds it took (0 after the
        first call). ``progress``: where to say that it is happening (the first run after an
        install compiles, the later ones load numba's cache)."""
        cls = type(self)
        if cls in WARMED:
            return 0.0
        started = time.perf_counter()
        WARMED.add(cls)  # before: a warm-up may solve with this solver itself
        with _said_if_slow(progress, f"statetime: compiling the {self.label} kernels (once after an install, then "
                           "cached; not part of the solve's time)", cls.warm_up is not Solver.warm_up):  # fmt: skip
            self.warm_up()
        return time.perf_counter() - started

    def solve(self, scenario, *, throw: bool = False, progress=None, trace_memory: bool = False, t_eval=None,
              events=None, dense_output: bool = False, **options) -> Trajectory:  # fmt: skip
        """Solve ``scenario``; keyword options override its settings (see ``options``).

        Returns a converged Trajectory on the scenario's sample grid, or a failed one with
        the reason (``throw=True``: raise :class:`ConvergenceError` / :class:`SolverError`).
        ``progress``: a text stream for a periodic progress line (long runs).
        ``trace_memory``: also record the traced heap peak (``peak_memory_mb``) where the
        solver ``traces_memory``; its ``wall_time_s`` then includes the tracing's cost.
        ``t_eval``: report these times (s, increasing) instead of the sample grid, one row each, as
        solve_ivp's; at a pulse time the state after the pulse, both limits (before, after) where the
        time is given twice; the checks still read the whole grid.
        ``events``: event functions g(t, y) or their names (:mod:`statetime.results.events`); their
        occurrences go into ``t_events`` / ``y_events`` and run.json; a terminal one ends the flight.
        ``dense_output``: keep the solver's own continuous solution where it has one only on
        request (SciPy's per-step interpolants); a state-time run always has its element polynomials.
        """
        if not isinstance(scenario, Scenario):
            raise CallerError(f"{type(self).__name__}.solve takes a Scenario (statetime.load_scenario makes one), "
                            f"got {type(scenario).__name__}")  # fmt: skip
        events = as_events(events, model_class(scenario.model).events)
        run = self.resolve(scenario, options, progress, t_eval=t_eval, dense=dense_output or bool(events))
        info: dict = {"settings": {**self.settings(run), **run.options}, "solver_code": solver_code(self.name),
                      "compile_s": self.prepare(progress)}  # fmt: skip
        run.budget.restart()  # the budget and the progress lines count the solve, not the compilation
        try:
            with measured(info, trace_memory=trace_memory and self.traces_memory), watchdog(run.budget):
                states = self._solve(run, info)
            layout = model_class(run.scenario.model).state
            problem = states_problem(states, len(run.t), layout)
            if problem:
                raise SolverError(f"{self.name} returned no valid result: {problem}")
        except (ConvergenceError, SolverError) as exc:
            if throw:
                raise
            status = exc.status if isinstance(exc, ResultError) else "failed"
            return Trajectory.failed(self.name, str(exc), info, status=status, model=run.scenario.model)
        info["steps"] = run.budget.steps
        info["counts"] = {"nfev": None, "njev": None, "nlu": None, **info.get("counts", {}), "steps": run.budget.steps}
        trajectory = trajectory_from_states(run.scenario, self.name, run.t, run.side, states.rows(layout),
                                            expansions=states.expansions, info=info)  # fmt: skip
        verdict = assess(run.scenario, trajectory, mesh=info.get("mesh"))
        if verdict.warnings:
            # the trajectory holds its own copy of info; the solver's own warnings stay
            trajectory.info["warnings"] = [*trajectory.info.get("warnings", []), *verdict.warnings]
        if verdict.status is None:
            return finished(run, trajectory, states, events)
        if throw:
            raise ResultError(verdict.status, verdict.message)
        return Trajectory.failed(self.name, verdict.message, info, status=verdict.status, model=run.scenario.model)


# A warm-up served by numba's cache takes well under a second; one that compiles, tens of seconds.
SLOW_WARM_UP_S = 1.0


@contextlib.contextmanager
def _said_if_slow(progress, line: str, may_be_slow: bool):
    """Print ``line`` to ``progress`` if the block is still running after SLOW_WARM_UP_S: a user waits
    on a compilation with the reason in view, and a run the cache serves says nothing."""
    if progress is None or not may_be_slow:
        yield
        return
    timer = threading.Timer(SLOW_WARM_UP_S, lambda: print(line, file=progress, flush=True))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def finished(run: Run, trajectory: Trajectory, states: States, events: list) -> Trajectory:
    """A converged run as the caller asked for it: with its continuous solution (``sol``), its
    events located on it (a terminal one ends the flight there), and only the ``t_eval`` rows."""
    if states.dense is not None:
        evaluate, breaks, kind = states.dense
        sol = ContinuousSolution(run.scenario, trajectory.solver, evaluate, np.asarray(breaks, dtype=float), kind,
                                 states.expansions)  # fmt: skip
        trajectory = dataclasses.replace(trajectory, sol=sol)
    stop = None
    if events:
        records, stop = locate(trajectory, events)
        trajectory.info["events"] = records
        if stop is not None:
            trajectory.info["terminated"] = stop
            message = f"terminal event {stop['event']} at t = {stop['t']:.9g} s"
            trajectory = dataclasses.replace(trajectory, message=message)
    if run.keep is not None:
        keep = run.keep if stop is None else run.keep[run.t[run.keep] <= stop["t"]]
        fields = ("t", "side", "y", "derived")
        return dataclasses.replace(trajectory, **{f: getattr(trajectory, f)[keep] for f in fields})
    return trajectory if stop is None else truncated(trajectory, stop)


def with_overrides(scenario, overrides: dict[str, Any]):
    """``scenario`` with settings replaced (keys ``"section.key"``), validated as a file
    would be: a bad override is a :class:`ScenarioError` naming the key."""
    return with_settings(scenario, overrides, origin="an override of the scenario's value")


def option_table(cls: type[Solver]) -> list[dict]:
    """Each option of a solver class: option, the scenario key it overrides (or "run option"),
    type, default, unit and meaning (from the scenario model's fields and ``run_options``)."""
    import dataclasses
    import typing

    from statetime.scenario.model import Scenario

    sections = {f.name: f.type for f in dataclasses.fields(Scenario)}
    rows = []
    for option, target in cls.options.items():
        if target is None:
            kind, default, unit, meaning = cls.run_options.get(option, ("-", None, "-", "run option"))
            rows.append({"option": option, "key": "run option", "type": kind, "default": default, "unit": unit,
                         "meaning": meaning})  # fmt: skip
            continue
        section, name = target.split(".")
        model = typing.get_type_hints(Scenario)[section] if section in sections else None
        found = {f.name: f for f in dataclasses.fields(model)}[name]
        hint = typing.get_type_hints(model)[name]
        rows.append({"option": option, "key": target, "type": getattr(hint, "__name__", str(hint)),
                     "default": found.default, "unit": found.metadata.get("unit", "-"),
                     "meaning": found.metadata.get("meaning", "")})  # fmt: skip
    return rows


def solver_names() -> tuple[str, ...]:
    """Every usable solver, in run and report order: the built-ins, then the plugins that load and
    keep the contract (one that does not is skipped, with its warning)."""
    usable = list(BUILTIN)
    for name in plugin_solvers():
        try:
            solver_class(name)
        except PluginError as exc:
            warn(f"{exc}; skipped")
            continue
        if name not in usable:
            usable.append(name)
    return tuple(usable)


def requested_solvers(requested, what: str = "--solvers") -> tuple[str, ...]:
    """The ``requested`` solvers in run order, every one usable: a name that is not registered, or a
    plugin that cannot be loaded, is a UsageError (``what`` names the option) before any work, never
    a suite that quietly runs without it."""
    usable = solver_names()
    for name in requested:
        if name in usable:
            continue
        try:
            solver_class(name)
        except KeyError as exc:
            raise UsageError(f"{what}: {exc.args[0]}") from None
        except PluginError as exc:
            raise UsageError(f"{what}: {exc}") from None
    return tuple(name for name in usable if name in requested)


def solver_class(name: str) -> type[Solver]:
    """The class registered as ``name`` (its module is imported on first use). KeyError for an
    unknown name; PluginError (one line, naming the distribution) for a plugin that cannot be used."""
    known = registry()
    if name not in known:
        hint = did_you_mean(name, known)
        raise UnknownSolverError(f"no solver named {name!r}{hint}; known: {', '.join(known)}") from None
    return _load_class(name)


@functools.cache
def _load_class(name: str) -> type[Solver]:
    plugin = plugin_solvers().get(name)
    if plugin is None:
        return load(BUILTIN[name])
    try:
        cls = plugin.load()
        problem = contract_problem(cls, name)
        if problem:
            raise PluginError(f"{plugin.describe()}: {problem}")
    except PluginError as exc:
        if name not in BUILTIN:
            raise
        warn(f"{exc}; the built-in {name!r} runs instead")  # an override that cannot be used replaces nothing
        return load(BUILTIN[name])
    return cls


def contract_problem(cls, name: str) -> str | None:
    """Why a plugin's object breaks the Solver contract (module docstring), or None."""
    import dataclasses
    import typing

    if not (isinstance(cls, type) and issubclass(cls, Solver)):
        return f"names {cls!r}, which is not a subclass of statetime.solvers.Solver"
    if getattr(cls, "name", None) != name:
        return f"its class {cls.__name__} is named {getattr(cls, 'name', None)!r}, not its entry point's {name!r}"
    if name not in BUILTIN and (cls.gated or cls.gate_reference):
        return "declares gated or gate_reference: the gates judge the built-in state-time solver against SciPy"
    if cls.role not in ("state-time", "reference") or not isinstance(getattr(cls, "label", None), str):
        return f"needs a label (text) and a role 'state-time' or 'reference', got role {cls.role!r}"
    sections = typing.get_type_hints(Scenario)
    for option, target in dict(cls.options).items():
        if target is None:
            continue
        section, _, key = str(target).partition(".")
        model = sections.get(section)
        if not (dataclasses.is_dataclass(model) and key in {f.name for f in dataclasses.fields(model)}):
            return f"its option {option!r} overrides {target!r}, which is no scenario key"
    return None


def solver_code(name: str) -> dict:
    """Where a solver's code comes from, for run.json and ``--resume``: a built-in is statetime's own
    source (``code_hash``); a plugin its distribution, version and the SHA-256 of its module."""
    plugin = plugin_solvers().get(name)
    if plugin is None:
        return {"builtin": name}
    return {"distribution": plugin.distribution, "version": plugin.version, "module_sha256": plugin.code_hash()}


def preflight(path, solver: str, settings: dict | None = None):
    """Every refusal a run of ``solver`` makes before it solves, in one place for ``run`` and
    ``check``: the file and its ``--set`` overrides validated, the solver loaded (a plugin's
    contract), and its run resolved (options, memory and step budgets, backend capabilities).
    Returns the scenario; raises ScenarioError / UsageError naming the file and key."""
    scenario = load_scenario(path, settings)
    get_solver(solver).resolve(scenario, {})
    return scenario


def flies(cls: type[Solver], model: str) -> bool:
    """Whether the solver class ``cls`` can fly the model named ``model``."""
    return cls.flies_model(model_class(model))


def get_solver(name: str) -> Solver:
    return solver_class(name)()


def run_solver(name: str, scenario, *, throw: bool = False, **options) -> Trajectory:
    """Solve ``scenario`` with the named solver; a failure comes back as a failed Trajectory.

    Whatever the solver is, what comes back is checked before it can be called converged, and a
    solver that crashes (any exception but bad input, an interrupt or running out of memory) has
    failed: one line, never a traceback. The template (:meth:`Solver.solve`) checks the states
    and holds the solve to its wall time itself; a solver with a ``solve`` of its own (a plugin's)
    gets the same here (:func:`statetime.results.checks.result_problem`, the watchdog)."""
    solver = get_solver(name)
    own = type(solver).solve is not Solver.solve
    guard = watchdog(Budget(scenario.limits, name, scenario.duration)) if own else contextlib.nullcontext()
    try:
        with guard:
            trajectory = solver.solve(scenario, throw=throw, **options)
    except (StatetimeError, MemoryError):  # bad input, a caller's mistake, or a failure raised as asked
        raise
    except Exception as exc:
        if throw:
            raise
        return Trajectory.failed(name, f"{name} crashed: {type(exc).__name__}: {exc}", model=scenario.model)
    problem = result_problem(trajectory, scenario.duration, scenario.model) if own else None
    if problem:
        message = f"{name} returned no valid result: {problem}"
        if throw:
            raise SolverError(message)
        info = trajectory.info if isinstance(trajectory, Trajectory) else {}
        return Trajectory.failed(name, message, info, model=scenario.model)
    return trajectory


def gate_pair() -> tuple[str, str]:
    """(the solver the gates judge, the solver they compare it against)."""
    names = solver_names()
    gated = [n for n in names if solver_class(n).gated]
    reference = [n for n in names if solver_class(n).gate_reference]
    if len(gated) != 1 or len(reference) != 1:
        raise UsageError(f"the solvers must have exactly one gated solver and one gate reference, got {gated} and "
                         f"{reference} (a plugin that replaces a built-in must keep its role)")  # fmt: skip
    return gated[0], reference[0]


def comparison_pairs(names: tuple[str, ...] | None = None) -> tuple[tuple[str, str], ...]:
    """Ordered (target, reference) pairs that the reports compare: every solver against the
    gate reference, and every state-time solver against every other reference."""
    names = tuple(names or solver_names())
    _, gate_ref = gate_pair()
    pairs = []
    for a in names:
        for b in names:
            if a == b:
                continue
            against_gate = b == gate_ref
            cross = solver_class(a).role == "state-time" and solver_class(b).role == "reference"
            if against_gate or cross:
                pairs.append((a, b))
    return tuple(pairs)
