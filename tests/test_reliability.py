"""Reliability (issue 10): bounded work, atomic outputs, reports that do not certify damaged
data, bad input that never crashes, names that are not paths. One test per class of defect,
each with the reproducer that found it."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from conftest import MINIMAL, SCENARIOS, scenario

from statetime import scenario_from_dict
from statetime.errors import RunDataError, ScenarioError, UsageError
from statetime.reports.cli import main
from statetime.reports.runner.suite import rebuild_reports, run_suite
from statetime.results.trajectory import Trajectory
from statetime.running import resources
from statetime.running.budget import Budget
from statetime.running.outputs import LOCK, claim
from statetime.solvers import get_solver

STATETIME = str(Path(sys.executable).with_name("statetime"))


def document(name="type200-reduced-spin", **sections):
    doc = scenario(name).to_document()
    for path, value in sections.items():
        section, key = path.split("__")
        doc.setdefault(section, {})[key] = value
    return doc


def build(doc, source="<test>"):
    return scenario_from_dict(doc, source=source)


def one_line_exit_2(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "Traceback" not in err, err
    return err


# -- bounded work ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("solver", "sections", "key", "words"),
    [
        ("statetime", {"statetime__elements_per_interval": 1_000_000}, "statetime.elements_per_interval",
         "statetime needs about 158 GiB (3.9e+08 unknowns)"),
        ("exudyn", {"reference__exudyn_step": 1e-10}, "reference.exudyn_step", "more than limits.max_steps"),
    ],
)  # fmt: skip
def test_a_run_that_cannot_fit_is_rejected_before_any_work(solver, sections, key, words):
    sc = build(document(**sections))
    started = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        get_solver(solver).solve(sc)
    assert time.perf_counter() - started < 1.0  # nothing was allocated or integrated
    assert info.value.key == key and words in str(info.value)


def test_the_memory_estimate_is_checked_against_what_is_available():
    sc = scenario("type200-3s")
    demands = get_solver("statetime").demands(sc)
    need = resources.BASE_BYTES + sum(d.nbytes for d in demands)
    assert 100 * 2**20 < need < 1 * 2**30  # measured: 135 MiB traced, about 0.4 GiB resident
    resources.check(sc, "statetime", demands, memory=need)
    with pytest.raises(ScenarioError, match=r"statetime needs about 0\.\d+ GiB \(4\.38e\+05 unknowns\)"):
        resources.check(sc, "statetime", demands, memory=need / 2)


@pytest.mark.parametrize(
    ("text", "key", "words"),
    [
        ("rate = 1e9\nlinear_impulse = [0.02, 0.0, 0.0]", "pulses.rate", "gives 4e+08 pulses; at most 1000000"),
        ("rate = 10.0\ncount = 10000000", "pulses.count", "must be <= 1000000"),
    ],
)  # fmt: skip
def test_pulse_trains_are_counted_before_they_are_built(write_toml, text, key, words):
    path = write_toml(MINIMAL.replace("rate = 10.0\nlinear_impulse = [0.02, 0.0, 0.0]", text))
    started = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        from statetime import load_scenario

        load_scenario(path)
    assert time.perf_counter() - started < 0.5 and info.value.key == key and words in str(info.value)


@pytest.mark.parametrize("solver", ["statetime", "scipy", "exudyn"])
def test_every_solver_stops_when_its_step_budget_is_spent(solver):
    doc = document(limits__max_steps=3, reference__exudyn_integrator="DOPRI5")
    traj = get_solver(solver).solve(build(doc))
    assert traj.status == "failed" and "spent its step budget (limits.max_steps = 3" in traj.message


def test_the_wall_budget_stops_newton_and_keeps_the_stage_history():
    traj = get_solver("statetime").solve(build(document(limits__wall_time=1e-3)))
    assert traj.status == "failed" and "wall-time budget (limits.wall_time = 0.001 s" in traj.message
    assert traj.info["stages"][0]["iterations"] >= 1  # a stopped run keeps what it did
    march = get_solver("statetime").solve(build(document(limits__wall_time=1e-3)), strategy="sweep")
    assert march.status == "failed" and "marching window 1 of 13" in march.message


@pytest.mark.parametrize("solver", ["statetime", "scipy", "exudyn"])
def test_solvers_stop_where_the_flight_leaves_the_model(solver):
    """Once SciPy shrank its steps for 11 minutes past the model's range; now a watcher stops
    the references at the first step outside it (here a 115 m/s jump at 0.25 s)."""
    doc = document()
    doc["pulses"] = {"times": [0.25], "linear_impulse": [6.0, 0.0, 0.0]}
    traj = get_solver(solver).solve(build(doc))
    assert traj.status == "out_of_model" and "speed = 115.2 m/s" in traj.message
    t = float(traj.message.split("t = ")[1].split(" s")[0])
    assert 0.25 <= t <= 0.2501


def test_progress_lines_on_long_runs(monkeypatch):
    import io

    import statetime.running.budget

    monkeypatch.setattr(statetime.running.budget, "PROGRESS_PERIOD", 0.0)
    stream = io.StringIO()
    traj = get_solver("scipy").solve(scenario("type200-reduced-spin"), progress=stream)
    lines = stream.getvalue().splitlines()
    assert traj.ok and len(lines) > 10 and lines[-1].startswith("statetime: scipy ") and "of 0.5 s" in lines[-1]
    budget = Budget(scenario("ballistic-pulses").limits, "x", 1.0, progress=None)
    budget.spend(5)
    assert budget.steps == 5


# -- atomic, complete outputs ----------------------------------------------------------------------


@pytest.fixture(scope="module")
def good_run():
    return get_solver("scipy").solve(scenario("type200-reduced-spin"), throw=True)


def test_run_json_records_and_read_verifies_the_trajectory(tmp_path, good_run):
    sc = scenario("type200-reduced-spin")
    good_run.write(tmp_path, sc)
    record = json.loads((tmp_path / "run.json").read_text())
    assert record["trajectory"]["rows"] == len(good_run.t) and len(record["trajectory"]["sha256"]) == 64
    assert record["trajectory"]["t_end"] == 0.5
    assert not list(tmp_path.glob(".*"))  # no temporary file left
    csv = tmp_path / "trajectory.csv"
    lines = csv.read_text().splitlines(keepends=True)
    csv.write_text("".join(lines[:20]))  # a run killed mid-write once left this beside a "converged" run.json
    with pytest.raises(RunDataError, match=r"trajectory.csv: damaged \(its SHA-256 differs"):
        Trajectory.read(tmp_path)
    csv.unlink()
    with pytest.raises(RunDataError, match="trajectory.csv: missing, though"):
        Trajectory.read(tmp_path)
    damaged = (('{"solver": "scipy"}', "no 'status' string"), ("[]", "must hold a JSON object"),
               ('{"solver": "scipy", "status": "converged"}', "without the trajectory's row count"))  # fmt: skip
    for content, words in damaged:
        (tmp_path / "run.json").write_text(content)
        with pytest.raises(RunDataError, match=words):
            Trajectory.read(tmp_path)
    (tmp_path / "run.json").write_bytes(b'{"solver": "\xff"}')
    with pytest.raises(RunDataError, match="run.json: not UTF-8 text"):
        Trajectory.read(tmp_path)


def test_an_interrupted_write_leaves_no_result(tmp_path, good_run, monkeypatch):
    sc = scenario("type200-reduced-spin")
    good_run.write(tmp_path, sc)

    def interrupted(path, *args, **kwargs):
        Path(path).write_text("t,side\n0.0,0\n")  # a prefix, then SIGINT
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savetxt", interrupted)
    with pytest.raises(KeyboardInterrupt):
        good_run.write(tmp_path, sc)
    assert not (tmp_path / "run.json").exists() and not list(tmp_path.glob(".*partial"))
    assert (tmp_path / "trajectory.csv").exists()  # the old CSV, whole: with no run.json it is no result
    with pytest.raises(RunDataError, match="run.json: missing"):
        Trajectory.read(tmp_path)


def test_a_crash_after_a_good_run_leaves_no_old_result(tmp_path, monkeypatch):
    out = tmp_path / "run"
    assert main(["run", str(SCENARIOS / "type200-reduced-spin.toml"), "--solver", "scipy", "--out", str(out)]) == 0
    from statetime.reference.scipy_ref import ScipySolver

    def crash(self, run, info):
        raise RuntimeError("a bug")

    monkeypatch.setattr(ScipySolver, "_solve", crash)
    # a crash is a failed run (one line, a failed run.json), and the old result is gone
    assert main(["run", str(SCENARIOS / "type200-reduced-spin.toml"), "--solver", "scipy", "--out", str(out)]) == 1
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "failed" and record["message"] == "scipy crashed: RuntimeError: a bug"
    assert not (out / "trajectory.csv").exists() and not (out / LOCK).exists()


def test_a_second_writer_is_refused_and_a_dead_ones_lock_is_taken_over(tmp_path, capsys):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        out = tmp_path / "shared"
        out.mkdir()
        (out / LOCK).write_text(f"{sleeper.pid}\n")
        err = one_line_exit_2(capsys, ["run", str(SCENARIOS / "ballistic-pulses.toml"), "--solver", "scipy",
                                       "--out", str(out)])  # fmt: skip
        assert f"another statetime process (pid {sleeper.pid}) is writing here" in err
    finally:
        sleeper.kill()
        sleeper.wait()
    assert main(["run", str(SCENARIOS / "ballistic-pulses.toml"), "--solver", "scipy", "--out", str(out)]) == 0
    assert not (out / LOCK).exists() and Trajectory.read(out).ok


def test_two_concurrent_runs_into_one_folder(tmp_path):
    """Two real processes on one --out: exactly one writes, the other exits 2; the result is
    whole (once their lines interleaved)."""
    out = tmp_path / "both"
    cmd = [STATETIME, "run", str(SCENARIOS / "type200-3s.toml"), "--solver", "scipy", "--out", str(out)]
    first = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    for _ in range(200):  # wait for the first to take the lock
        if (out / LOCK).exists():
            break
        time.sleep(0.02)
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert first.wait(timeout=120) == 0
    assert second.returncode == 2 and "another statetime process" in second.stderr
    assert Trajectory.read(out).ok


def test_a_killed_run_leaves_no_result_and_its_lock_is_taken_over(tmp_path):
    out = tmp_path / "killed"
    cmd = [STATETIME, "run", str(SCENARIOS / "type200-3s.toml"), "--solver", "scipy", "--out", str(out)]
    assert subprocess.run(cmd, capture_output=True, timeout=120).returncode == 0  # an earlier good run
    process = subprocess.Popen(cmd, stderr=subprocess.DEVNULL)
    time.sleep(1.5)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (out / "run.json").exists()  # the old result went when the new run began
    assert subprocess.run(cmd, capture_output=True, timeout=120).returncode == 0
    assert Trajectory.read(out).ok


# -- the report does not certify damaged data ------------------------------------------------------


@pytest.fixture
def small_suite(tmp_path):
    out = tmp_path / "suite"
    assert run_suite([SCENARIOS / "ballistic-pulses.toml"], out=out, solvers=["statetime", "scipy"]) == 0
    return out


def test_report_on_intact_runs_passes(small_suite):
    assert rebuild_reports(small_suite) == 0


@pytest.mark.parametrize("damage", ["cut both CSVs", "delete scipy run.json", "run.json without status",
                                    "run.json is []", "run.json not UTF-8", "run of another scenario"])  # fmt: skip
def test_report_fails_a_damaged_or_missing_run(small_suite, damage, capsys):
    folder = small_suite / "ballistic-pulses"
    if damage == "cut both CSVs":
        for solver in ("statetime", "scipy"):
            csv = folder / solver / "trajectory.csv"
            csv.write_text("".join(csv.read_text().splitlines(keepends=True)[:20]))
    elif damage == "delete scipy run.json":
        (folder / "scipy" / "run.json").unlink()
    elif damage == "run.json without status":
        record = json.loads((folder / "scipy" / "run.json").read_text())
        del record["status"]
        (folder / "scipy" / "run.json").write_text(json.dumps(record))
    elif damage == "run.json is []":
        (folder / "scipy" / "run.json").write_text("[]")
    elif damage == "run.json not UTF-8":
        (folder / "scipy" / "run.json").write_bytes(b"\xff\xfe")
    else:
        record = json.loads((folder / "scipy" / "run.json").read_text())
        record["scenario"]["content_hash"] = "0" * 16
        (folder / "scipy" / "run.json").write_text(json.dumps(record))
    assert rebuild_reports(small_suite) == 1
    out = capsys.readouterr().out
    assert "FAILED RUN" in out and ("damaged" in out or "missing" in out) and "FAILED GATE" not in out
    page = (folder / "report.md").read_text()
    assert "FAIL" in page and "scipy" in page


@pytest.mark.parametrize("damage", ["delete scenario.json", "scenario.json is [1,2]", "delete suite.json"])
def test_report_names_a_damaged_scenario_or_manifest(small_suite, damage, capsys):
    folder = small_suite / "ballistic-pulses"
    if damage == "delete scenario.json":
        (folder / "scenario.json").unlink()
        words = "ballistic-pulses/scenario.json: missing"
    elif damage == "scenario.json is [1,2]":
        (folder / "scenario.json").write_text("[1,2]")
        words = "scenario.json: must hold a JSON object"
    else:
        (small_suite / "suite.json").unlink()
        words = "suite.json: missing"
    assert (small_suite / "index.html").exists() and (folder / "report.html").exists()
    err = one_line_exit_2(capsys, ["report", str(small_suite)])
    assert words in err
    # a page that can no longer be rebuilt no longer says PASS
    assert not (small_suite / "index.html").exists() and not (folder / "report.html").exists()


def test_a_saved_scenario_error_names_the_saved_file(small_suite, capsys):
    path = small_suite / "ballistic-pulses" / "scenario.json"
    content = json.loads(path.read_text())
    content["craft"]["mass"] = -1
    path.write_text(json.dumps(content))
    err = one_line_exit_2(capsys, ["report", str(small_suite)])
    assert f"{path}: craft.mass: must be > 0" in err and "(damaged: saved from " in err


# -- bad input never crashes -----------------------------------------------------------------------

BAD_FILES = [
    ("random binary", None, "not UTF-8 text"),
    ("latin-1 name", b'name = "caf\xe9"\n', "not UTF-8 text (byte 11)"),
    ("1e308 s with a pulse train", ("duration = 0.5", "duration = 1e308"), "pulses.rate: 10 Hz from 0.1 s to"),
    ("mass of 401 digits", ("mass = 0.05", "mass = 1" + "0" * 400), "craft.mass: must be finite"),
    ("10^30 elements", ("[pulses]", "[statetime]\nelements_per_interval = " + "1" + "0" * 30 + "\n[pulses]"),
     "statetime.elements_per_interval: must be <= 10000000, got about 1e30"),
    ("integer of 5000 digits", ("mass = 0.05", "mass = 1" + "0" * 5000), "not valid TOML"),
    ("1e308 mass", ("mass = 0.05", "mass = 1e308"), "craft.mass: implies inf (SI) for the weight"),
    ("1e308 impulse", ("linear_impulse = [0.02, 0.0, 0.0]", "linear_impulse = [1e308, 0.0, 0.0]"),
     "pulses.linear_impulse: implies"),
    ("pulses 3e-16 s apart", ("start = 0.1\nrate = 10.0", "times = [0.1, 0.1000000000000003]"),
     "pulses.times[1]: pulses (and the ends of the flight) must be at least 1e-09 x duration"),
    ("a reflection", ("tilt_deg = 1.0", "dcm = [[1,0,0],[0,1,0],[0,0,-1]]"), "is a reflection, not a rotation"),
    ("name ..", ('name = "minimal"', 'name = ".."'), "name: must be 1-64 letters"),
    ("name with a tab", ('name = "minimal"', 'name = "a\\tb"'), "name: must be 1-64 letters"),
    ("name with a newline", ('name = "minimal"', 'name = "a\\nb"'), "name: must be 1-64 letters"),
    ("name with a slash", ('name = "minimal"', 'name = "../x"'), "name: must be 1-64 letters"),
    ("1000 quadrature points", ("[pulses]", "[statetime]\nquadrature_points = 1000\n[pulses]"),
     "statetime.quadrature_points: must be <= 64"),
]  # fmt: skip


@pytest.mark.parametrize(("case", "change", "words"), BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_bad_scenario_files_exit_2_with_one_line(tmp_path, capsys, case, change, words):
    path = tmp_path / "bad.toml"
    if change is None:
        path.write_bytes(np.random.default_rng(7).bytes(300))
    elif isinstance(change, bytes):
        path.write_bytes(change)
    else:
        assert change[0] in MINIMAL
        path.write_text(MINIMAL.replace(change[0], change[1]))
    err = one_line_exit_2(capsys, ["run", str(path), "--solver", "scipy", "--out", str(tmp_path / "out")])
    assert str(path) in err and words in err
    assert not (tmp_path / "out").exists()  # rejected before the output folder was touched


def test_a_byte_order_mark_and_crlf_are_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    table = tmp_path / "pulses.csv"
    table.write_bytes(b"\xef\xbb\xbft,G1,G2,G3,H1,H2,H3\r\n0.1,0.02,0,0,0,0,0\r\n0.2,0.02,0,0,0,0,0\r\n")
    text = MINIMAL.replace("start = 0.1\nrate = 10.0\nlinear_impulse = [0.02, 0.0, 0.0]", 'table = "pulses.csv"')
    path.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    from statetime import load_scenario

    sc = load_scenario(path)
    assert sc.pulses.times == (0.1, 0.2) and sc.pulses.linear_impulse[1] == (0.02, 0.0, 0.0)
    table.write_bytes(b"\x00\xff" * 50)
    with pytest.raises(ScenarioError, match="pulses.table: .*pulses.csv: not UTF-8 text"):
        load_scenario(path)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["bench", "SC", "--elements", "0"], "argument --elements: must be an integer >= 1, got 0"),
        (["bench", "SC", "--elements", "-3"], "argument --elements: must be an integer >= 1, got -3"),
        (["bench", "SC", "--threads", "-2"], "argument --threads: must be an integer >= 1, got -2"),
        (["suite", "--jobs", "0"], "argument --jobs: must be an integer >= 1"),
        (["run"], "the following arguments are required: scenario"),
        (["fly"], "invalid choice: 'fly'"),
    ],
)  # fmt: skip
def test_argument_errors_are_one_line(capsys, argv, words):
    argv = [str(SCENARIOS / "ballistic-pulses.toml") if a == "SC" else a for a in argv]
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and "\n" not in err and words in err


def test_bad_environment_and_output_folders_exit_2_before_the_solve(tmp_path, capsys, monkeypatch):
    scenario_file = str(SCENARIOS / "type200-reduced-spin.toml")
    monkeypatch.setenv("STATETIME_THREADS", "abc")
    assert "STATETIME_THREADS: must be an integer >= 0" in one_line_exit_2(capsys, ["run", scenario_file])
    monkeypatch.delenv("STATETIME_THREADS")
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    assert "exists and is not a folder" in one_line_exit_2(capsys, ["run", scenario_file, "--out", str(blocker)])
    err = one_line_exit_2(capsys, ["run", scenario_file, "--out", str(blocker / "sub")])
    assert "a file is in the way" in err

    def read_only(*args, **kwargs):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(os, "open", read_only)  # as root, chmod cannot make a folder read-only
    started = time.perf_counter()
    err = one_line_exit_2(capsys, ["run", scenario_file, "--solver", "statetime", "--out", str(tmp_path / "ro")])
    assert "cannot write to the output folder (Read-only file system)" in err
    assert time.perf_counter() - started < 1.0  # before the solve


def test_a_failed_run_is_not_reported_as_a_nan_gate(tmp_path, capsys):
    text = (SCENARIOS / "type200-reduced-spin.toml").read_text().replace("elements_per_interval = 38",
                                                                         "elements_per_interval = 2")  # fmt: skip
    path = tmp_path / "coarse.toml"
    path.write_text(text)
    assert run_suite([path], out=tmp_path / "out", solvers=["statetime", "scipy"]) == 1
    out = capsys.readouterr().out
    assert "FAILED RUN  type200-reduced-spin / statetime (unresolved)" in out and "FAILED GATE" not in out
    gates = (tmp_path / "out" / "type200-reduced-spin" / "gates.csv").read_text()
    assert "no result" in gates and "statetime has no result" in gates


# -- names are not paths ---------------------------------------------------------------------------


def test_the_suite_deletes_only_the_run_files_it_replaces(tmp_path):
    out = tmp_path / "suite"
    keep = [out / "ballistic-pulses" / "notes" / "run.json", out / "elsewhere" / "run.json",
            tmp_path / "run.json", out / "ballistic-pulses" / "exudyn" / "my-notes.txt"]  # fmt: skip
    for path in keep:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("{}")
    other = out / "ballistic-pulses" / "exudyn" / "run.json"
    other.write_text("{}")
    stale = out / "ballistic-pulses" / "scipy" / "run.json"
    stale.parent.mkdir(parents=True, exist_ok=True)
    stale.write_text("{}")
    assert run_suite([SCENARIOS / "ballistic-pulses.toml"], out=out, solvers=["statetime", "scipy"]) == 0
    # exudyn was not run: its files are not this suite's to delete (nor on its pages); scipy's are replaced
    assert all(path.exists() for path in keep) and other.read_text() == "{}" and Trajectory.read(stale.parent).ok
    assert json.loads((out / "suite.json").read_text())["solvers"] == ["statetime", "scipy"]
    assert "exudyn" not in (out / "ballistic-pulses" / "report.md").read_text()


def test_an_output_folder_is_owned_only_while_the_run_lasts(tmp_path):
    with claim(tmp_path / "x") as folder:
        assert json.loads((folder / LOCK).read_text()) == {"host": socket.gethostname(), "pid": os.getpid()}
        with pytest.raises(UsageError, match="another statetime process"):
            with claim(tmp_path / "y" / ".." / "x"):  # the same folder by another path
                pass
    assert not (tmp_path / "x" / LOCK).exists()


# -- resume ----------------------------------------------------------------------------------------


def test_resume_keeps_matching_runs_and_reruns_the_rest(tmp_path, capsys):
    out = tmp_path / "suite"
    paths = [SCENARIOS / "ballistic-pulses.toml", SCENARIOS / "torque-free-top.toml"]
    assert run_suite(paths, out=out, solvers=["statetime", "scipy"]) == 0
    capsys.readouterr()
    assert run_suite(paths, out=out, solvers=["statetime", "scipy"], resume=True) == 0
    assert "resume: kept 4 saved runs, running 0" in capsys.readouterr().err
    csv = out / "torque-free-top" / "scipy" / "trajectory.csv"
    csv.write_text(csv.read_text()[:-100])  # damaged: its checksum no longer matches
    settings = tmp_path / "tighter.toml"  # the same scenario with another setting: another hash
    text = (SCENARIOS / "ballistic-pulses.toml").read_text()
    settings.write_text(text.replace("[statetime]", "[statetime]\nnewton_tol = 1e-11"))
    assert run_suite([settings, paths[1]], out=out, solvers=["statetime", "scipy"], resume=True) == 0
    assert "resume: kept 1 saved runs, running 3" in capsys.readouterr().err
    assert Trajectory.read(out / "torque-free-top" / "scipy").ok


def test_an_interrupted_suite_leaves_only_complete_runs(tmp_path):
    """Kill a suite mid-run (SIGKILL, no clean-up): every run.json left verifies; the report
    fails the missing runs; --resume runs only those."""
    out = tmp_path / "suite"
    paths = [str(SCENARIOS / f"{n}.toml") for n in ("ballistic-pulses", "torque-free-top", "type200-3s")]
    cmd = [STATETIME, "suite", *paths, "--solvers", "statetime", "scipy", "--out", str(out)]
    process = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    done = out / "torque-free-top" / "scipy" / "run.json"
    for _ in range(600):
        if done.exists():
            break
        time.sleep(0.05)
    time.sleep(0.5)  # into the type200-3s state-time solve (about 7 s)
    process.send_signal(signal.SIGKILL)
    process.wait()
    records = sorted(out.glob("*/*/run.json"))
    assert 4 <= len(records) < 6
    for record in records:
        assert Trajectory.read(record.parent).ok  # complete, or absent
    assert subprocess.run([STATETIME, "report", str(out)], capture_output=True).returncode == 1
    resumed = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert f"resume: kept {len(records)} saved runs, running {6 - len(records)}" in resumed.stderr
    assert subprocess.run([STATETIME, "report", str(out)], capture_output=True).returncode == 0


# -- the robustness study --------------------------------------------------------------------------


def test_robustness_cases_are_reproducible_and_resolved():
    from statetime.reports.runner.robustness import MAX_ELEMENTS, draw_case

    base = scenario("type200-3s")
    first, options = draw_case(base, 1, 7)
    again, _ = draw_case(base, 1, 7)
    assert first == again and 0.0 <= options["guess_noise"] <= 1e-5
    sc = build(first)
    assert (
        sc.statetime.order in (1, 2, 3) and (sc.pulses.count + 1) * sc.statetime.elements_per_interval <= MAX_ELEMENTS
    )


def test_robustness_cases_keep_a_mesh_sequence_scaled_to_their_mesh():
    from statetime.reports.runner.robustness import draw_case

    base = scenario("type200-3s").with_statetime(mesh_sequence=[12, 48])  # 192 per interval: 1/16, 1/4
    for index in range(20):
        st = build(draw_case(base, 1, index)[0]).statetime  # a valid scenario: levels below the mesh
        expected = sorted({max(1, round(m * st.elements_per_interval / 192)) for m in (12, 48)})
        assert list(st.mesh_sequence) == [m for m in expected if m < st.elements_per_interval]


def test_a_diverging_continuation_stage_is_retried_with_a_shorter_step():
    """A slowly spinning craft (17 rad/s, 4.6 s): the jump from aero scale 0 to 0.5 diverges;
    the stage is abandoned and the step halved down to 0.0625, then continuation climbs back."""
    from statetime.reports.runner.robustness import draw_case

    doc, _ = draw_case(scenario("type200-3s"), 1, 3)
    traj = get_solver("statetime").solve(build(doc), threads=1)
    assert traj.ok and traj.info["continuation_used"] == [0.0, 0.0625, 0.125, 0.25, 0.5, 1.0]
    assert max(s["iterations"] for s in traj.info["stages"] if s["converged"]) <= 6


def test_a_stalled_continuation_fails_with_a_bound(monkeypatch):
    import statetime.fem.continuation
    from statetime.reports.runner.robustness import draw_case

    monkeypatch.setattr(statetime.fem.continuation, "MAX_STAGES", 4)
    doc, _ = draw_case(scenario("type200-3s"), 1, 3)
    traj = get_solver("statetime").solve(build(doc), threads=1)
    assert (
        traj.status == "failed"
        and "continuation stalled: 4 stages (the limit) reached aero scale 0 of 1" in traj.message
    )
    assert len(traj.info["stages"]) == 4


def test_the_robustness_study_reports_shares_and_histograms(tmp_path):
    from statetime.reports.runner.robustness import robustness, summarise

    cheap = {"duration": (0.5, 0.6), "spin_rate": (0.0, 200.0)}
    frame = robustness(scenario("type200-3s"), count=3, seed=5, jobs=1, ranges=cheap)
    summary = summarise(frame)
    assert summary["cases"] == 3 and set(frame["status"]) <= {"converged", "failed", "unresolved", "out_of_model"}
    assert (
        sum(sum(c.values()) for c in summary["histogram"].values())
        == frame.loc[(frame["status"] == "converged") & (frame["reference"] == "converged"), "iterations"]
        .str.split()
        .str.len()
        .sum()
    )


# -- round two: locks, signals, workers, bounded input, one line ------------------------------------
def test_report_and_runs_into_a_running_suites_folder_are_refused(small_suite, capsys):
    with claim(small_suite):  # what a running suite holds
        err = one_line_exit_2(capsys, ["report", str(small_suite)])
        assert "another statetime process" in err
        err = one_line_exit_2(capsys, ["run", str(SCENARIOS / "ballistic-pulses.toml"), "--solver", "scipy",
                                       "--out", str(small_suite / "ballistic-pulses" / "scipy")])  # fmt: skip
        assert "which statetime pid" in err and "is writing" in err
    assert main(["report", str(small_suite)]) == 0  # once it is done


def test_sigterm_cleans_up_like_an_interrupt(tmp_path):
    out = tmp_path / "run"
    cmd = [STATETIME, "run", str(SCENARIOS / "type200-3s.toml"), "--solver", "scipy", "--out", str(out)]
    process = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    for _ in range(300):  # until it owns the folder
        if (out / LOCK).exists():
            break
        time.sleep(0.02)
    time.sleep(1.0)
    process.send_signal(signal.SIGTERM)
    err = process.communicate(timeout=60)[1]
    assert process.returncode == 143 and "terminated (SIGTERM)" in err and "Traceback" not in err
    assert not (out / LOCK).exists() and not list(out.glob("*.partial")) and not list(out.glob(".*partial"))
    assert not (out / "run.json").exists()


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            found += [int(c) for c in (task / "children").read_text().split()]
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _suite_with_workers(tmp_path):
    cmd = [STATETIME, "suite", str(SCENARIOS / "type200-3s.toml"), str(SCENARIOS / "type200-reduced-spin.toml"),
           "--solvers", "scipy", "exudyn", "--jobs", "2", "--out", str(tmp_path / "s")]  # fmt: skip
    parent = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for _ in range(500):
        workers = _children(parent.pid)
        if len(workers) >= 2:
            return parent, workers
        time.sleep(0.02)
    raise AssertionError("the suite started no workers")


def test_sigterm_on_a_suite_ends_its_workers_too(tmp_path):
    parent, workers = _suite_with_workers(tmp_path)
    time.sleep(1.0)
    parent.send_signal(signal.SIGTERM)
    _, err = parent.communicate(timeout=60)
    assert parent.returncode == 143 and "Traceback" not in err
    for _ in range(100):
        if not any(_alive(w) for w in workers):
            break
        time.sleep(0.05)
    assert not any(_alive(w) for w in workers)
    assert not (tmp_path / "s" / LOCK).exists()


def test_a_killed_worker_is_a_failed_run_not_a_traceback(tmp_path):
    parent, workers = _suite_with_workers(tmp_path)
    time.sleep(1.0)
    os.kill(workers[0], signal.SIGKILL)
    out, err = parent.communicate(timeout=300)
    assert parent.returncode == 1 and "Traceback" not in err and "BrokenProcessPool" not in err
    assert "worker process died" in err and "FAILED RUN" in out


def test_worker_count_is_capped_by_the_runs_and_the_cores():
    from statetime.running.parallel import worker_count

    assert worker_count(1000, 36) == min(36, os.cpu_count() or 1)
    assert worker_count(1000, 1) == 1 and worker_count(2, 36) == min(2, os.cpu_count() or 1)


@pytest.mark.parametrize("kind", ["fifo", "device", "huge"])
def test_files_that_are_not_scenarios_are_refused_before_reading(tmp_path, capsys, kind):
    if kind == "fifo":
        path = tmp_path / "pipe.toml"
        os.mkfifo(path)
    elif kind == "device":
        path = Path("/dev/zero")
    else:
        path = tmp_path / "huge.toml"
        with path.open("wb") as handle:
            handle.truncate(65 * 2**20)  # sparse: 65 MB of nothing
    err = one_line_exit_2(capsys, ["check", str(path)])
    assert str(path) in err and ("not a regular file" in err or "more than any sane one" in err)
    text = (SCENARIOS / "type200-3s.toml").read_text().replace("start = 0.02", 'table = "pipe.csv"')
    if kind == "fifo":  # a pulse table that is a pipe
        os.mkfifo(tmp_path / "pipe.csv")
        lines = [line for line in text.splitlines() if not line.startswith(("rate", "linear_impulse", "angular_imp"))]
        (tmp_path / "case.toml").write_text("\n".join(lines))
        err = one_line_exit_2(capsys, ["check", str(tmp_path / "case.toml")])
        assert "pulses.table" in err and "not a regular file" in err


def test_os_errors_are_one_line(tmp_path, capsys, monkeypatch):
    long = tmp_path / ("x" * 300)
    err = one_line_exit_2(capsys, ["run", str(SCENARIOS / "ballistic-pulses.toml"), "--solver", "scipy",
                                   "--out", str(long)])  # fmt: skip
    assert "name too long" in err.lower()

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "r" / "trajectory.csv"))

    monkeypatch.setattr("statetime.results.trajectory.Trajectory.write", full)
    assert (
        main(["run", str(SCENARIOS / "ballistic-pulses.toml"), "--solver", "scipy", "--out", str(tmp_path / "r")]) == 1
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"statetime: failed: {tmp_path / 'r' / 'trajectory.csv'}: No space left on device"


def test_commands_that_are_not_distributed_refuse_an_mpi_launch(tmp_path):
    mpiexec = Path(sys.executable).parent / "mpiexec"
    if not mpiexec.exists():
        pytest.skip("the mpi extra is not installed")
    cmd = [str(mpiexec), "-n", "2", STATETIME, "suite", str(SCENARIOS / "ballistic-pulses.toml"), "--out",
           str(tmp_path / "s")]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("is not distributed") == 1  # rank 0 alone speaks
    bad = tmp_path / "bad.toml"
    bad.write_text((SCENARIOS / "ballistic-pulses.toml").read_text().replace("mass = ", "mass = -"))
    done = subprocess.run([str(mpiexec), "-n", "2", STATETIME, "run", str(bad), "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and done.stderr.count("craft.mass") == 1


def test_outputs_that_cannot_be_folders_are_refused_before_any_solving(tmp_path, capsys, small_suite):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    capsys.readouterr()  # the fixture's suite output
    err = one_line_exit_2(capsys, ["verify", "torque-free-top", "--orders", "2", "--elements", "100", "--out",
                                   str(blocker)])  # fmt: skip
    assert str(blocker) in err
    err = one_line_exit_2(capsys, ["bench", "torque-free-top", "--study", "scaling", "--out", str(blocker)])
    assert str(blocker) in err
    run_folder = small_suite / "ballistic-pulses" / "scipy"
    for path in run_folder.iterdir():
        path.unlink()
    run_folder.rmdir()
    run_folder.write_text("a file where a run folder was")
    err = one_line_exit_2(capsys, ["suite", str(SCENARIOS / "ballistic-pulses.toml"), "--solvers", "statetime",
                                   "scipy", "--resume", "--out", str(small_suite)])  # fmt: skip
    assert f"{run_folder}: a file is in the way" in err


def test_a_hundred_thousand_pulses_stop_within_the_wall_time(tmp_path):
    """The closed-form guess is linear in pulses and rows and spends the budget: a 10^5-pulse
    table with wall_time = 5 ends in seconds, saying where, instead of running for hours."""
    n = 100_000
    times = np.linspace(0.3 / (n + 1), 0.3 * n / (n + 1), n)
    (tmp_path / "pulses.csv").write_text("t,G1,G2,G3,H1,H2,H3\n" + "".join(f"{t!r},3e-7,0,0,0,0,0\n" for t in
                                                                         times.tolist()))  # fmt: skip
    text = MINIMAL.replace("start = 0.1\nrate = 10.0\nlinear_impulse = [0.02, 0.0, 0.0]", 'table = "pulses.csv"')
    (tmp_path / "x.toml").write_text(text.replace("duration = 0.5", "duration = 0.3")
                                     + "[statetime]\nelements_per_interval = 6\n[limits]\nwall_time = 5\n")  # fmt: skip
    started = time.perf_counter()
    done = subprocess.run([STATETIME, "run", str(tmp_path / "x.toml"), "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 1 and "spent its wall-time budget (limits.wall_time = 5 s" in done.stderr
    assert time.perf_counter() - started < 60  # load, compile, 5 s of work and the way out
    assert json.loads((tmp_path / "r" / "run.json").read_text())["status"] == "failed"


def test_ctrl_c_inside_exudyn_is_an_interrupt_and_resume_finishes_the_suite(tmp_path):
    """An interrupt raised inside an Exudyn user function used to come back as Exudyn's error (a long
    trace, exit 1) and, in a suite, as a failed run that the suite carried on past."""
    slow = ["--set", "reference.exudyn_step=2e-6"]  # a run of about 15 s: the signal surely comes during it
    run = subprocess.Popen([STATETIME, "run", str(SCENARIOS / "type200-3s.toml"), "--solver", "exudyn", "--out",
                            str(tmp_path / "r"), *slow], stderr=subprocess.PIPE, text=True)  # fmt: skip
    time.sleep(2.5)
    run.send_signal(signal.SIGINT)
    err = run.communicate(timeout=60)[1]
    assert run.returncode == 130 and "interrupted" in err and "Traceback" not in err and "Error" not in err
    assert not (tmp_path / "r" / "run.json").exists()
    args = [STATETIME, "suite", str(SCENARIOS / "ballistic-pulses.toml"), str(SCENARIOS / "type200-3s.toml"),
            "--solvers", "scipy", "exudyn", "--allow-incomplete", "--out", str(tmp_path / "s")]  # fmt: skip
    suite = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for _ in range(600):  # until the ballistic runs are done and type200-3s is being solved
        if (tmp_path / "s" / "ballistic-pulses" / "exudyn" / "run.json").exists():
            break
        time.sleep(0.02)
    time.sleep(2.0)
    suite.send_signal(signal.SIGINT)
    out, err = suite.communicate(timeout=120)
    assert suite.returncode == 130 and "Traceback" not in err, err[-2000:]
    finished = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0 and "resume: kept" in finished.stderr, finished.stderr[-2000:]


@pytest.mark.parametrize("case", ["1e-6 s flight", "pulses 1e-7 s from the ends", "12,000 elements per interval"])
def test_a_residual_stalled_at_its_round_off_floor_is_converged_and_said(case):
    """Very short elements put the scaled residual's round-off floor above newton_tol = 1e-10 (it
    grows as 1/h): Newton used to spend 25 iterations there and advise more elements, which only
    raises the floor. Now the stalled stage is accepted at the floor, run.json says so, and the
    result matches SciPy."""
    doc = scenario_from_dict(tomllib.loads(MINIMAL)).to_document()
    doc["statetime"]["elements_per_interval"] = 6
    if case == "1e-6 s flight":
        doc["duration"] = 1e-6
        del doc["pulses"]
    elif case == "pulses 1e-7 s from the ends":
        doc["duration"] = 0.3
        doc["pulses"] = {"times": [1e-7, 0.15, 0.3 - 1e-7], "linear_impulse": [0.03, 0.0015, 0.0]}
    else:
        doc["duration"] = 0.3
        doc["pulses"] = {"start": 0.02, "rate": 25.0, "linear_impulse": [0.03, 0.0015, 0.0]}  # 96,000 elements
        doc["statetime"]["elements_per_interval"] = 12_000
    sc = scenario_from_dict(doc)
    traj = get_solver("statetime").solve(sc, throw=True)
    assert traj.info["residual_floor"] > sc.statetime.newton_tol / 4  # the floor is what stopped it
    assert any(stage["at_floor"] for stage in traj.info["stages"])
    assert any("round-off floor" in w for w in traj.info["warnings"])
    ref = get_solver("scipy").solve(sc, throw=True)
    assert np.abs(traj.x - ref.x).max() < 1e-9 and np.abs(traj.v - ref.v).max() < 1e-7


def test_too_many_ranks_is_the_same_answer_for_parareal_and_the_state_time_solver(tmp_path):
    mpiexec = Path(sys.executable).parent / "mpiexec"
    if not mpiexec.exists():
        pytest.skip("the mpi extra is not installed")
    path = tmp_path / "two-intervals.toml"
    path.write_text(MINIMAL.replace("duration = 0.5", "duration = 0.15"))  # one pulse at 0.1 s: two intervals
    for solver in ("statetime", "parareal"):
        done = subprocess.run([str(mpiexec), "-n", "3", STATETIME, "run", str(path), "--solver", solver, "--out",
                               str(tmp_path / solver)], capture_output=True, text=True, timeout=120)  # fmt: skip
        assert done.returncode == 2, (solver, done.stderr)
        assert done.stderr.count("3 ranks for 2 pulse intervals") == 1 and "Traceback" not in done.stderr
