"""MPI, when there is one: the communicator of a run and the time slabs of its ranks.

``mpiexec -n P statetime run ...`` starts P processes; :func:`world` returns mpi4py's
``COMM_WORLD`` when the launcher says there is more than one rank (its environment
variables), else None, so that a serial run never imports or initialises MPI. mpi4py and
the MPICH wheel are the optional extra ``pip install -e '.[mpi]'``.
"""

from __future__ import annotations

import functools
import os

import numpy as np
from numpy.typing import NDArray

from statetime.errors import UsageError

# Launchers announce the world size: MPICH / Intel MPI (hydra: PMI_SIZE), Open MPI, Slurm's srun.
SIZE_VARIABLES = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "SLURM_NTASKS")


@functools.cache
def world():
    """mpi4py's COMM_WORLD if this process is one of several MPI ranks, else None."""
    sizes = [os.environ.get(name, "") for name in SIZE_VARIABLES]
    if not any(size.isdigit() and int(size) > 1 for size in sizes):
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        raise UsageError("started by an MPI launcher, but mpi4py is not installed: pip install -e '.[mpi]'") from None
    comm = MPI.COMM_WORLD
    return comm if comm.Get_size() > 1 else None


def is_root() -> bool:
    """True on rank 0 of a distributed run, and in a serial run."""
    comm = world()
    return comm is None or comm.Get_rank() == 0


def time_slabs(interval_first_element: NDArray, n_elements: int, ranks: int) -> list[tuple[int, int]]:
    """Contiguous element ranges (lo, hi), one per rank, made of whole pulse intervals and
    balanced by element count: slab p ends at the interval boundary nearest to p n_e / P.

    Raises UsageError when there are fewer intervals than ranks (a slab would be empty).
    """
    bounds = np.append(np.asarray(interval_first_element, dtype=int), n_elements)
    if len(bounds) - 1 < ranks:
        raise UsageError(f"{ranks} ranks for {len(bounds) - 1} pulse intervals: a time slab is whole intervals, "
                         "so use at most as many ranks as intervals")  # fmt: skip
    cuts = [0]
    for p in range(1, ranks):
        target = p * n_elements / ranks
        candidates = bounds[(bounds > cuts[-1]) & (bounds < n_elements)]
        candidates = candidates[: len(candidates) - (ranks - 1 - p)] if ranks - 1 - p else candidates
        cuts.append(int(candidates[np.argmin(np.abs(candidates - target))]))
    cuts.append(n_elements)
    return list(zip(cuts[:-1], cuts[1:], strict=True))
