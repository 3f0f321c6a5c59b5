"""Parareal over time slabs: the parallel-in-time method a user would otherwise pick.

The flight is cut into P slabs of whole pulse intervals (balanced by interval count); the
slab-boundary states U_p are iterated (Lions, Maday, Turinici 2001)

    U_0 = y0,    U_{p+1}^{k+1} = G(U_p^{k+1}) + F(U_p^k) - G(U_p^k),

where F, the fine propagator, is the SciPy reference over the slab (DOP853 at the scenario's
``scipy_rtol``, the pulse jumps between its intervals), and G, the coarse propagator, is
the same despun equations by DOP853 at COARSE_RTOL. Why that coarse one: the transverse
rates of a spinning craft precess at ~1.5 x the spin rate (1,600 rad/s for the Type 200), so
any integrator that steps over that oscillation is wrong, not coarse; an adaptive
high-order method at a loose tolerance resolves it with the fewest steps (measured: the
type200-3s flight at rtol 1e-6 costs a third of rtol 1e-11). The iteration stops when no
slab-boundary state changes by more than the fine tolerance (relative, with the reference's
atol): K, the iteration count, is recorded. After K iterations slabs 1 .. K are exact, so
K <= P; the speedup over the fine integrator is at most P / K.

The F evaluations of one iteration are independent: under ``mpiexec -n P`` rank p computes
slab p (the same slabs), and rank 0 runs the coarse correction; serially (the suite), the
slabs run one after another (``slabs`` option, default DEFAULT_SLABS) and the result is the
same. Why not a library: pySDC's Parareal controller and pyMGRIT both step a fixed time grid
with one ODE right-hand side; the pulses here are state jumps at given times, which would
have to be hidden in the right-hand side or in the grid, and neither can hand a step to an
adaptive SciPy integrator at the reference tolerance without wrapping it as their own
sweeper/propagator class, which is longer than this iteration.
"""

from __future__ import annotations

import numpy as np

from statetime.errors import ConvergenceError, UsageError
from statetime.reference.marching import (
    ATOL_PER_RTOL,
    IntervalIntegrator,
    ScipyStepper,
    states_from_rows,
)
from statetime.reference.scipy_ref import ScipySolver
from statetime.running.parallel import world
from statetime.solvers import Run, Solver, States

COARSE_RTOL = 1e-6
DEFAULT_SLABS = 8  # serial runs: the slab count a user would run on 8 ranks
MAX_ITERATIONS = 50


def interval_slabs(intervals: int, slabs: int) -> list[tuple[int, int]]:
    """Contiguous interval ranges (first, stop), as even as the count allows."""
    slabs = max(1, min(slabs, intervals))
    cuts = np.round(np.linspace(0, intervals, slabs + 1)).astype(int)
    return [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]


class PararealSolver(Solver):
    """Parareal with the SciPy reference as the fine propagator (see the module docstring)."""

    name = "parareal"
    models = None  # its propagators are SciPy's, on the scenario's model
    label = "Parareal"
    style = {"color": "C2", "lw": 1.0, "ls": "-."}
    role = "reference"
    distributed = True
    options = {"slabs": None, "coarse_rtol": None}
    run_options = {
        "slabs": ("int", DEFAULT_SLABS, "-", "time slabs of a serial run (under mpiexec: one per rank)"),
        "coarse_rtol": ("float", COARSE_RTOL, "-", "relative tolerance of the coarse DOP853 propagator"),
    }

    def warm_up(self) -> None:
        ScipySolver().warm_up()  # the same compiled right-hand side, fine and coarse

    def settings(self, run: Run) -> dict:
        ref = run.scenario.reference
        return {"fine": f"{ref.scipy_method} rtol {ref.scipy_rtol:g}", "coarse": "DOP853",
                "coarse_rtol": run.options.get("coarse_rtol", COARSE_RTOL)}  # fmt: skip

    def _solve(self, run: Run, info: dict) -> States:
        y, expansions = parareal(run, info)
        return states_from_rows(run.scenario, y, expansions)


def _changed(new: list, old: list, rtol: float) -> float:
    """Largest change of a slab-boundary state, in units of its tolerance rtol |y| + atol."""
    worst = 0.0
    for a, b in zip(new, old, strict=True):
        scale = rtol * np.maximum(np.abs(a), np.abs(b)) + rtol * ATOL_PER_RTOL
        worst = max(worst, float(np.max(np.abs(a - b) / scale)))
    return worst


def parareal(run: Run, info: dict) -> tuple[np.ndarray, np.ndarray]:
    scenario = run.scenario
    ref = scenario.reference
    comm = world()
    rank, size = (comm.Get_rank(), comm.Get_size()) if comm is not None else (0, 1)
    intervals = scenario.pulses.count + 1
    slabs = interval_slabs(intervals, size if comm is not None else run.options.get("slabs", DEFAULT_SLABS))
    if comm is not None and len(slabs) < size:
        raise UsageError(
            f"{size} ranks for {intervals} pulse intervals: a time slab is whole intervals, so use at "
            f"most as many ranks as intervals"
        )  # the state-time solver's answer to the same input
    coarse_rtol = run.options.get("coarse_rtol", COARSE_RTOL)
    fine = IntervalIntegrator(scenario, ScipyStepper(ref.scipy_method), ref.scipy_rtol, run.budget)
    coarse = IntervalIntegrator(scenario, ScipyStepper("DOP853"), coarse_rtol, run.budget)
    n = len(slabs)
    mine = [p for p in range(n) if comm is None or p == rank]
    # iteration 0: the coarse propagator alone
    u = [fine.body.initial_state()]
    g_old = []
    for first, stop in slabs:
        g_old.append(coarse.run(u[-1], first, stop))
        u.append(g_old[-1])
    history = []
    for k in range(1, MAX_ITERATIONS + 1):
        f = {p: fine.run(u[p], *slabs[p]) for p in mine if p >= k - 1}  # slabs before k - 1 are exact already
        if comm is not None:
            f = {p: y for part in comm.allgather(f) for p, y in part.items()}
        new = [u[0]]
        g_new = list(g_old)
        for p, (first, stop) in enumerate(slabs):
            if p < k - 1:
                new.append(u[p + 1])
                continue
            g_new[p] = coarse.run(new[p], first, stop)
            new.append(g_new[p] + f[p] - g_old[p])
        change = _changed(new[1:], u[1:], ref.scipy_rtol)
        history.append(change)
        u, g_old = new, g_new
        if change <= 1.0 or k >= n:
            break
    else:
        raise ConvergenceError(f"Parareal did not converge in {MAX_ITERATIONS} iterations")
    # the result: the fine propagator from the converged slab states, sampled
    out = np.zeros((len(run.t), fine.body.state.size))
    expansions = np.zeros((intervals, max(fine.body.record_size, 1)))
    sampler = IntervalIntegrator(scenario, ScipyStepper(ref.scipy_method), ref.scipy_rtol, run.budget, run.t, run.side)
    for p in mine:
        sampler.run(u[p], *slabs[p], out, expansions)
    if comm is not None:  # each row and interval was filled by exactly one rank
        out = comm.allreduce(out)
        expansions = comm.allreduce(expansions)
    evaluations = fine.nfev + coarse.nfev + sampler.nfev
    if comm is not None:
        evaluations = comm.allreduce(evaluations)
    info["counts"] = {"nfev": evaluations}
    info.update(parareal_iterations=len(history), parareal_changes=history, slabs=n, function_evaluations=evaluations,
                fine_evaluations=fine.nfev, coarse_evaluations=coarse.nfev)  # fmt: skip
    return out, expansions
