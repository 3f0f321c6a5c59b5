"""Costs and provenance that go into run.json: wall time, peak memory, the versions of every
package that shapes a result, the code's commit and the machine."""

from __future__ import annotations

import contextlib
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
    """Installed versions of the packages that shape a result, and Python's (a fresh dict each call)."""
    return dict(_versions(packages))


@functools.cache
def _versions(packages: tuple[str, ...]) -> dict[str, str]:
    # read once per process: what a process has imported does not change while it runs, and reading the
    # metadata of nine packages cost 10 ms of every solve (a third of a compiled DOP853 on type200-3s)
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


# the installed packages whose folders hold statetime's code (the others are found below them)
CODE_ROOTS = ("statetime", "statetime.reference", "statetime.reports")


def code_packages() -> dict[str, list[str]]:
    """Every package of the installed statetime -> its folders: the roots (wherever the install maps
    them) and every folder with an ``__init__.py`` below them, found on disk, so that a new package
    is covered without a list to keep."""
    import importlib.util

    out: dict[str, list[str]] = {}
    for root in CODE_ROOTS:
        for folder in importlib.util.find_spec(root).submodule_search_locations or []:
            out.setdefault(root, []).append(str(folder))
            for init in sorted(Path(folder).rglob("__init__.py")):
                if init.parent != Path(folder) and "__pycache__" not in init.parts:
                    relative = init.parent.relative_to(folder).parts
                    out.setdefault(".".join((root, *relative)), []).append(str(init.parent))
    return out


@functools.cache
def code_hash() -> str:
    """The :func:`source_hash` of every package of the installed statetime, wherever the install
    maps its folders: what actually computed a result. A commit string cannot say this:
    ``HEAD+dirty`` stays the same across further edits."""
    return source_hash(code_packages())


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


def reset_peak_rss() -> bool:
    """Start this process's peak resident memory afresh (Linux: ``5`` to /proc/self/clear_refs resets
    VmHWM), so that :func:`peak_rss_mb` is one run's peak, not the worker's since it began. False
    where the system cannot (the peak is then the process's)."""
    try:
        with open("/proc/self/clear_refs", "w", encoding="ascii") as handle:
            handle.write("5")
    except OSError:
        return False
    return _vm_hwm_kib() is not None


def _vm_hwm_kib() -> int | None:
    with contextlib.suppress(OSError, ValueError), open("/proc/self/status", encoding="ascii") as handle:
        for line in handle:
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    return None


def peak_rss_mb() -> float:
    """Peak resident memory of this process since the last :func:`reset_peak_rss` (or since it
    began), MiB: Linux's VmHWM, else the getrusage high-water mark (KiB on Linux)."""
    hwm = _vm_hwm_kib()
    return (hwm if hwm is not None else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) / 1024.0


@contextmanager
def measured(info: dict, *, trace_memory: bool = False):
    """Record ``wall_time_s``, the peak resident memory ``peak_rss_mb`` (of this block where the
    system can reset it: ``peak_rss_scope``) and with ``trace_memory`` the traced heap peak
    ``peak_memory_mb`` of the enclosed block into ``info``. Kernel compilation inside the block
    (a first solve of a kind) is not the solve's time: it is added to ``compile_s`` instead."""
    from statetime.running.budget import compile_seconds

    if trace_memory:
        tracemalloc.start()
    info["peak_rss_scope"] = "run" if reset_peak_rss() else "process"  # "process": since the worker began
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
