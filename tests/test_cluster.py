"""Cluster use: memory limits of cgroups and the batch system, locks on shared file systems,
independent runs spread over an MPI launch (mpi4py.futures)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from statetime.errors import UsageError
from statetime.running.outputs import LOCK, claim
from statetime.running.resources import available_memory

GIB = 2.0**30


def fake_root(tmp_path: Path, cgroup: str, files: dict[str, str], available_kib: int = 20 * 2**20) -> Path:
    (tmp_path / "proc/self").mkdir(parents=True)
    (tmp_path / "proc/meminfo").write_text(f"MemTotal: 25000000 kB\nMemAvailable: {available_kib} kB\n")
    (tmp_path / "proc/self/cgroup").write_text(cgroup)
    (tmp_path / "proc/self/status").write_text("VmRSS: 102400 kB\n")
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


def test_memory_is_the_least_of_the_machine_the_cgroup_and_the_batch_job(tmp_path):
    v2 = fake_root(tmp_path / "v2", "0::/job/42\n", {"sys/fs/cgroup/job/42/memory.max": str(4 * 2**30),
                                                     "sys/fs/cgroup/job/42/memory.current": str(2**30)})  # fmt: skip
    assert available_memory(v2, {}) == pytest.approx(3 * GIB)
    unlimited = fake_root(tmp_path / "v2max", "0::/\n", {"sys/fs/cgroup/memory.max": "max"})
    assert available_memory(unlimited, {}) == pytest.approx(20 * GIB)
    v1 = fake_root(tmp_path / "v1", "4:memory:/slurm/uid_0/job_7\n0::/\n",
                   {"sys/fs/cgroup/memory/slurm/uid_0/job_7/memory.limit_in_bytes": str(2 * 2**30),
                    "sys/fs/cgroup/memory/slurm/uid_0/job_7/memory.usage_in_bytes": str(2**29)})  # fmt: skip
    assert available_memory(v1, {}) == pytest.approx(1.5 * GIB)
    # Slurm's job limit (MB), less what this process already holds (VmRSS 100 MiB)
    assert available_memory(unlimited, {"SLURM_MEM_PER_NODE": "2048"}) == pytest.approx(2 * GIB - 100 * 2**20)
    per_cpu = {"SLURM_MEM_PER_CPU": "1024", "SLURM_CPUS_ON_NODE": "4"}
    assert available_memory(unlimited, per_cpu) == pytest.approx(4 * GIB - 100 * 2**20)


def test_a_lock_of_another_host_is_never_taken_over(tmp_path):
    out = tmp_path / "shared"
    out.mkdir()
    (out / LOCK).write_text(json.dumps({"host": "node-17.cluster", "pid": 999999}))  # that pid is not alive here
    with pytest.raises(UsageError, match=r"pid 999999 on host node-17.cluster\) is writing here.*never taken over"):
        with claim(out):
            pass
    assert json.loads((out / LOCK).read_text())["host"] == "node-17.cluster"  # left as it was
    (out / LOCK).write_text(json.dumps({"host": socket.gethostname(), "pid": 999999}))  # this host's, dead
    with claim(out) as folder:
        assert json.loads((folder / LOCK).read_text()) == {"host": socket.gethostname(), "pid": os.getpid()}


def test_a_lock_that_is_a_folder_is_one_line(tmp_path):
    (tmp_path / "x" / LOCK).mkdir(parents=True)
    with pytest.raises(UsageError, match="is a folder, not a lock file"):
        with claim(tmp_path / "x"):
            pass


def test_many_concurrent_starts_never_overlap(tmp_path):
    """Twelve processes claim one folder at once, five times: their ownerships never overlap
    (a refused one exits; a later one may own the folder after the first has let go)."""
    script = ("import sys, time\nfrom statetime.running.outputs import claim\nfrom statetime.errors import UsageError\n"
              "try:\n    with claim(sys.argv[1]):\n        t0 = time.time(); time.sleep(0.5)\n"
              "        print('owner', t0, time.time(), flush=True)\n"
              "except UsageError:\n    print('refused')\n")  # fmt: skip
    owners = 0
    for round_ in range(5):
        folder = tmp_path / f"r{round_}"
        procs = [subprocess.Popen([sys.executable, "-c", script, str(folder)], stdout=subprocess.PIPE, text=True)
                 for _ in range(12)]  # fmt: skip
        lines = [p.communicate(timeout=120)[0].split() for p in procs]
        spans = sorted((float(w[1]), float(w[2])) for w in lines if w and w[0] == "owner")
        assert spans and all(a[1] <= b[0] for a, b in zip(spans, spans[1:], strict=False)), spans
        owners += len(spans)
    assert owners < 5 * 12  # most starts were refused while another owned the folder


def test_a_suite_spread_over_mpi_ranks_writes_what_a_local_suite_writes(tmp_path):
    mpiexec = Path(sys.executable).parent / "mpiexec"
    if not mpiexec.exists():
        pytest.skip("the mpi extra (mpi4py, mpiexec) is not installed")
    args = ["suite", "torque-free-top", "ballistic-pulses", "--solvers", "statetime", "scipy"]
    local = subprocess.run([sys.executable, "-m", "statetime.reports.cli", *args, "--jobs", "2", "--out", "local"],
                           cwd=tmp_path, capture_output=True, text=True, timeout=300)  # fmt: skip
    assert local.returncode == 0, local.stderr
    spread = subprocess.run([str(mpiexec), "-n", "3", sys.executable, "-m", "mpi4py.futures", "-m",
                             "statetime.reports.cli", *args, "--executor", "mpi", "--out", "mpi"], cwd=tmp_path,
                            capture_output=True, text=True, timeout=300)  # fmt: skip
    assert spread.returncode == 0, spread.stdout + spread.stderr
    assert "2 workers over MPI" in spread.stderr
    for name in ("torque-free-top", "ballistic-pulses"):
        for solver in ("statetime", "scipy"):
            a = pd.read_csv(tmp_path / "local" / name / solver / "trajectory.csv")
            b = pd.read_csv(tmp_path / "mpi" / name / solver / "trajectory.csv")
            pd.testing.assert_frame_equal(a, b)
        assert (tmp_path / "mpi" / name / "report.html").is_file()
    assert sorted(p.name for p in (tmp_path / "mpi").iterdir()) == sorted(
        p.name for p in (tmp_path / "local").iterdir()
    )
