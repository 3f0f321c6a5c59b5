"""Command line: ``statetime run | check | solvers | suite | report | verify | bench`` (docs/reference/cli.md).

Exit codes: 0 success, 1 a gate failed or a solver did not converge, 2 bad input. Errors
are one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from pathlib import Path

from statetime.errors import RunDataError, ScenarioError, StatetimeError, UsageError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's default exit code is 2 as well; one line, no usage block
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _count(text: str) -> int:
    """An argument that counts something: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def _solver_name(text: str) -> str:
    """A registered solver's name (read when the option is used: --version reads no plugin)."""
    from statetime.errors import did_you_mean
    from statetime.solvers import registry

    known = registry()
    if text not in known:
        raise argparse.ArgumentTypeError(f"no solver named {text!r}{did_you_mean(text, known)}; known: "
                                         f"{', '.join(known)} (statetime solvers lists them)")  # fmt: skip
    return text


def build_parser() -> argparse.ArgumentParser:
    from statetime import __version__

    parser = _Parser(prog="statetime", description="State-time simulation of impulse-driven spinning rigid bodies.")
    parser.add_argument("--version", action="version", version=f"statetime {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    setting = {"action": "append", "default": [], "metavar": "KEY=VALUE",
               "help": "override a scenario key, validated like the file (statetime.order=3; repeatable)"}  # fmt: skip
    scenario_help = "scenario TOML file, or the name of a bundled one (type200-3s, scale/type200-15s)"

    run = sub.add_parser("run", help="solve one scenario with one solver")
    run.add_argument("scenario", type=Path, help=scenario_help)
    run.add_argument("--solver", type=_solver_name, default="statetime", help="the solver (default statetime)")
    run.add_argument("--out", type=Path, default=None, help="output folder (default out/NAME/SOLVER)")
    run.add_argument("--set", **setting)

    check = sub.add_parser("check", help="validate a scenario as run would, before any solving; print it resolved, "
                                         "with its mesh and cost estimate")  # fmt: skip
    check.add_argument("scenario", type=Path, help=scenario_help)
    check.add_argument("--solver", type=_solver_name, default="statetime",
                       help="the solver whose run to check (default statetime)")  # fmt: skip
    check.add_argument("--set", **setting)

    sub.add_parser("solvers", help="list the registered solvers and their options")
    schema = sub.add_parser("schema", help="print the scenario files' JSON Schema (draft 2020-12) for an editor")
    schema.add_argument("--out", type=Path, default=None, help="write it to this file instead of printing it")

    suite = sub.add_parser("suite", help="run scenarios with every solver, compare, report, gate")
    suite.add_argument(
        "paths", nargs="*", type=Path, help="scenario files or folders (default: the bundled scenarios, without scale/)"
    )
    suite.add_argument("--tag", default=None, help="only scenarios with this tag")
    suite.add_argument("--solvers", nargs="+", type=_solver_name, default=None,
                       help="the solvers to run (default all; a gate whose solver is not run makes the scenario "
                            "INCOMPLETE)")  # fmt: skip
    suite.add_argument("--out", type=Path, default=Path("out/suite"), help="output folder (default out/suite)")
    suite.add_argument("--set", **setting)
    suite.add_argument("--jobs", type=_count, default=1, help="runs solved in parallel processes")
    executor = {"choices": ["processes", "mpi"], "default": "processes",
                "help": "where independent runs go: local processes (--jobs), or the ranks of an MPI launch (mpiexec "
                        "-n N python -m mpi4py.futures -m statetime.reports.cli ... --executor mpi)"}  # fmt: skip
    suite.add_argument("--executor", **executor)
    suite.add_argument(
        "--resume",
        action="store_true",
        help="keep saved runs whose scenario, settings and checksum match; run the rest",
    )
    suite.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="exit 0 although a gate could not be evaluated (its solver was not selected)",
    )
    junit = {"type": Path, "default": None, "metavar": "FILE",
             "help": "also write the verdicts as JUnit XML (a test case per gate and per run) for CI"}  # fmt: skip
    suite.add_argument("--junit", **junit)

    report = sub.add_parser("report", help="rebuild the report pages from saved runs")
    report.add_argument("directory", type=Path, help="a suite output folder (with its suite.json)")
    report.add_argument(
        "--allow-incomplete",
        action="store_true",
        help="exit 0 although a gate could not be evaluated (its solver was not run)",
    )
    report.add_argument("--junit", **junit)

    verify = sub.add_parser("verify", help="refinement sweeps: observed orders of convergence")
    verify.add_argument(
        "scenario",
        nargs="?",
        type=Path,
        default=None,
        help="a scenario of your own to sweep (default: the built-in study problem)",
    )
    verify.add_argument("--orders", type=_count, nargs="+", default=[1, 2, 3], help="with a scenario: the orders k")
    verify.add_argument(
        "--elements",
        type=_count,
        nargs="+",
        default=None,
        help="with a scenario: elements per interval of each level (levels that do not resolve the rotation are "
        "left out; default: doublings from the coarsest that does, 4 levels or 3 with --quick)",
    )
    verify.add_argument("--set", **setting)
    verify.add_argument("--out", type=Path, default=Path("out/verify"), help="output folder (default out/verify)")
    verify.add_argument("--quick", action="store_true", help="fewer refinement levels")

    bench = sub.add_parser("bench", help="wall time and memory of the solvers")
    bench.add_argument("scenario", type=Path, help=scenario_help)
    bench.add_argument("--elements", type=_count, nargs="+", default=None, help="elements_per_interval values")
    bench.add_argument(
        "--solvers",
        nargs="+",
        type=_solver_name,
        default=["statetime"],
        help="table: the solvers to time (default statetime)",
    )
    bench.add_argument("--threads", type=_count, nargs="+", default=None, help="assembly thread counts to compare")
    bench.add_argument("--study", choices=["table", "work-precision", "scaling", "breakdown", "robustness",
                                           "parallel"], default="table",
                       help="what to measure (default table: one solve per solver and case)")  # fmt: skip
    bench.add_argument("--ranks", type=_count, nargs="+", default=[1, 2, 4, 8], help="parallel: MPI rank counts")
    bench.add_argument("--count", type=_count, default=500, help="robustness: random cases")
    bench.add_argument("--seed", type=int, default=1, help="robustness: seed of the case generator")
    bench.add_argument("--jobs", type=_count, default=None, help="robustness: processes (default every core)")
    bench.add_argument("--executor", **executor)
    bench.add_argument("--repeats", type=_count, default=3, help="work-precision: repeats per point (median)")
    bench.add_argument("--out", type=Path, default=None, help="study output folder (default out/bench/NAME)")
    bench.add_argument("--quick", action="store_true", help="fewer points (for a smoke test)")
    bench.add_argument("--family", action="append", default=None,
                       help="work-precision: only the configurations whose family contains this text (repeatable; "
                            "SciPy DOP853, the matched curve, is always kept)")  # fmt: skip
    bench.add_argument("--set", **setting)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM (a batch system stopping the job): unwound like Ctrl-C, so that locks and partial
    files are cleaned up on the way out."""


def _terminate(signum, frame):
    raise Terminated()


def _speaks() -> bool:
    """Whether this process prints: every serial run, and rank 0 alone under an MPI launcher."""
    from statetime.running.parallel import world

    try:
        comm = world()
    except UsageError:
        return True
    return comm is None or comm.Get_rank() == 0


def _say(message: str) -> None:
    if _speaks():
        print(message, file=sys.stderr, flush=True)


def _schema(out: Path | None) -> int:
    """``statetime schema``: the JSON Schema of scenario files, from the keys' declarations."""
    import json

    from statetime.scenario.schema import json_schema

    text = json.dumps(json_schema(), indent=2) + "\n"
    if out is None:
        sys.stdout.write(text)
        return 0
    try:
        out.write_text(text)
    except OSError as exc:
        raise UsageError(f"--out: cannot write {out} ({exc.strerror or exc})") from None
    print(f"wrote {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    with contextlib.suppress(ValueError):  # only the main thread may set a handler (tests call main in threads)
        signal.signal(signal.SIGTERM, _terminate)
    try:
        from statetime.fem.assembly import resolve_threads
        from statetime.running.parallel import end_the_job_on_a_signal, world

        resolve_threads(None)  # a bad STATETIME_THREADS is bad input before any work
        spread = getattr(args, "executor", "processes") == "mpi"
        if world() is not None:
            with contextlib.suppress(ValueError):  # the main thread only
                end_the_job_on_a_signal(world())
        if world() is not None and args.command != "run" and not spread:
            raise UsageError(
                f"statetime {args.command} is not distributed: run it without mpiexec (suite and the "
                "robustness study spread over ranks with python -m mpi4py.futures ... --executor mpi)"
            )
        if args.command == "run":
            return _run(args)
        if args.command == "check":
            return _check(args)
        if args.command == "solvers":
            return _solvers()
        if args.command == "schema":
            return _schema(args.out)
        if args.command == "suite":
            from statetime.reports.runner.suite import run_suite

            return run_suite(args.paths, tag=args.tag, solvers=args.solvers, out=args.out, jobs=args.jobs,
                             resume=args.resume, allow_incomplete=args.allow_incomplete,
                             settings=_settings(args.set), executor=args.executor, junit=args.junit)  # fmt: skip
        if args.command == "report":
            from statetime.reports.runner.suite import rebuild_reports

            return rebuild_reports(args.directory, allow_incomplete=args.allow_incomplete, junit=args.junit)
        if args.command == "verify":
            from statetime.reports.runner.verify import run_verification

            scenario = None
            if args.scenario is not None:
                from statetime.scenario.load import load_scenario

                scenario = load_scenario(args.scenario, _settings(args.set))
            return run_verification(args.out, quick=args.quick, scenario=scenario, orders=args.orders,
                                    levels=args.elements)  # fmt: skip
        if args.command == "bench":
            from statetime.reports.runner.bench import run_bench

            return run_bench(
                args.scenario,
                elements=args.elements,
                solvers=args.solvers,
                threads=args.threads,
                study=args.study,
                repeats=args.repeats,
                out=args.out,
                quick=args.quick,
                count=args.count,
                seed=args.seed,
                jobs=args.jobs,
                ranks=args.ranks,
                settings=_settings(args.set),
                executor=args.executor,
                families=args.family,
            )
    except (ScenarioError, RunDataError, UsageError) as exc:
        _say(f"statetime: error: {exc}")
        return EXIT_BAD_INPUT
    except StatetimeError as exc:
        _say(f"statetime: failed: {exc}")
        return EXIT_FAILED
    except Terminated:
        _say("statetime: terminated (SIGTERM); no partial result was kept")
        return 143
    except KeyboardInterrupt:
        _say("statetime: interrupted (no partial result was kept)")
        return 130
    except MemoryError:
        _say("statetime: failed: out of memory (the estimate of statetime.running.resources was too low: please "
             "report the scenario)")  # fmt: skip
        return EXIT_FAILED
    except OSError as exc:  # disk full, a name too long, a folder made read-only under us: one line, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        _say(f"statetime: failed: {where}{exc.strerror or exc}")
        return EXIT_FAILED
    return EXIT_BAD_INPUT


def _run(args) -> int:
    from contextlib import ExitStack

    from statetime.running.outputs import claim
    from statetime.running.parallel import world
    from statetime.solvers import preflight, run_solver, solver_class

    scenario = preflight(args.scenario, args.solver, _settings(args.set))  # before the folder is touched
    out = args.out or Path("out") / scenario.name / args.solver
    comm = world()
    root = comm is None or comm.Get_rank() == 0
    if comm is not None and not solver_class(args.solver).distributed:
        if not root:
            return EXIT_OK  # a serial solver under mpiexec: rank 0 runs it
        comm = None
    with ExitStack() as owned:
        error = None
        if root:  # rank 0 owns the folder: checked writable, locked, stale files removed, before the solve
            try:
                owned.enter_context(claim(out))
            except UsageError as exc:
                error = str(exc)
        if comm is not None:
            error = comm.bcast(error, root=0)
        if error:
            if root:
                print(f"statetime: error: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
        trajectory = run_solver(args.solver, scenario, progress=sys.stderr if root else None)
        if not root:
            return EXIT_OK if trajectory.ok else EXIT_FAILED
        trajectory.write(out, scenario)
    if not trajectory.ok:
        print(f"statetime: {args.solver} {trajectory.status} on {scenario.name}: {trajectory.message}", file=sys.stderr)
        print(f"wrote {out / 'run.json'} (status {trajectory.status})", file=sys.stderr)
        return EXIT_FAILED
    for warning in trajectory.info.get("warnings", []):
        print(f"statetime: warning: {warning}", file=sys.stderr)
    wall = trajectory.info.get("wall_time_s", float("nan"))
    ranks = f" on {comm.Get_size()} ranks" if comm is not None else ""
    print(f"{scenario.name}: {args.solver} converged{ranks} in {wall:.2f} s; {trajectory.final_words()}; "
          f"wrote {out}")  # fmt: skip
    return EXIT_OK


def _settings(assignments: list[str]) -> dict:
    """``--set KEY=VALUE`` arguments as {key path: value}."""
    from statetime.scenario.load import parse_assignment

    return dict(parse_assignment(text) for text in assignments)


def _check(args) -> int:
    """``statetime check``: every refusal ``run`` can make before it solves (:func:`preflight`, the
    same function), then the resolved scenario (every key, defaults included) as TOML and what a
    state-time run of it needs."""
    from statetime.fem.solver import estimate
    from statetime.results.checks import predicted_out_of_model, predicted_unresolved
    from statetime.scenario.load import to_toml
    from statetime.solvers import preflight

    scenario = preflight(args.scenario, args.solver, _settings(args.set))
    print(to_toml(scenario.to_document()))
    problems: list[str] = []
    for line in estimate(scenario, problems):
        print(f"# {line}")
    outside = predicted_out_of_model(scenario)
    if outside:  # valid, but every solver's check would refuse the flight at its first sample
        print(f"# {scenario.source}: valid, but every solver would report it out_of_model: {outside}")
        return EXIT_FAILED
    problem = predicted_unresolved(scenario) if args.solver in (None, "statetime") else None
    if problems and args.solver in (None, "statetime"):  # valid, but the run would fail: say so now
        print(f"# {scenario.source}: valid, but a state-time run would fail: {problems[0]}")
        return EXIT_FAILED
    if problem:  # valid, but the state-time run would be reported unresolved: say so now, not after it
        print(f"# {scenario.source}: valid, but a state-time run would be unresolved: {problem}")
        return EXIT_FAILED
    print(f"# {scenario.source}: valid")
    return EXIT_OK


def _solvers() -> int:
    """``statetime solvers``: every registered solver, its role and its options."""
    from statetime.solvers import option_table, solver_class, solver_names

    for name in solver_names():
        cls = solver_class(name)
        print(f"{name}: {cls.label} ({cls.role}){' - ' + cls.__doc__.strip().splitlines()[0] if cls.__doc__ else ''}")
        for row in option_table(cls):
            print(f"  {row['option']:22s} {row['type']:10s} default {row['default']!s:12s} {row['unit']:8s} "
                  f"{row['meaning']}")  # fmt: skip
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
