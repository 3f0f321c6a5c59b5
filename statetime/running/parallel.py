"""MPI, when there is one: the communicator of a run and the time slabs of its ranks.

``mpiexec -n P statetime run ...`` starts P processes; :func:`world` returns mpi4py's
``COMM_WORLD`` when the launcher says there is more than one rank (its environment
variables), else None, so that a serial run never imports or initialises MPI. mpi4py and
the MPICH wheel are the optional extra ``pip install -e '.[mpi]'``.
"""

from __future__ import annotations

import contextlib
import functools
import os

import numpy as np
from numpy.typing import NDArray

from statetime.errors import UsageError

# Launchers announce the world size: MPICH / Intel MPI (hydra: PMI_SIZE), Open MPI, Slurm's srun.
SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "SLURM_NTASKS")


# Set in the workers of a task pool over MPI ranks (task_pool): each solves its runs serially.
SERIAL_WORKER = "STATETIME_SERIAL_WORKER"


@functools.cache
def world():
    """mpi4py's COMM_WORLD if this process is one of several MPI ranks (and not a task-pool
    worker, which solves serially), else None."""
    if os.environ.get(SERIAL_WORKER):
        return None
    sizes = [os.environ.get(name, "") for name in SIZE_VARIABLES]
    if not any(size.isdigit() and int(size) > 1 for size in sizes):
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        raise UsageError("started by an MPI launcher, but mpi4py is not installed: pip install -e '.[mpi]'") from None
    comm = MPI.COMM_WORLD
    return comm if comm.Get_size() > 1 else None


def time_slabs(interval_first_element: NDArray, n_elements: int, ranks: int,
               first_weight: float = 1.0) -> list[tuple[int, int]]:  # fmt: skip
    """Contiguous element ranges (lo, hi), one per rank, made of whole pulse intervals and
    balanced by work: slab p ends at the interval boundary nearest to n_e (w + p) / (w + P - 1),
    where the first slab weighs ``first_weight`` (w) times the others (it has no incoming
    interface, so less work per element).

    Raises UsageError when there are fewer intervals than ranks (a slab would be empty).
    """
    bounds = np.append(np.asarray(interval_first_element, dtype=int), n_elements)
    if len(bounds) - 1 < ranks:
        raise UsageError(f"{ranks} ranks for {len(bounds) - 1} pulse intervals: a time slab is whole intervals, "
                         "so use at most as many ranks as intervals")  # fmt: skip
    total = first_weight + ranks - 1
    cuts = [0]
    for p in range(1, ranks):
        target = n_elements * (first_weight + p - 1) / total
        candidates = bounds[(bounds > cuts[-1]) & (bounds < n_elements)]
        candidates = candidates[: len(candidates) - (ranks - 1 - p)] if ranks - 1 - p else candidates
        cuts.append(int(candidates[np.argmin(np.abs(candidates - target))]))
    cuts.append(n_elements)
    return list(zip(cuts[:-1], cuts[1:], strict=True))


def ping_pong(comm, sizes=(8, 1 << 10, 1 << 14, 1 << 18, 1 << 22), repeats: int = 200) -> list[dict]:
    """Round-trip times between ranks 0 and 1 (mpi4py buffer messages): one row per message
    size in bytes, with the one-way time (half the round trip, median of ``repeats``)."""
    import time

    rank = comm.Get_rank()
    rows = []
    for size in sizes:
        buffer = np.zeros(max(size // 8, 1))
        times = []
        for _ in range(max(3, repeats if size <= 1 << 18 else repeats // 10)):
            comm.Barrier()
            started = time.perf_counter()
            if rank == 0:
                comm.Send(buffer, dest=1)
                comm.Recv(buffer, source=1)
            elif rank == 1:
                comm.Recv(buffer, source=0)
                comm.Send(buffer, dest=0)
            times.append((time.perf_counter() - started) / 2)
        rows.append({"bytes": int(buffer.nbytes), "one_way_s": float(np.median(times))})
    return rows


def collective_times(comm, repeats: int = 400) -> dict:
    """Seconds of one ``Allreduce`` (MAX) of three doubles, the size of Newton's norms and of a
    prefix step's status, and of one ``Sendrecv`` exchange of 8 bytes each way between ranks 0
    and 1 (a prefix round's message pattern): medians of ``repeats``, on every rank of ``comm``."""
    import time

    from mpi4py import MPI

    rank, size = comm.Get_rank(), comm.Get_size()
    values, out = np.zeros(3), np.zeros(3)
    mine, theirs = np.zeros(1), np.zeros(1)
    reduce_times, exchange_times = [], []
    for _ in range(repeats):
        comm.Barrier()
        started = time.perf_counter()
        comm.Allreduce(values, out, op=MPI.MAX)
        reduce_times.append(time.perf_counter() - started)
        comm.Barrier()
        other = 1 - rank if rank < 2 and size > 1 else MPI.PROC_NULL
        started = time.perf_counter()
        comm.Sendrecv(mine, dest=other, recvbuf=theirs, source=other)
        exchange_times.append(time.perf_counter() - started)
    return {"allreduce_s": float(np.median(reduce_times)), "sendrecv_s": float(np.median(exchange_times))}


def link_model(rows: list[dict]) -> tuple[float, float]:
    """(latency s, bandwidth bytes/s) of t = latency + bytes / bandwidth, least squares over
    the ping-pong rows."""
    sizes = np.array([r["bytes"] for r in rows], dtype=float)
    times = np.array([r["one_way_s"] for r in rows])
    slope, intercept = np.polyfit(sizes, times, 1)
    return float(max(times[0], 0.0) if intercept <= 0 else intercept), float(1.0 / slope)


if __name__ == "__main__":  # mpiexec -n 2 python -m statetime.running.parallel: the link of this machine, as JSON
    import json

    comm = world()
    if comm is None:
        raise SystemExit("run under mpiexec -n 2")
    rows = ping_pong(comm)
    collectives = collective_times(comm)
    if comm.Get_rank() == 0:
        latency, bandwidth = link_model(rows)
        print(json.dumps({"rows": rows, "latency_s": latency, "bandwidth_bytes_per_s": bandwidth, **collectives}))


def die_with_parent() -> None:
    """Ask the kernel (Linux) to send this worker SIGTERM when its parent dies, so that no worker
    of a killed suite keeps writing runs into a folder whose owner is gone."""
    import ctypes
    import ctypes.util
    import signal

    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() == 1:  # the parent died before the request: end now
            os._exit(1)


PR_SET_PDEATHSIG = 1  # prctl(2)


def worker_count(jobs: int, tasks: int) -> int:
    """Local worker processes for ``tasks`` independent runs: at most the runs and the cores
    (``--jobs 1000`` for 36 runs on 2 cores is 2 workers, not 1,000 forks)."""
    return max(1, min(jobs, tasks, os.cpu_count() or 1))


def require_executor(executor: str) -> None:
    """Refuse, before any work, an executor that cannot run here: UsageError saying how to launch it."""
    if executor == "processes":
        return
    if executor != "mpi":
        raise UsageError(f"--executor: must be 'processes' or 'mpi', got {executor!r}")
    try:
        from mpi4py import MPI
    except ImportError:
        raise UsageError("--executor mpi: needs mpi4py (pip install 'statetime[mpi]')") from None
    if MPI.COMM_WORLD.Get_size() < 2:
        raise UsageError("--executor mpi: launch with mpiexec -n N (N >= 2) python -m mpi4py.futures -m "
                         "statetime.reports.cli ...; rank 0 runs the command, the others solve")  # fmt: skip


def task_pool(jobs: int, executor: str = "mpi"):
    """The pool of workers for independent runs (a suite's, the robustness study's) over the other
    ranks of an MPI launch through mpi4py.futures (``mpiexec -n N python -m mpi4py.futures -m
    statetime.reports.cli suite ... --executor mpi``: rank 0 runs the command, ranks 1 .. N - 1
    solve); local processes are :func:`statetime.running.workers.imap_unordered`'s. Returns (pool, workers)."""
    if executor != "mpi":
        raise UsageError(
            f"task_pool is the MPI executor's; local processes: statetime.running.workers (got {executor!r})"
        )
    require_executor(executor)
    from mpi4py import MPI
    from mpi4py.futures import MPIPoolExecutor

    return MPIPoolExecutor(env={SERIAL_WORKER: "1"}), MPI.COMM_WORLD.Get_size() - 1


def end_the_job_on_a_signal(comm) -> None:
    """Under an MPI launcher: a rank that gets SIGTERM or SIGINT ends the whole job at once.

    The main thread may be blocked inside an MPI call, where no Python signal handler runs, and
    the other ranks wait for this one in a collective: a rank that merely unwound would leave the
    job hanging. So the signal is also written to a wakeup pipe (``signal.set_wakeup_fd``, from C,
    whatever the main thread is doing), a watcher thread reads it, releases the folders this rank
    owns (its lock and temporary files) and ends the process; the launcher then ends the other
    ranks, and rank 0's janitor (statetime.running.outputs) cleans up after one that was killed."""
    import signal
    import sys
    import threading
    import time

    from statetime.running.outputs import abandon

    read, write = os.pipe()
    os.set_blocking(write, False)
    signal.set_wakeup_fd(write, warn_on_full_buffer=False)
    # the main thread must not unwind on its own: on its way out it would wait in MPI_Finalize for
    # ranks that wait for it; the watcher ends the process (a Python handler is still needed, for the
    # C handler to write the wakeup byte)
    for number in (signal.SIGTERM, signal.SIGINT):
        signal.signal(number, lambda *_: None)
    rank = comm.Get_rank()

    def watch() -> None:
        number = 0
        while number not in (signal.SIGTERM, signal.SIGINT):  # every handled signal writes its byte (SIGALRM too)
            number = os.read(read, 1)[0]
        if rank != 0:  # when the launcher signalled every rank, rank 0 speaks and the launcher ends the rest
            time.sleep(1.0)
        abandon()
        try:
            name = signal.Signals(number).name
        except ValueError:
            name = f"signal {number}"
        print(f"statetime: rank {rank} of {comm.Get_size()} stopped ({name}): the MPI job ends; no partial result "
              "was kept", file=sys.stderr, flush=True)  # fmt: skip
        os._exit(128 + number)

    threading.Thread(target=watch, daemon=True, name="statetime-mpi-signals").start()
