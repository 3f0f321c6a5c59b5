"""Processes that are stopped or lost: an MPI job ends within seconds of losing a rank, a suite's
lost worker costs only its own run, a stopped suite ends within two seconds, and none of them
leaves a lock or a temporary file (the signal watcher of an MPI rank, the janitor of an owned
folder: statetime.running.outputs, reports.cli)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import SCENARIOS, wait_for

from statetime.results.trajectory import Trajectory
from statetime.running.outputs import LOCK

BIN = Path(sys.executable).parent
MPIEXEC, STATETIME = BIN / "mpiexec", BIN / "statetime"
LONG = SCENARIOS / "scale" / "type200-15s.toml"  # 7-15 s of solving: time to lose a rank in


def debris(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if p.name == LOCK or p.name.endswith(".partial")]


def launch(ranks: int, out: Path, *args) -> subprocess.Popen:
    tag = str(time.monotonic_ns())
    cmd = [str(MPIEXEC), "-n", str(ranks), *args, "--out", str(out)]
    process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env={**os.environ, "STATETIME_TEST_LAUNCH": tag})  # fmt: skip
    process.tag = tag
    return process


needs_mpi = pytest.mark.skipif(not MPIEXEC.exists(), reason="the MPI extra is not installed")


@needs_mpi
@pytest.mark.parametrize(
    ("ranks", "target", "sig"),
    [(2, 1, signal.SIGTERM), (2, "launcher", signal.SIGTERM), (3, 2, signal.SIGKILL), (3, 0, signal.SIGTERM)],
)
def test_an_mpi_run_ends_within_seconds_of_losing_a_rank(tmp_path, ranks, target, sig):
    out = tmp_path / "run"
    process = launch(ranks, out, str(STATETIME), "run", str(LONG))
    pids = _ranks(process.tag, ranks)
    wait_for(lambda: (out / LOCK).exists())  # rank 0 owns the folder: the solve is under way
    time.sleep(1.0)
    victim = process.pid if target == "launcher" else pids[target]
    started = time.monotonic()
    os.kill(victim, sig)
    try:
        _, err = process.communicate(timeout=30)
    finally:  # never leave a job running
        process.kill()
    assert time.monotonic() - started < 5.0 and process.returncode != 0
    wait_for(lambda: not debris(tmp_path), 5, lambda: debris(tmp_path))
    assert not (out / "run.json").exists()
    ours = [line for line in err.splitlines() if line.startswith("statetime: rank")]
    if sig == signal.SIGTERM:  # a signal a rank can see: one line from the job, ours
        assert len(ours) == 1 and "the MPI job ends" in ours[0], err
    assert "Traceback" not in err


RANK_LOSS = Path(__file__).parent / "helpers" / "rank_loss.py"
LAUNCHES = 30  # the launcher's race that a live janitor opened hung about 1 launch in 15 (2 of 30 measured)


@needs_mpi
def test_losing_rank_0_ends_the_job_every_time(tmp_path):
    """MPICH's proxy may reap a lost rank 0 before it sees its PMI socket close, and then never ends the
    other ranks, when anything of rank 0's process tree (its folder's janitor) outlives it: the watcher
    stops the janitors and waits until they are gone. Repeated, to see a race of a few per cent."""
    for launch_number in range(LAUNCHES):
        out = tmp_path / f"run{launch_number}"
        process = launch(3, out, sys.executable, str(RANK_LOSS), str(out))
        assert process.stdout.readline().strip() == "ready"
        pids = _ranks(process.tag, 3)
        os.kill(pids[0], signal.SIGTERM)
        try:
            _, err = process.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            process.communicate()
            raise AssertionError(f"launch {launch_number + 1} of {LAUNCHES}: the job outlived its rank 0") from None
        assert process.returncode != 0 and "Traceback" not in err, err
        wait_for(lambda out=out: not debris(out), 5, lambda out=out: debris(out))


def _ranks(tag: str, ranks: int) -> dict[int, int]:
    """PMI rank -> pid of the ranks of the launch tagged ``tag``: the processes the launcher's proxy
    started (a rank's janitor has the rank's environment too, but not that parent)."""
    found: dict[int, int] = {}

    def scan():
        for environ in Path("/proc").glob("[0-9]*/environ"):
            try:
                text = environ.read_bytes().decode(errors="replace")
                parent = (environ.parent / "stat").read_text().rsplit(")", 1)[1].split()[1]
                proxy = Path(f"/proc/{parent}/cmdline").read_bytes()
            except (OSError, IndexError):
                continue
            env = dict(v.split("=", 1) for v in text.split("\0") if "=" in v)
            if env.get("STATETIME_TEST_LAUNCH") == tag and "PMI_RANK" in env and b"hydra_pmi_proxy" in proxy:
                found[int(env["PMI_RANK"])] = int(environ.parent.name)
        return len(found) >= ranks

    wait_for(scan, 60)
    return found


@needs_mpi
@pytest.mark.parametrize(("target", "sig"), [(1, signal.SIGKILL), (0, signal.SIGKILL), ("launcher", signal.SIGTERM)])
def test_an_mpi_suite_that_loses_a_rank_leaves_no_debris(tmp_path, target, sig):
    out = tmp_path / "suite"
    paths = [str(SCENARIOS / "type200-3s.toml"), str(SCENARIOS / "type200-3s-dg.toml")]
    process = launch(3, out, sys.executable, "-m", "mpi4py.futures", "-m", "statetime.reports.cli", "suite", *paths,
                     "--solvers", "statetime", "scipy", "exudyn", "--executor", "mpi")  # fmt: skip
    pids = _ranks(process.tag, 3)
    wait_for(lambda: (out / LOCK).exists())
    time.sleep(2.0)
    started = time.monotonic()
    os.kill(process.pid if target == "launcher" else pids[target], sig)
    try:
        process.communicate(timeout=30)
    finally:
        process.kill()
    assert time.monotonic() - started < 5.0 and process.returncode != 0
    wait_for(lambda: not debris(tmp_path), 5, lambda: debris(tmp_path))


def test_an_mpi_executor_without_a_launch_is_refused_in_one_line(tmp_path):
    proc = subprocess.run([str(STATETIME), "suite", str(SCENARIOS / "ballistic-pulses.toml"), "--executor", "mpi",
                           "--out", str(tmp_path / "s")], capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.strip().count("\n") == 0
    assert "--executor mpi: launch with mpiexec" in proc.stderr and not (tmp_path / "s").exists()


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return found


def _suite(tmp_path, jobs=2):
    paths = [str(SCENARIOS / f"{n}.toml") for n in ("type200-3s", "type200-3s-dg")]  # 4 runs of 3-8 s
    cmd = [str(STATETIME), "suite", *paths, "--solvers", "scipy", "exudyn", "--jobs", str(jobs), "--allow-incomplete",
           "--out", str(tmp_path / "s")]  # fmt: skip
    parent = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for(lambda: len(_children(parent.pid)) >= jobs, 60)
    return cmd, parent


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stopped_suite_ends_within_two_seconds_and_resume_finishes_it(tmp_path, sig, code):
    cmd, parent = _suite(tmp_path)
    wait_for(lambda: (tmp_path / "s" / LOCK).exists())
    time.sleep(2.0)
    started = time.monotonic()
    parent.send_signal(sig)
    _, err = parent.communicate(timeout=30)
    assert time.monotonic() - started < 2.0, err  # STOP_GRACE (1.5 s) at most, then the interpreter's exit
    assert parent.returncode == code and "Traceback" not in err
    assert not debris(tmp_path)  # the suite released its folder itself
    for record in (tmp_path / "s").glob("*/*/run.json"):
        assert Trajectory.read(record.parent).ok  # what is there is complete
    if sig == signal.SIGTERM:  # a batch system's stop: the next job's --resume finishes the suite
        resumed = subprocess.run([*cmd, "--resume"], capture_output=True, text=True, timeout=300)
        assert resumed.returncode == 0, resumed.stdout + resumed.stderr


def test_a_killed_worker_costs_only_its_own_run(tmp_path):
    cmd, parent = _suite(tmp_path)
    time.sleep(1.5)
    victim = _children(parent.pid)[0]
    os.kill(victim, signal.SIGKILL)
    out, err = parent.communicate(timeout=300)
    assert parent.returncode == 1 and "Traceback" not in err, err
    lost = [line for line in err.splitlines() if "its worker process died" in line]
    assert len(lost) == 1 and "killed by signal 9" in lost[0]  # one run lost, not every queued one
    assert out.count("FAILED RUN") == 1 and not debris(tmp_path)
    runs = [Trajectory.read(r.parent) for r in (tmp_path / "s").glob("*/*/run.json")]
    assert len(runs) == 4 and sum(r.ok for r in runs) == 3


def test_a_killed_run_leaves_no_lock_and_no_temporary_file(tmp_path):
    out = tmp_path / "run"
    process = subprocess.Popen([str(STATETIME), "run", str(LONG), "--solver", "scipy", "--out", str(out)],
                               stderr=subprocess.DEVNULL)  # fmt: skip
    wait_for(lambda: (out / LOCK).exists())
    time.sleep(1.0)
    process.send_signal(signal.SIGKILL)
    process.wait()
    wait_for(lambda: not debris(tmp_path), 5, lambda: debris(tmp_path))  # its janitor removed them
