"""Signals and workers: SIGTERM and Ctrl-C end a run or a suite like an interrupt, a killed worker is a
failed run, and --resume finishes what was stopped."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import time
from pathlib import Path

from conftest import SCENARIOS, STATETIME, wait_for

from statetime.running.outputs import LOCK


def test_sigterm_cleans_up_like_an_interrupt(tmp_path):
    out = tmp_path / "run"
    cmd = [STATETIME, "run", str(SCENARIOS / "type200-3s.toml"), "--solver", "scipy", "--out", str(out)]
    process = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: (out / LOCK).exists(), process=process)  # until it owns the folder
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
    wait_for(lambda: len(_children(parent.pid)) >= 2, process=parent, what=lambda: "the suite started no workers")
    return parent, _children(parent.pid)


def test_sigterm_on_a_suite_ends_its_workers_too(tmp_path):
    parent, workers = _suite_with_workers(tmp_path)
    time.sleep(1.0)
    parent.send_signal(signal.SIGTERM)
    _, err = parent.communicate(timeout=60)
    assert parent.returncode == 143 and "Traceback" not in err
    wait_for(lambda: not any(_alive(w) for w in workers), 60, lambda: [w for w in workers if _alive(w)])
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
    # until the ballistic runs are done and type200-3s is being solved
    wait_for((tmp_path / "s" / "ballistic-pulses" / "exudyn" / "run.json").exists, process=suite)
    time.sleep(2.0)
    suite.send_signal(signal.SIGINT)
    out, err = suite.communicate(timeout=120)
    assert suite.returncode == 130 and "Traceback" not in err, err[-2000:]
    finished = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=300)
    assert finished.returncode == 0 and "resume: kept" in finished.stderr, finished.stderr[-2000:]
