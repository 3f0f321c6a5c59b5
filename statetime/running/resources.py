"""What a run will need, estimated from the scenario before any work, and the check that
rejects what cannot fit (a :class:`~statetime.errors.ScenarioError` naming the key that sets
the size, exit code 2 on the command line).

Each solver states its demands (:meth:`statetime.solvers.Solver.demands`): bytes of memory
and, for fixed-step integrators, steps. The per-unit costs below are measured peaks on this
project's runs, rounded up; they are estimates, meant to stop a run that needs 60 GiB on a
24 GiB machine before it allocates, not to predict the last megabyte.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
from dataclasses import dataclass
from pathlib import Path

from statetime.errors import ScenarioError

# Resident bytes per sample row through sampling, the trajectory table and the CSV writer
# (25 doubles in the table, 18 in the states, the grid, and the aerodynamic columns).
BYTES_PER_SAMPLE = 1024
# The interpreter with NumPy, SciPy and numba loaded.
BASE_BYTES = 300 * 2**20


@dataclass(frozen=True)
class Demand:
    """One thing a run needs: ``key`` (the scenario key that sets it), ``what`` (for the
    message, e.g. "4.1e+06 unknowns"), ``nbytes`` of memory and ``steps`` of work."""

    key: str
    what: str
    nbytes: float = 0.0
    steps: float = 0.0


def element_count(scenario) -> int:
    """Elements of the state-time mesh: (pulses + 1) x elements_per_interval."""
    return (scenario.pulses.count + 1) * scenario.statetime.elements_per_interval


def sample_count(scenario) -> float:
    """Rows of the sample grid (both limits at every pulse), without building it."""
    pulses = scenario.pulses.count
    if scenario.output.sample == "nodes":
        return element_count(scenario) + 1 + pulses
    return scenario.duration / float(scenario.output.sample) + 1 + 2 * pulses


def sample_demand(scenario) -> Demand:
    rows = sample_count(scenario)
    key = "output.sample" if scenario.output.sample != "nodes" else "statetime.elements_per_interval"
    return Demand(key, f"{rows:.3g} sample rows", nbytes=rows * BYTES_PER_SAMPLE)


def available_memory(root: Path = Path("/"), environ: dict | None = None) -> float:
    """Bytes this process may still allocate: the least of the machine's MemAvailable
    (/proc/meminfo), the room left under its cgroup's memory limit (v2 ``memory.max`` less
    ``memory.current``, or v1 ``memory.limit_in_bytes`` less ``memory.usage_in_bytes``) and the
    batch job's limit (Slurm's SLURM_MEM_PER_NODE, or SLURM_MEM_PER_CPU x SLURM_CPUS_ON_NODE,
    in MB), so that a job is refused before the scheduler kills it. ``root`` and ``environ`` are
    for tests."""
    environ = os.environ if environ is None else environ
    available = _proc_bytes(root / "proc/meminfo", "MemAvailable:")
    if available is None:
        available = float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    limits = [available] + _cgroup_room(root)
    slurm = _slurm_limit(environ)
    if slurm is not None:  # the job's limit counts what this process already holds (VmRSS)
        limits.append(slurm - (_proc_bytes(root / "proc/self/status", "VmRSS:") or 0.0))
    return max(min(limits), 0.0)


def _proc_bytes(path: Path, key: str) -> float | None:
    """The ``key: N kB`` entry of a /proc file in bytes, or None where there is none."""
    try:
        for line in path.read_text().splitlines():
            if line.startswith(key):
                return float(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _read_number(path: Path) -> float | None:
    """A cgroup file's number; None where it is absent, unreadable or "max" (no limit)."""
    try:
        text = path.read_text().strip()
    except OSError:
        return None
    return float(text) if text.isdigit() else None


def _cgroup_room(root: Path) -> list[float]:
    """Bytes left under this process's cgroup memory limits (v2 and v1; [] where none is set)."""
    try:
        lines = (root / "proc/self/cgroup").read_text().splitlines()
    except OSError:
        return []
    room = []
    for line in lines:
        hierarchy, _, rest = line.partition(":")
        controllers, _, path = rest.partition(":")
        path = path.lstrip("/")
        if hierarchy == "0" and not controllers:  # cgroup v2: the unified hierarchy
            folder = root / "sys/fs/cgroup" / path
            limit, used = _read_number(folder / "memory.max"), _read_number(folder / "memory.current")
        elif "memory" in controllers.split(","):  # cgroup v1
            folder = root / "sys/fs/cgroup/memory" / path
            limit, used = _read_number(folder / "memory.limit_in_bytes"), _read_number(folder / "memory.usage_in_bytes")
            if limit is not None and limit >= 2**60:  # v1 writes "no limit" as a huge number
                limit = None
        else:
            continue
        if limit is not None:
            room.append(limit - (used or 0.0))
    return room


def _slurm_limit(environ) -> float | None:
    """The batch job's memory limit in bytes (Slurm), or None."""
    try:
        if environ.get("SLURM_MEM_PER_NODE"):
            return float(environ["SLURM_MEM_PER_NODE"]) * 2**20
        if environ.get("SLURM_MEM_PER_CPU"):
            cpus = float(environ.get("SLURM_CPUS_ON_NODE") or environ.get("SLURM_CPUS_PER_TASK") or 1)
            return float(environ["SLURM_MEM_PER_CPU"]) * 2**20 * cpus
    except ValueError:
        return None
    return None


def check(scenario, solver: str, demands: list[Demand], memory: float | None = None) -> None:
    """Raise ScenarioError (naming the largest demand's key) if the demands exceed the
    available ``memory`` (bytes; default :func:`available_memory`) or ``[limits] max_steps``."""
    limit = scenario.limits.max_steps
    for demand in demands:
        if demand.steps > limit:
            raise ScenarioError(scenario.source, demand.key, f"{solver} needs {demand.steps:.3g} steps "
                                f"({demand.what}), more than limits.max_steps = {limit}")  # fmt: skip
    need = BASE_BYTES + sum(d.nbytes for d in demands)
    have = available_memory() if memory is None else memory
    if need > have:
        largest = max(demands, key=lambda d: d.nbytes)
        raise ScenarioError(scenario.source, largest.key, f"{solver} needs about {gib(need)} ({largest.what}); "
                            f"this machine has {gib(have)} available")  # fmt: skip


def gib(nbytes: float) -> str:
    return f"{nbytes / 2**30:.3g} GiB" if nbytes < 2**30 * 1e6 else f"{nbytes / 2**30:.2e} GiB"


# glibc's mallopt parameters, and the values the state-time solver sets (keep_freed_memory)
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD = 32 * 2**20  # the largest glibc accepts on 64-bit; a 256-element chunk's arrays are 1-8 MB
TRIM_THRESHOLD = 2**31


@functools.cache
def keep_freed_memory() -> bool:
    """Ask the C allocator (glibc) to keep freed blocks for reuse instead of returning them
    to the system: the state-time solver allocates and frees the same few-MB arrays (a
    chunk's element Jacobians and blocks) thousands of times, and by default each one above
    glibc's mmap threshold is a fresh mapping whose pages fault on first touch; the peak
    resident memory does not grow (the blocks are reused, not added). Returns False where
    there is no glibc (nothing is changed). The setting is the process's: made once (finding
    the C library runs ``ldconfig``, a millisecond a solve)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD))
