"""Costs and provenance that go into run.json: wall time, peak memory, package versions."""

from __future__ import annotations

import platform
import resource
import time
import tracemalloc
from contextlib import contextmanager
from importlib import metadata

PACKAGES = ("statetime", "numpy", "scipy", "exudyn")


def versions(packages: tuple[str, ...] = PACKAGES) -> dict[str, str]:
    """Installed versions of the packages that shape a result, and Python's."""
    out = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, MiB (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@contextmanager
def measured(info: dict, *, trace_memory: bool = False):
    """Record ``wall_time_s`` (and with ``trace_memory`` the traced heap peak
    ``peak_memory_mb``) of the enclosed block into ``info``."""
    if trace_memory:
        tracemalloc.start()
    start = time.perf_counter()
    try:
        yield info
    finally:
        info["wall_time_s"] = time.perf_counter() - start
        if trace_memory:
            info["peak_memory_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
        info["peak_rss_mb"] = peak_rss_mb()
        info["versions"] = versions()
