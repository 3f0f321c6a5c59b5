"""The whole-flight Newton solve distributed over MPI ranks in time slabs.

Rank p owns the contiguous elements lo_p .. hi_p - 1 (whole pulse intervals, balanced by
element count: :func:`statetime.running.parallel.time_slabs`): their unknowns, their element
Jacobians and factored blocks, their residual rows. It also reads the nodes of element
lo_p - 1 (the ghost element, owned by rank p - 1), exchanged before every evaluation.
Newton's norms are global maxima (``allreduce``), so every rank takes the same steps.

One Newton step, J du = r, is block lower-triangular in time (statetime.fem.blocks). A
slab's solution is affine in what enters it from the slab before, the interface
z = (U_{lo-1} (15 k), the last node of U_{lo-2} (15), the sliding increment s_{j-1} (2)):

    x_p = x_p^0 + G_p z_p,    z_{p+1} = a_p + Phi_p z_p.

(in cG; in dG a slab reads only the last node of U_{lo-1} (18) and s_{j-1}, and z, Phi_p and the
compositions below are that active part's: n_z = 20 where the whole z has 18 (k + 2) + 2 values.)

1. every rank assembles and factors its slab's blocks (kept for step 3) and sweeps them;
   ranks p > 0 carry 1 + n_z columns (the right-hand side and the response to each unit
   interface value), which yields a_p and the slab propagator Phi_p (n_z x n_z);
2. the interface recurrence over the P slabs: rank 0 runs it (P - 1 small matrix-vector
   products) and scatters z_p (``slab_interface = "propagator"``), or the ranks solve it by a
   parallel prefix of the affine maps z -> a_p + Phi_p z (``"prefix"``: recursive doubling,
   ceil(log2 P) rounds of one exchange and one n_z x n_z composition, the paper's log-depth
   interface), which falls back to rank 0's recurrence where composing the maps as matrices
   would lose the step to rounding (cG's long slabs);
3. ranks p > 0 sweep their stored blocks once more from z_p (one column): x_p.

The extra work against the serial sweep is the n_z-column recurrence of step 1 and the
second sweep of step 3; the memory is the slab's stored blocks (about total / P).

For few ranks that extra work costs more than the parallel sweeps save, and the interface
goes rank to rank instead (``[statetime] slab_interface = "pipeline"``): every rank
assembles and factors its slab at once, then rank p waits for z_p from rank p - 1, sweeps
its slab once (one column, the serial sweep's work) and sends z_{p+1} on. The sweeps run in
turn (n_e single-column sweeps on the critical path), the assembly in parallel; per Newton
step and element the propagator form costs (c_asm + c_col + c_2nd) / P against c_asm / P +
c_single for the pipeline, so the pipeline wins while P < (c_col + c_2nd) / c_single
(measured 13 at 15 s: :data:`PIPELINE_RANKS`, what ``"auto"`` uses; beyond it, the prefix).
"""

from __future__ import annotations

import os
import time

import numpy as np
from numpy.typing import NDArray

from statetime.errors import BudgetError, SolverError, UsageError
from statetime.fem import scan, sequencing
from statetime.fem.blocks import BlockSweep
from statetime.fem.linear import BACKENDS
from statetime.fem.newton import newton_solve
from statetime.fem.problem import problem_for
from statetime.fem.solution import StateTimeSolution
from statetime.fem.system import DiscreteSystem
from statetime.running.parallel import time_slabs
from statetime.running.runinfo import peak_rss_mb

# Rank 0 has no incoming interface: per element and Newton step it assembles and sweeps one
# column, the others also carry 15 k + 17 columns and sweep twice, so rank 0 takes more elements.
# The ratio of the per-element costs measured on balanced slabs (type200-3s, 2 ranks, one thread
# each: 54 us on rank 0 against 73 us on rank 1).
FIRST_SLAB_WEIGHT = 1.35
# "auto": the pipeline up to this many ranks, the propagator columns beyond. The crossover
# (c_col + c_2nd) / c_single per element and Newton step, measured at 15 s: (17.7 + 3.1) / 1.6 us.
PIPELINE_RANKS = 12
PIPE_TAG = 17  # the tag of the interface messages from rank to rank
PREFIX_TAG = 18  # the tag of the parallel prefix's exchanges
SINGULAR = "block sweep: a diagonal block of the Jacobian is singular; try more elements per interval"


def active_interface(node_size: int, stride: int, shared_rows: bool, sliding_size: int) -> NDArray:
    """The indices, in the slab interface z = (U_{lo-1} (n_s stride), the last node of U_{lo-2} (n_s),
    the sliding increment (``sliding_size``: the rigid body's dV_h, dc_h)), of what a slab's sweep reads:
    all of z where element lo - 1's last test rows join group lo (cG); else (dG) only the last node of
    U_{lo-1} and the increment (B acts on that node alone and C is zero), 20 of dG(3)'s 92 values."""
    m = node_size * stride
    if shared_rows:
        return np.arange(m + node_size + sliding_size)
    return np.concatenate((np.arange(m - node_size, m), m + node_size + np.arange(sliding_size)))


def slab_interface(setting: str, ranks: int) -> str:
    """The interface of ``ranks`` time slabs for ``[statetime] slab_interface`` = ``setting``."""
    if setting != "auto":
        return setting
    return "pipeline" if ranks <= PIPELINE_RANKS else "prefix"


class SlabSweep:
    """One rank's part of every Newton step (steps 1-3 of the module docstring)."""

    def __init__(self, comm, problem, slabs: list[tuple[int, int]], threads: int | None,
                 col_scale: NDArray, interface: str = "propagator") -> None:  # fmt: skip
        self.comm, self.problem, self.slabs, self.threads = comm, problem, slabs, threads
        self.interface = interface
        self.rank, self.size = comm.Get_rank(), comm.Get_size()
        self.ns = problem.mesh.node_size
        self.m = self.ns * problem.mesh.stride
        self.n_slide = problem.formulation.sliding_size
        self.n_z = self.m + self.ns + self.n_slide
        # the maps and the propagator columns are of the part of z the sweep reads (dG(3): 20 of 92 values)
        self.active = active_interface(self.ns, problem.mesh.stride, problem.mesh.shared_rows, self.n_slide)
        self.n_a = len(self.active)
        self.seconds = {"assembly": 0.0, "sweep": 0.0, "interface": 0.0, "second_sweep": 0.0, "exchange": 0.0,
                        "residual": 0.0, "wait": 0.0}  # fmt: skip
        self.cpu_seconds = dict.fromkeys(self.seconds, 0.0)
        self.propagator_norms: list[float] = []  # ||Phi_p|| (2-norm, Newton's column scales), every step
        self.prefix_rounds = 0  # the parallel prefix's rounds, ceil(log2 P)
        self.prefix_growth: list[float] = []  # per round, the largest ||X|| ||Y|| of its compositions, any step
        self.prefix_amplification = 0.0  # the largest ||X|| ||Y|| of a composition X o Y (scaled)
        self.warnings: list[str] = []
        self.col_scale = col_scale  # Newton's column scales (15 N,), for the propagator norms
        self.steps = 0

    @staticmethod
    def now() -> tuple[float, float]:
        """(wall, CPU) seconds: the clocks that :meth:`clock` reads."""
        return time.perf_counter(), time.process_time()

    def clock(self, name: str, started: tuple[float, float]) -> tuple[float, float]:
        """Add the wall and CPU seconds since ``started`` to part ``name``; returns now. The CPU
        seconds of the compute parts are what an oversubscribed run can check a cost model with
        (its wall clocks are shared with other ranks, and a rank waiting in MPI may spin)."""
        now = self.now()
        self.seconds[name] += now[0] - started[0]
        self.cpu_seconds[name] += now[1] - started[1]
        return now

    def step(self, system: DiscreteSystem, rhs: NDArray) -> NDArray:
        """x with J x = rhs on this rank's slab, ``system`` (rhs and x: the slab's rows, (15 k n,))."""
        mesh, m = self.problem.mesh, self.m
        lo, hi = self.slabs[self.rank]
        started = self.now()
        sweep = BlockSweep.for_mesh(mesh, s_rows=system.sliding_rows())
        self.problem.formulation.impulse_jacobian(self.problem, sweep)
        failed = ""
        try:
            if lo > 0 and mesh.shared_rows:  # element lo - 1's last test rows belong to this slab's first group
                ghost = next(system.jacobian_chunks(then=sweep.prepare, elements=slice(lo - 1, lo), chunk=1))
                sweep.carry = ghost.tail
            chunks = list(system.jacobian_chunks(then=sweep.prepare))
        except ZeroDivisionError:
            failed, chunks = SINGULAR, []
        started = self.clock("assembly", started)
        groups = np.asarray(rhs, dtype=float).reshape(hi - lo, m)
        out = np.empty_like(groups)
        j0, j1 = mesh.element_interval[lo], mesh.element_interval[hi - 1]
        if self.interface == "pipeline":
            return self._pipeline(sweep, chunks, groups, out, lo, j0, j1, failed, started)
        return self._propagator(sweep, chunks, groups, out, lo, hi, j0, j1, failed, started)

    def _root_recurrence(self, leaving: NDArray, phi: NDArray) -> NDArray:
        """Step 2 as the propagator form runs it: rank 0 gathers every (a_p, Phi_p), runs the
        recurrence (P - 1 products) and scatters z_p."""
        parts = self.comm.gather((leaving, phi), root=0)
        incoming = None
        if self.rank == 0:
            incoming = [np.zeros(self.n_a)]
            for a_p, phi_p in parts[:-1]:
                incoming.append(a_p + phi_p @ incoming[-1])
        return self.comm.scatter(incoming, root=0)

    def _parallel_prefix(self, leaving: NDArray, phi: NDArray, lo: int, hi: int, failed: str) -> NDArray | None:
        """Step 2 as a parallel prefix of the affine maps f_p(z) = Phi_p z + a_p over the ranks
        (recursive doubling: ceil(log2 P) rounds of one exchange and one composition each, an
        inclusive scan, then one more exchange of a vector): rank p ends with the offset of
        f_(p-1) o ... o f_0, which is z_p. The maps are composed in Newton's column scales (the
        interface's units, where the unknowns are O(1)); each composition X o Y costs rounding of
        about eps ||X|| ||Y||, bounded here by :func:`statetime.fem.scan.norm_bound` of each factor
        (an upper bound of the 2-norm in O(n_z^2), where the 2-norms' SVDs cost more than the composition),
        and the largest such product over every rank and round (``amplification``) decides, as for
        the element scan (:mod:`statetime.fem.scan`): above ``scan.MAX_AMPLIFICATION`` this step's
        z comes from the root recurrence instead (None is returned), and the solve goes on with the
        pipeline (a warning in run.json), never with a wrong step. ``failed`` (this rank's step 1) and
        the amplification reach every rank in one allreduce, after the rounds (a failed rank composes
        zeros): per step one collective, not one per round."""
        from mpi4py import MPI

        # nothing enters the first slab (Phi_0 = 0): its input has no scale to take
        s_in = self._interface_scale(lo) if lo > 0 else np.ones(self.n_a)
        s_out = self._interface_scale(hi)
        # f_p in scaled units (zero if step 1 failed), as one buffer [Phi | a] (n_a, n_a + 1)
        total = np.column_stack((s_out[:, None] * phi / s_in[None, :], s_out * leaving))
        theirs = np.empty_like(total)
        growth, distance = [], 1
        while distance < self.size:  # round r: f_p o ... o f_(p - 2^(r+1) + 1) from the map of p - 2^r
            right = self.rank + distance if self.rank + distance < self.size else MPI.PROC_NULL
            left = self.rank - distance if self.rank >= distance else MPI.PROC_NULL
            self.comm.Sendrecv(total, dest=right, sendtag=PREFIX_TAG, recvbuf=theirs, source=left, recvtag=PREFIX_TAG)
            this_round = 0.0
            if left != MPI.PROC_NULL:
                later, earlier = (total[None, :, :-1], total[None, :, -1]), (theirs[None, :, :-1], theirs[None, :, -1])
                this_round = scan.amplification(later, earlier, tight=True)
                this_round = this_round if np.isfinite(this_round) else np.inf  # NaN has no order across ranks
                phi_c, a_c = scan.compose(later, earlier)
                total = np.column_stack((phi_c[0], a_c[0]))
            growth.append(this_round)
            distance *= 2
        # z_p = the offset of rank p - 1's inclusive composition (rank 0: nothing enters)
        right = self.rank + 1 if self.rank + 1 < self.size else MPI.PROC_NULL
        left = self.rank - 1 if self.rank >= 1 else MPI.PROC_NULL
        z = np.zeros(self.n_a)
        self.comm.Sendrecv(np.ascontiguousarray(total[:, -1]), dest=right, sendtag=PREFIX_TAG, recvbuf=z, source=left,
                           recvtag=PREFIX_TAG)  # fmt: skip
        status = np.array([1.0 if failed else 0.0, *growth])
        self.comm.Allreduce(MPI.IN_PLACE, status, op=MPI.MAX)
        if status[0]:  # step 1's one failure (every rank raises alike)
            raise SolverError(SINGULAR)
        growth = status[1:].tolist()
        amplification = max(growth, default=0.0)
        self.prefix_rounds = len(growth)
        self.prefix_growth = [max(a, b) for a, b in zip(self.prefix_growth, growth, strict=False)] or growth
        self.prefix_amplification = max(self.prefix_amplification, amplification)
        if amplification > scan.MAX_AMPLIFICATION:
            return None
        return z / s_in  # back in the unknowns' units

    def _propagator(self, sweep: BlockSweep, chunks: list, groups: NDArray, out: NDArray, lo: int, hi: int, j0: int,
                    j1: int, failed: str, started: tuple[float, float]) -> NDArray:  # fmt: skip
        """Steps 1-3 of the module docstring: every slab at once with the propagator columns, the
        interface recurrence on rank 0, the second sweep."""
        mesh, m = self.problem.mesh, self.m
        leaving, phi = np.zeros(self.n_a), np.zeros((self.n_a, self.n_a))
        if not failed:
            try:
                if self.rank == 0:  # nothing enters the first slab: its sweep is the answer
                    leaving = self._sweep_once(sweep, chunks, groups, out, lo, j1)
                else:
                    ns = self.ns
                    unit = np.zeros((self.n_z, 1 + self.n_a))  # the right-hand side, then a unit per active value
                    unit[self.active, 1 + np.arange(self.n_a)] = 1.0
                    state, last_node = unit[:m].copy(), unit[m : m + ns].copy()
                    s_values = np.zeros((len(mesh.interval_first_element), self.n_slide, 1 + self.n_a))
                    s_values[j0 - 1] = unit[m + ns :]
                    for chunk in chunks:
                        a = chunk.lo - lo
                        sweep.sweep_columns(chunk, groups[a : a + chunk.n], state, last_node, s_values)
                    z = np.vstack((state, last_node, s_values[j1]))[self.active]
                    leaving, phi = z[:, 0].copy(), z[:, 1:].copy()
                    scaled = self._interface_scale(hi)[:, None] * phi / self._interface_scale(lo)[None, :]
                    self.propagator_norms.append(float(np.linalg.norm(scaled, 2)))
            except ZeroDivisionError:
                failed = SINGULAR
        started = self.clock("sweep", started)
        from mpi4py import MPI

        # step 2: the interface, by the parallel prefix (its one collective tells every rank of a
        # failure in step 1) or the root recurrence
        if self.interface == "prefix":
            z_in = self._parallel_prefix(leaving, phi, lo, hi, failed)
        else:
            z_in = None
            failed = self.comm.allreduce(failed, op=MPI.MAX)  # a message beats "": every rank fails together
            if failed:
                raise SolverError(failed)
        if z_in is None:
            if self.interface == "prefix":  # the composed maps would lose the step to rounding
                self.interface = "pipeline"
                self.warnings.append(
                    f"slab_interface 'prefix': the composed slab maps amplify rounding by "
                    f"{self.prefix_amplification:.3g} (> {scan.MAX_AMPLIFICATION:.0e}) in Newton's scales, which "
                    "would lose the step; this step took the root recurrence and the solve went on with the pipeline"
                )
            z_in = self._root_recurrence(leaving, phi)
        started = self.clock("interface", started)
        if self.rank > 0:  # step 3: the slab's own solution from what enters it
            self._enter(sweep, z_in, j0)
            self._sweep_once(sweep, chunks, groups, out, lo, j1)
            self.clock("second_sweep", started)
        self.steps += 1
        return out.ravel()

    def _pipeline(self, sweep: BlockSweep, chunks: list, groups: NDArray, out: NDArray, lo: int, j0: int, j1: int,
                  failed: str, started: tuple[float, float]) -> NDArray:  # fmt: skip
        """The rank-to-rank interface (module docstring): wait for z_p, sweep once, pass z_{p+1} on.
        A failed rank sends None, so the ranks after it fail too instead of waiting."""
        if self.rank > 0:
            z_in = self.comm.recv(source=self.rank - 1, tag=PIPE_TAG)
            started = self.clock("wait", started)
            if z_in is None:
                failed = failed or "block sweep failed on an earlier time slab"
            else:
                self._enter(sweep, z_in, j0)
        leaving = None
        if not failed:
            try:
                leaving = self._sweep_once(sweep, chunks, groups, out, lo, j1)
            except ZeroDivisionError:
                failed = SINGULAR
        if self.rank + 1 < self.size:
            self.comm.send(leaving, dest=self.rank + 1, tag=PIPE_TAG)
        self.clock("sweep", started)
        from mpi4py import MPI

        failed = self.comm.allreduce(failed, op=MPI.MAX)
        if failed:
            raise SolverError(failed)
        self.steps += 1
        return out.ravel()

    def _enter(self, sweep: BlockSweep, z_active: NDArray, j0: int) -> None:
        """Start the recurrence from the interface value that enters the slab (U_{lo-1}, the last node
        of U_{lo-2}, the sliding increment of the interval before, j0 - 1), its active part (n_a,)."""
        m, ns = self.m, self.ns
        z = np.zeros(self.n_z)  # what the sweep does not read is zero
        z[self.active] = z_active
        sweep.state[:] = z[:m]
        sweep.last_node[:] = z[m : m + ns]
        sweep.s_values[:] = 0.0
        sweep.s_values[j0 - 1] = z[m + ns :]

    def _sweep_once(self, sweep: BlockSweep, chunks: list, groups: NDArray, out: NDArray, lo: int, j1: int) -> NDArray:
        """One single-column sweep of the slab's prepared chunks into ``out``; returns the active part
        (n_a,) of the interface value that leaves the slab (the slab's last interval is j1)."""
        for chunk in chunks:
            a = chunk.lo - lo
            out[a : a + chunk.n] = sweep.sweep(chunk, groups[a : a + chunk.n])
        return np.concatenate((sweep.state, sweep.last_node, sweep.s_values[j1]))[self.active]

    def _interface_scale(self, boundary: int) -> NDArray:
        """Newton's column scales of the interface's active part at an element boundary (U_{b-1}, the
        last node of U_{b-2}; 1 for the sliding increments): Phi in these units is dimensionless."""
        m, ns = self.m, self.ns
        col = self.col_scale
        return np.concatenate((col[m * (boundary - 1) : m * boundary],
                               col[m * (boundary - 1) - ns : m * (boundary - 1)] if boundary > 1
                               else np.ones(ns), np.ones(self.n_slide)))[self.active]  # fmt: skip

    def exchange(self, nodal: NDArray) -> None:
        """Send to the next rank what its ghost element reads: the nodes of this slab's last
        element and of the first element of its last interval (where that interval's sliding
        expansion point is taken); receive the same from the previous rank (in place)."""
        from mpi4py import MPI

        started = self.now()
        lo, hi = self.slabs[self.rank]
        right = self.rank + 1 if self.rank + 1 < self.size else MPI.PROC_NULL
        left = self.rank - 1 if self.rank > 0 else MPI.PROC_NULL
        send = np.ascontiguousarray(nodal[self._ghost_nodes(hi)])
        receive = np.empty_like(send)
        self.comm.Sendrecv(send, dest=right, recvbuf=receive, source=left)
        if left != MPI.PROC_NULL:
            nodal[self._ghost_nodes(lo)] = receive
        self.clock("exchange", started)

    def _ghost_nodes(self, boundary: int) -> NDArray:
        """Nodes that the slab starting at element ``boundary`` reads from the slab before it:
        element boundary - 1 and the first element of that element's interval (2 (k + 1))."""
        mesh = self.problem.mesh
        last = max(boundary - 1, 0)
        opening = mesh.interval_first_element[mesh.element_interval[last]]
        return np.concatenate((mesh.element_nodes[last], mesh.element_nodes[opening]))

    def stats(self) -> dict:
        return {"strategy": "distributed", "solves": self.steps, "interface": self.interface,
                "seconds": {k: round(v, 4) for k, v in self.seconds.items()},
                "cpu_seconds": {k: round(v, 4) for k, v in self.cpu_seconds.items()}}  # fmt: skip


def warm_slab_columns(solution: StateTimeSolution) -> None:
    """Compile (or load) the propagator-column sweep on a solved problem's first chunk."""
    problem = solution.problem
    system = DiscreteSystem(problem, problem.aero(1.0), solution.nodal.copy(), threads=1)
    sweep = BlockSweep.for_mesh(problem.mesh, s_rows=system.sliding_rows())
    chunk = next(system.jacobian_chunks(then=sweep.prepare))
    sliding = problem.formulation.sliding_size
    columns = 1 + sweep.m + problem.mesh.node_size + sliding
    sweep.sweep_columns(
        chunk,
        np.zeros((chunk.n, sweep.m)),
        np.zeros((sweep.m, columns)),
        np.zeros((problem.mesh.node_size, columns)),
        np.zeros((len(sweep.s_values), sliding, columns)),
    )


def solve_distributed(scenario, comm, *, threads: int | None = None, info: dict, budget=None, polish: bool = True):
    """The whole-flight Newton with continuation on ``comm``'s ranks; returns the
    :class:`~statetime.fem.solution.StateTimeSolution` (the full nodal solution, on every rank).
    ``polish`` False: the last stage is not polished (a coarser mesh of a sequence)."""
    from mpi4py import MPI

    st = scenario.statetime
    if not BACKENDS[st.linear_solver].ranges:
        slabs_ok = ", ".join(name for name, cls in BACKENDS.items() if cls.ranges)
        raise UsageError(f"statetime.linear_solver: the distributed solve sweeps time slabs ({slabs_ok}), which "
                         f"{st.linear_solver!r} cannot")  # fmt: skip
    problem = problem_for(scenario)
    mesh = problem.mesh
    k = mesh.stride
    interface = slab_interface(st.slab_interface, comm.Get_size())
    # the propagator form gives rank 0 less work per element; the pipeline the same on every rank
    weight = FIRST_SLAB_WEIGHT if interface in ("propagator", "prefix") else 1.0
    slabs = time_slabs(mesh.interval_first_element, mesh.n_elements, comm.Get_size(), weight)
    if min(hi - lo for lo, hi in slabs) < 2:
        raise UsageError("a time slab needs at least 2 elements: use fewer ranks or more elements per interval")
    rank = comm.Get_rank()
    lo, hi = slabs[rank]
    if threads is None and not os.environ.get("STATETIME_THREADS"):  # the ranks share the cores
        threads = max(1, (os.cpu_count() or 1) // comm.Get_size())
    cpu_started = time.process_time()
    first = max(lo - 1, 0) * k

    def closed_form_guess() -> NDArray:  # only this slab's nodes and the ghost element's are used
        nodal = np.zeros((mesh.n_nodes, mesh.node_size))
        nodal[first : hi * k + 1] = problem.formulation.guess_nodes(scenario, problem, slice(first, hi * k + 1), budget)
        nodal[0] = problem.prescribed_node()
        return nodal

    def coarse_solve(coarse, coarse_info):  # the coarser meshes first, each distributed the same way
        return solve_distributed(coarse, comm, threads=threads, info=coarse_info, budget=budget, polish=False)

    nodal, prolonged = sequencing.first_guess(scenario, mesh, info, coarse_solve, closed_form_guess)
    scaling = problem.formulation.scales(problem)
    sweeper = SlabSweep(comm, problem, slabs, threads, scaling[1], interface)

    def reduce(values: NDArray) -> NDArray:  # Newton's norms, every rank's largest, in one collective
        out = np.empty_like(values)
        comm.Allreduce(np.ascontiguousarray(values, dtype=float), out, op=MPI.MAX)
        return out

    def run_stage(u, scale, record, polish, adapt_after):
        slab = DiscreteSystem(problem, problem.aero(scale), nodal, slice(lo, hi), scaling=scaling, threads=threads)

        def residual(x):
            slab.set(x)
            sweeper.exchange(nodal)
            begun = sweeper.now()
            r = slab.residual()
            sweeper.clock("residual", begun)
            return r

        def step(x, r, refactor):
            slab.set(x)
            sweeper.exchange(nodal)
            return sweeper.step(slab, r)

        def spend():
            message = budget.tick(where=f"continuation stage at aero scale {scale:g}, Newton iteration "
                                        f"{record.iterations}") if budget is not None else None  # fmt: skip
            if comm.allreduce(message is not None, op=MPI.LOR):
                raise BudgetError(message or "another rank spent its budget")

        return newton_solve(residual, step, u, row_scale=slab.row_scale, col_scale=slab.col_scale,
                            tol=st.newton_tol, max_iter=st.max_newton, record=record, polish=polish,
                            adapt_after=adapt_after, spend=spend, reduce=reduce)  # fmt: skip

    def restart() -> NDArray:  # the closed form again, in place: run_stage's slabs read ``nodal``
        nodal[:] = closed_form_guess()
        return nodal[lo * k + 1 : hi * k + 1].ravel().copy()

    u, records = sequencing.stages(st, nodal[lo * k + 1 : hi * k + 1].ravel().copy(), run_stage, info, restart,
                                   prolonged=prolonged, polish=polish,
                                   aerodynamic=problem.aero(1.0).enabled)  # fmt: skip
    parts = comm.allgather(u.reshape(-1, mesh.node_size))
    full = np.vstack([problem.prescribed_node()[None, :], *parts])
    ranks = comm.gather({"slab": [int(lo), int(hi)], "seconds": sweeper.stats()["seconds"],
                         "cpu_seconds": sweeper.stats()["cpu_seconds"],
                         "peak_rss_mb": peak_rss_mb(), "cpu_s": time.process_time() - cpu_started,
                         "propagator_norm_max": max(sweeper.propagator_norms, default=0.0)}, root=0)  # fmt: skip
    facts = {"ranks": comm.Get_size(), "interface": interface, "per_rank": ranks}
    if interface == "prefix":
        facts.update(interface_rounds=sweeper.prefix_rounds, prefix_growth=sweeper.prefix_growth,
                     prefix_amplification=sweeper.prefix_amplification,
                     interface_at_end=sweeper.interface)  # fmt: skip
    info["distributed"] = comm.bcast(facts, root=0)
    if sweeper.warnings:
        info.setdefault("warnings", []).extend(dict.fromkeys(sweeper.warnings))
    return StateTimeSolution(problem=problem, nodal=full, stages=records, linear_stats=sweeper.stats())
