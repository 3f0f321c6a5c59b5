"""Atomic, complete outputs: a run folder holds a whole result or none, is owned by one writer at a
time, the suite deletes only what it replaces, and --resume keeps what matches."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import SCENARIOS, STATETIME, one_line_exit_2, scenario, wait_for

from statetime.errors import RunDataError, UsageError
from statetime.reports.cli import main
from statetime.reports.runner.suite import run_suite
from statetime.results.trajectory import Trajectory
from statetime.running.outputs import LOCK, claim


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
    wait_for(lambda: (out / LOCK).exists(), process=first)  # the first has taken the lock
    second = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert first.wait(timeout=120) == 0
    assert second.returncode == 2 and "another statetime process" in second.stderr
    assert Trajectory.read(out).ok


def test_a_killed_run_leaves_no_result_and_its_lock_is_taken_over(tmp_path):
    out = tmp_path / "killed"
    cmd = [STATETIME, "run", str(SCENARIOS / "type200-3s.toml"), "--solver", "scipy", "--out", str(out)]
    assert subprocess.run(cmd, capture_output=True, timeout=120).returncode == 0  # an earlier good run
    process = subprocess.Popen(cmd, stderr=subprocess.DEVNULL)
    # killed once it has begun (the old result gone), not after a fixed sleep: a loaded machine took
    # longer than 1.5 s to start the run (CI's failure), a fast one could finish it; the solve after
    # that moment takes about a second, the polling 10 ms
    deadline = time.monotonic() + 120
    while (out / "run.json").exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL  # killed while running, not finished
    assert not (out / "run.json").exists()  # the old result went when the new run began
    assert subprocess.run(cmd, capture_output=True, timeout=120).returncode == 0
    assert Trajectory.read(out).ok


def test_a_run_started_while_a_dead_owners_janitor_sweeps_waits_for_it(tmp_path):
    # the janitor holds the flock of a lock that names its dead owner while it sweeps; a run started
    # in that moment (CI's failure: a fast machine started the rerun within the sweeps) must wait
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    lock = tmp_path / LOCK
    lock.write_text(json.dumps({"host": socket.gethostname(), "pid": gone.pid}) + "\n")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time; fd = os.open(sys.argv[1], os.O_RDWR); "
         "fcntl.flock(fd, fcntl.LOCK_EX); print('held', flush=True); time.sleep(0.8); os.unlink(sys.argv[1])",
         str(lock)], stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert holder.stdout.readline().strip() == "held"
    with claim(tmp_path):
        assert json.loads(lock.read_text())["pid"] == os.getpid()
    holder.wait(timeout=10)
    # a live owner's lock is still refused at once
    with claim(tmp_path / "live"):
        rival = subprocess.run([sys.executable, "-c", "import sys; from statetime.running.outputs import claim\n"
                                "with claim(sys.argv[1]): pass", str(tmp_path / "live")],
                               capture_output=True, text=True, timeout=60)  # fmt: skip
    assert rival.returncode != 0 and "another statetime process" in rival.stderr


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
    wait_for(done.exists, process=process, what=lambda: sorted(out.glob("*/*/run.json")))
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
