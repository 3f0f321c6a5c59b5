"""Costs and provenance that go into run.json: wall time, peak memory, the versions of every
package that shapes a result, the code's commit and the machine."""

from __future__ import annotations

import functools
import hashlib
import os
import platform
import resource
import subprocess
import time
import tracemalloc
from contextlib import contextmanager
from importlib import metadata
from pathlib import Path

# the packages whose versions shape a result (numerics, compilation, the references, the pages)
PACKAGES = ("statetime", "numpy", "scipy", "numba", "llvmlite", "exudyn", "pandas", "matplotlib", "mpi4py")


def versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """Installed versions of the packages that shape a result, and Python's."""
    out = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


@functools.cache
def commit() -> str | None:
    """The git commit of the code that runs (with ``+dirty`` for uncommitted changes) when it
    runs from a checkout; None for an installed package."""
    root = Path(__file__).resolve().parents[2]  # the checkout: statetime/running/runinfo.py -> ../..
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()  # fmt: skip
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "")


@functools.cache
def machine() -> dict:
    """The machine a run was measured on: cores, CPU model, system."""
    model = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cores": os.cpu_count(), "cpu": model, "system": f"{platform.system()} {platform.release()}",
            "machine": platform.machine()}  # fmt: skip


CODE_PACKAGES = ("statetime", "statetime.fem", "statetime.reference", "statetime.reports",
                 "statetime.reports.compare", "statetime.reports.runner")  # fmt: skip


@functools.cache
def code_hash() -> str:
    """The :func:`source_hash` of every package of the installed statetime, wherever the install
    maps its folders: what actually computed a result. A commit string cannot say this:
    ``HEAD+dirty`` stays the same across further edits."""
    import importlib.util

    return source_hash({p: importlib.util.find_spec(p).submodule_search_locations or [] for p in CODE_PACKAGES})


def source_hash(folders: dict[str, list]) -> str:
    """SHA-256 (16 hex digits) of the modules of each package's folders (package -> folders), by
    module name and content."""
    digest = hashlib.sha256()
    for package, paths in sorted(folders.items()):
        for folder in sorted(str(f) for f in paths):
            for path in sorted(Path(folder).glob("*.py")):
                digest.update(f"{package}.{path.stem}\0".encode())
                digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def provenance() -> dict:
    """What run.json records of the code and the machine behind a result."""
    return {"versions": versions(), "commit": commit(), "code_hash": code_hash(), "machine": machine()}


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@contextmanager
def measured(info: dict, *, trace_memory: bool = False):
    """Record ``wall_time_s`` (and with ``trace_memory`` the traced heap peak
    ``peak_memory_mb``) of the enclosed block into ``info``. Kernel compilation inside the block
    (a first solve of a kind) is not the solve's time: it is added to ``compile_s`` instead."""
    from statetime.running.budget import compile_seconds

    if trace_memory:
        tracemalloc.start()
    start, compiled = time.perf_counter(), compile_seconds()
    try:
        yield info
    finally:
        compiling = compile_seconds() - compiled
        info["compile_s"] = info.get("compile_s", 0.0) + compiling
        info["wall_time_s"] = time.perf_counter() - start - compiling
        if trace_memory:
            info["peak_memory_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
        info["peak_rss_mb"] = peak_rss_mb()
        info.update(provenance())
