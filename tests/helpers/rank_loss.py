"""The smallest MPI job of the project's own process tree, for the rank-loss test: every rank
installs the run's signal watcher, rank 0 claims an output folder (its lock and janitor) and says
so, then the ranks wait on one another in collectives, as a distributed Newton does, until a rank
is lost. Launched as ``mpiexec -n P python rank_loss.py OUT``."""

import sys
import time

from statetime.running.outputs import claim
from statetime.running.parallel import end_the_job_on_a_signal, world

comm = world()
end_the_job_on_a_signal(comm)
with claim(sys.argv[1]) if comm.Get_rank() == 0 else open("/dev/null") as _:
    comm.Barrier()
    if comm.Get_rank() == 0:
        print("ready", flush=True)
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        comm.allreduce(1)
