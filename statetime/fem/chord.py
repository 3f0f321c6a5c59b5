"""A march window's chord steps in compiled code: the residual, the sweep on the kept Jacobian and Newton's
tests, one call per run of chord steps instead of a Python round trip per step.

A march window (:mod:`statetime.fem.march`) takes most of its Newton steps on a Jacobian kept from earlier
windows: each is a block sweep on the kept factorisation and a residual, a few microseconds of arithmetic per
element, and on a window of 27-90 elements the Python around them (the assembly's batching, the kernels'
argument packing, the sweep's chunks, Newton's bookkeeping) added a tenth to a fifth of the march's time
(docs/performance.md, "The chord steps compiled"). :func:`chord_steps` runs those
steps and the tests that decide the next one (convergence, the polish, the kept factorisation's contraction,
divergence) in one compiled loop, and returns to Python for what needs it: a fresh Jacobian (its assembly and
factorisation, and the backtracking of its step), the round-off floor when the residual stagnates, and the
budget (Python spends the run's steps one by one after it, and raises at the same step).

The loop is generic over the model: the element residual is the formulation's compiled kernel
(:meth:`statetime.fem.formulation.Formulation.element_kernel`, a numba function and its arguments), the rows
are summed from it as :func:`statetime.fem.assembly.residual_rows` sums them, and the natural and impulse
terms, which do not depend on the window's unknowns, are the formulation's own, once per window. The sums are
the same, term for term, as the Python path's (:func:`statetime.fem.newton.newton_solve` with the window's
:class:`statetime.fem.system.DiscreteSystem`), so the march takes the same steps to the last bit.
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np
from numba.typed import List
from numpy.typing import NDArray

from statetime.errors import SolverError
from statetime.fem.blocks import sweep_recurrence
from statetime.fem.newton import scaled_max

# What the compiled residual takes besides the formulation's element kernel ``function(args, ye, re)``, packed
# (numba passes a tuple as one typed argument): the kernel's ``args``; the shared nodal array (N + 1, n_s); the
# nodes (n, s + 1) of the elements whose tests reach the window's rows (the window's, and the one before
# it where rows are shared: ``skip`` = 1, else 0) and the window's first unknown node; the stride s;
# ``natural`` (n_w s n_s,) the natural and impulse terms to subtract; the kernel's buffers ye and re.
WindowRows = namedtuple("WindowRows", "args nodal element_nodes skip first_node stride natural ye re")
# The kept Jacobian's sweep besides its prepared chunks (a typed list of their blocks): each chunk's first
# group in the range it was built on, that range's first element, the sweep's ``first`` and ``interval``
# (n_e,), S_j's rows, and the recurrence state (:class:`statetime.fem.blocks.BlockSweep`).
# The kernel and the chunks are arguments of their own: numba's dispatch types a tuple that holds either
# in Python, element by element: 324 us a call against 64 us (a dG(4) window of 27 elements).
KeptSweep = namedtuple("KeptSweep", "starts lo first interval s_own s_last state last_node s_values")

# the outcome of a run of chord steps (:func:`chord_steps`)
CONTINUE, DIVERGED = 0, 1


@numba.njit(nogil=True, inline="always")
def window_residual(function, rows, u, out):  # pragma: no cover - compiled
    """The window's residual ``out`` (n_w s n_s,) at its unknowns ``u`` (n_w s n_s,), which are written into
    the shared nodal array first (as :meth:`statetime.fem.system.DiscreteSystem.residual` does): the element
    kernel over the elements whose tests reach the window's rows, summed into the rows in the order of
    :func:`statetime.fem.assembly.residual_rows` (each row its element's own test first, then the test of
    the element before), less the natural and impulse terms."""
    args, nodal, element_nodes, skip, first_node, stride, natural, ye, re = rows
    n_s = nodal.shape[1]
    for i in range(u.shape[0] // n_s):
        for f in range(n_s):
            nodal[first_node + i, f] = u[i * n_s + f]
    n, slots = element_nodes.shape
    for e in range(n):
        for b in range(slots):
            node = element_nodes[e, b]
            for f in range(n_s):
                ye[e, b, f] = nodal[node, f]
    function(args, ye, re)
    for e in range(skip, n):
        for s in range(stride):
            row = ((e - skip) * stride + s) * n_s
            for f in range(n_s):
                out[row + f] = 0.0 + re[e, s, f]  # 0.0 + : the Python path's rows start from zeros
    for e in range(max(skip, 1), n):
        row = (e - skip) * stride * n_s
        for f in range(n_s):
            out[row + f] += re[e - 1, stride, f]
    for i in range(out.shape[0]):
        out[i] -= natural[i]


@numba.njit(cache=True, nogil=True)
def kept_sweep(chunks, kept, rhs, out):  # pragma: no cover - compiled
    """x = J^-1 rhs on the kept Jacobian (:meth:`statetime.fem.linear.BlockSweepSolver.resweep`): the
    recurrence restarted, then every chunk swept in time order; ``rhs`` and ``out`` (n m,)."""
    starts, lo, first, interval, s_own, s_last, state, last_node, s_values = kept
    m = state.shape[0]
    state[:] = 0.0
    last_node[:] = 0.0
    s_values[:] = 0.0
    groups = rhs.reshape(-1, m)
    solution = out.reshape(-1, m)
    for c in range(len(chunks)):
        blocks = chunks[c]
        start = starts[c]
        n = blocks[0].shape[0]
        g = lo + start
        coupling = (first[g : g + n], s_own, s_last, interval[g : g + n])
        rhs_chunk = np.ascontiguousarray(groups[start : start + n])
        solution[start : start + n] = sweep_recurrence(blocks, coupling, rhs_chunk, (state, last_node, s_values))


@numba.njit(nogil=True, inline="always")
def chord_steps(function, rows, chunks, kept, scales, start, history, tests):  # pragma: no cover - compiled
    """Chord steps of :func:`statetime.fem.newton.newton_solve` (``reuse`` and ``polish`` as the march calls it,
    no continuation, one process) on the kept Jacobian (``chunks``, ``kept``: :func:`pack_kept`) with the
    window's residual (``function``, ``rows``: :func:`window_residual`) and Newton's row and column
    ``scales``, from the solve's state ``start`` = (u, r, res, refactor, polish_steps, iterations), the next
    step known to be a chord step.

    Stops before a step that Python takes or decides (a fresh Jacobian, a test of the round-off floor),
    when Newton's tests end the solve, or when it diverges.
    ``history`` = (residuals, n_residuals, steps, n_steps): the record's scaled norms so far, appended to in
    place. ``tests``: (tol, max_iter, polish, floor given, REFACTOR_RATIO, DIVERGED_RATIO, STALL_RATIO,
    CHORD_POLISH_STEPS, CHORD_POLISH_SKIP, POLISH_SKIP). Returns (u, r, res, refactor, polish_steps,
    iterations, n_residuals, n_steps, polished, residual evaluations, sweeps, CONTINUE or DIVERGED); the
    shared nodal array holds the last point evaluated, as on the Python path.

    Inlined into each formulation's own compiled function (as :func:`window_residual`), which names its
    kernel: a kernel passed in from Python would make numba compile the loop again in every process.
    """
    u, r, res, refactor, polish_steps, iterations = start
    residuals, n_residuals, steps, n_steps = history
    row_scale, col_scale = scales
    tol, max_iter, polish, watch_floor, refactor_ratio, diverged_ratio, stall_ratio = tests[:7]
    polish_most, polish_skip, full_skip = tests[7:]
    evaluations, sweeps, polished = 0, 0, False
    du = np.empty_like(u)
    r_new = np.empty_like(r)
    while True:
        polishing = res <= tol
        kept_sweep(chunks, kept, r, du)
        sweeps += 1
        for i in range(du.shape[0]):
            du[i] = -du[i]
        iterations += 1
        trial = u + du
        window_residual(function, rows, trial, r_new)
        evaluations += 1
        res_new, full_step = scaled_max(r_new, row_scale), scaled_max(du, col_scale)
        if not (polishing or (np.isfinite(res_new) and res_new < res)):
            refactor = True  # the kept factorisation no longer fits: Python rebuilds it
            steps[n_steps] = 0.0
            residuals[n_residuals] = res
            n_steps += 1
            n_residuals += 1
        elif polishing:
            polished = True
            polish_steps += 1
            steps[n_steps] = full_step
            n_steps += 1
            if np.isfinite(res_new) and res_new <= tol:
                u, res = trial, res_new
                r, r_new = r_new, r  # the accepted residual; the old buffer takes the next trial's
            residuals[n_residuals] = res
            n_residuals += 1
        else:
            refactor = not res_new <= refactor_ratio * res
            steps[n_steps] = full_step
            n_steps += 1
            u, res = trial, res_new
            r, r_new = r_new, r
            residuals[n_residuals] = res
            n_residuals += 1
            if not (np.isfinite(res) and res <= diverged_ratio * residuals[0]):
                return (u, r, res, refactor, polish_steps, iterations, n_residuals, n_steps, polished, evaluations,
                        sweeps, DIVERGED)  # fmt: skip
        # newton_solve's test of whether to go on, without what only Python decides
        if res > tol:
            if watch_floor and n_residuals >= 3 and not residuals[n_residuals - 1] < stall_ratio * residuals[
                    n_residuals - 3]:  # fmt: skip
                break  # stagnating: Python asks for the round-off floor
            go_on = iterations < max_iter
        else:
            go_on = polish_wanted(polish, polish_steps, steps, n_steps, polish_most, polish_skip, full_skip)
        if not go_on or refactor or n_steps >= steps.shape[0]:
            break
    return (u, r, res, refactor, polish_steps, iterations, n_residuals, n_steps, polished, evaluations, sweeps,
            CONTINUE)  # fmt: skip


@numba.njit(nogil=True, inline="always")
def polish_wanted(polish, polish_steps, steps, n_steps, polish_most, polish_skip, full_skip):  # pragma: no cover
    """:func:`statetime.fem.newton.newton_solve`'s test, below the tolerance, of one more polishing step on the
    kept factorisation, from the record's scaled ``steps`` (their first ``n_steps``)."""
    last = steps[n_steps - 1] if n_steps else np.inf
    go_on = polish and polish_steps < polish_most and last > full_skip
    if polish_steps and n_steps >= 2:
        rate = last / steps[n_steps - 2] if steps[n_steps - 2] > 0 else 0.0
        if rate < 1.0 and rate * last <= polish_skip:
            go_on = False
    return go_on


@numba.njit(nogil=True, inline="always")
def window_run(function, window_args, natural, guess, end, data, mesh, nodal, chunks, kept, carry, tests,
               run):  # fmt: skip  # pragma: no cover - compiled
    """Consecutive march windows (:func:`statetime.fem.march.march`) on the kept Jacobian, each from its guess
    to its converged unknowns and its end state, in one compiled loop: the windows that Python's march would
    solve on the kept Jacobian with chord steps alone, step for step the same.

    The formulation's compiled hooks, each a numba function (:data:`statetime.fem.formulation.WindowKernel`):
    ``function(args, ye, re)`` its element kernel; ``window_args(data, first, hi)`` the kernel's arguments
    for elements first .. hi - 1; ``natural(data, nodal, lo, hi, first, out)`` the natural and impulse terms
    of window lo .. hi - 1's rows, the values to subtract (n_w s n_s,); ``guess(data, state, tau, out)`` the
    window's guess (n_w s, n_s) from the march state at its start; ``end(data, nodal, lo, hi, pulse, state)``
    the next window's start state, in place, after pulse ``pulse`` (-1: none). ``data``: their arguments.

    ``mesh`` = (window starts (n_windows + 1,), node times (N + 1,), element nodes (n_e, s + 1), stride s,
    rows shared with the element before (1 or 0), whether each window may run here (n_windows,), Newton's row
    and column scales (n_s N,) each). ``chunks``, ``kept``: the kept Jacobian (:func:`pack_kept`), built on a
    window of the node times ``carry``'s. ``carry`` = (state, deviation, tau): the march state at the first
    window's start, the last window's deviation from its guess (n_w s n_s,), its node times after its start
    (n_w s,), updated in place. ``tests``: :func:`chord_steps`' followed by the first window, the most windows
    to run, the Jacobian's cost, the node times' match, and the kept Jacobian's cycle (windows, iterations).
    ``run`` = (iterations, final scaled residuals) (at most the most windows,), written per window run.

    A window runs here when it has the last one's node times and the formulation's leave, and its chord steps
    converge without asking for a fresh Jacobian, a test of the round-off floor or more steps than
    ``max_iter``: anything else (and a diverged window) leaves it to Python, which solves it again from the
    same guess and takes the same steps up to that point. The run ends after the window whose cost ages the
    kept Jacobian (:func:`statetime.fem.march.renew`). Returns (windows run, the cycle's windows and
    iterations, whether the last window aged the Jacobian, residual evaluations, sweeps).
    """
    starts, node_times, element_nodes, stride, shared, covered, row_scale, col_scale = mesh
    state, deviation, tau_before = carry
    j, most, jacobian_cost, tau_match, cycle_windows, cycle_total = tests[10:]
    tol, max_iter, polish_most = tests[0], tests[1], tests[7]
    n_s = nodal.shape[1]
    size = tau_before.shape[0]  # unknown nodes per window
    n_u = size * n_s
    n_windows = starts.shape[0] - 1
    tau, closed = np.empty(size), np.empty((size, n_s))
    closed_flat = closed.reshape(n_u)
    natural_rows, r = np.empty(n_u), np.empty(n_u)
    residuals, steps = np.empty(max_iter + polish_most + 3), np.empty(max_iter + polish_most + 3)
    iterations_run, final_run = run
    done, aged, evaluations, sweeps = 0, False, 0, 0
    while done < most and j < n_windows and covered[j]:
        lo, hi = starts[j], starts[j + 1]
        if (hi - lo) * stride != size:
            break
        base = node_times[lo * stride]
        for i in range(size):
            tau[i] = node_times[lo * stride + 1 + i] - base
        if not node_times_match(tau, tau_before, tau_match):
            break
        first = max(lo - shared, 0)
        guess(data, state, tau, closed)
        u = closed_flat + deviation  # march.predictor
        natural(data, nodal, lo, hi, first, natural_rows)
        slots = element_nodes.shape[1]
        rows = (window_args(data, first, hi), nodal, element_nodes[first:hi], lo - first, lo * stride + 1, stride,
                natural_rows, np.empty((hi - first, slots, n_s)), np.empty((hi - first, slots, n_s)))  # fmt: skip
        window_residual(function, rows, u, r)
        evaluations += 1
        scales = (row_scale[lo * stride * n_s : hi * stride * n_s], col_scale[lo * stride * n_s : hi * stride * n_s])
        residuals[0] = scaled_max(r, scales[0])
        (u_end, _, res, refactor, polish_steps, iterations, _, n_steps, _, window_evaluations, window_sweeps,
         outcome) = chord_steps(function, rows, chunks, kept, scales, (u, r, residuals[0], False, 0, 0),
                                (residuals, 1, steps, 0), tests[:10])  # fmt: skip
        evaluations += window_evaluations
        sweeps += window_sweeps
        if outcome != CONTINUE or not res <= tol:
            break  # diverged, or above tol: a fresh Jacobian, the floor's test or the iteration limit
        if polish_wanted(tests[2], polish_steps, steps, n_steps, polish_most, tests[8], tests[9]):
            break  # the polish goes on with a fresh Jacobian
        for i in range(size):
            for f in range(n_s):
                nodal[lo * stride + 1 + i, f] = u_end[i * n_s + f]  # the window's solution (DiscreteSystem.set)
        for i in range(n_u):
            deviation[i] = u_end[i] - closed_flat[i]
        tau_before[:] = tau
        iterations_run[done], final_run[done] = iterations, res
        cycle_windows, cycle_total = cycle_windows + 1, cycle_total + iterations
        aged = renews(iterations, cycle_windows, cycle_total, jacobian_cost)
        end(data, nodal, lo, hi, j if j < n_windows - 1 else -1, state)
        done, j = done + 1, j + 1
        if aged:
            break
    return done, cycle_windows, cycle_total, aged, evaluations, sweeps


@numba.njit(cache=True, nogil=True)
def renews(iterations, windows, total, cost):  # pragma: no cover - compiled
    """The march's renewal rule (:func:`statetime.fem.march.renew`): the last window's ``iterations`` on the
    kept Jacobian cost more than the average of the ``windows`` windows since it was built (``total``
    iterations, and the Jacobian's ``cost`` in iterations)."""
    return iterations > (cost + total) / windows


@numba.njit(cache=True, nogil=True)
def node_times_match(tau, tau_before, match):  # pragma: no cover - compiled
    """Whether two windows' node times (n,) each, s after each window's start and increasing, agree to
    ``match`` relative to the last (the largest) (:func:`statetime.fem.march.same_node_times`)."""
    apart = 0.0
    for i in range(tau.shape[0]):
        apart = max(apart, abs(tau_before[i] - tau[i]))
    return apart <= match * tau[tau.shape[0] - 1]


class CompiledWindow:
    """A march window's residual and chord steps in compiled code, for a
    :class:`statetime.fem.system.DiscreteSystem` ``window`` whose formulation gives a compiled element
    kernel (:meth:`statetime.fem.formulation.Formulation.element_kernel`); :meth:`of` returns None where it
    gives none (the window's steps are then the Python path's).

    A formulation's kernel comes with its two specialisations of this module's loops, each a cached numba
    function that names the kernel (``element_residual`` below is the formulation's)::

        @numba.njit(cache=True, nogil=True)
        def window_residual(rows, u, out):
            chord.window_residual(element_residual, rows, u, out)

        @numba.njit(cache=True, nogil=True)
        def chord_steps(rows, chunks, kept, scales, start, history, tests):
            return chord.chord_steps(element_residual, rows, chunks, kept, scales, start, history, tests)
    """

    def __init__(self, window, kernel) -> None:
        problem, mesh = window.problem, window.problem.mesh
        lo, hi, k, n_s = window.lo, window.hi, mesh.stride, mesh.node_size
        first = reaching(mesh, window.elements).start
        # the natural and impulse terms of the window's rows, from the formulation itself (their values, to
        # subtract): they do not depend on its unknowns where it gives a kernel
        terms = np.zeros(((hi - first) * k + 1, n_s))
        problem.formulation.natural_terms(problem, window.nodal, terms, window.elements)
        offset = (lo - first) * k
        natural = -terms[offset : offset + (hi - lo) * k].ravel()
        buffers = (np.empty((hi - first, mesh.element_nodes.shape[1], n_s)) for _ in range(2))
        self.kernel = kernel
        self.rows = WindowRows(kernel.args, window.nodal, np.ascontiguousarray(mesh.element_nodes[first:hi]),
                               lo - first, lo * k + 1, k, natural, *buffers)  # fmt: skip

    @classmethod
    def of(cls, window) -> CompiledWindow | None:
        kernel = window.problem.formulation.element_kernel(window.problem, window.model, window.elements)
        return None if kernel is None else cls(window, kernel)

    def residual(self, u: NDArray) -> NDArray:
        """The window's residual at ``u`` (:meth:`DiscreteSystem.residual`, the same sums)."""
        out = np.empty(u.shape[0])
        self.kernel.residual(self.rows, np.ascontiguousarray(u, dtype=float), out)
        return out

    def chord(self, linear, row_scale: NDArray, col_scale: NDArray):
        """:func:`statetime.fem.newton.newton_solve`'s ``chord`` for this window: :func:`chord_steps` on the
        Jacobian that ``linear`` (:class:`statetime.fem.linear.BlockSweepSolver` with ``keep``) keeps when it
        is called, with Newton's row and column scales of the window."""
        run_steps, rows, scales = self.kernel.chord, self.rows, (row_scale, col_scale)

        def steps(start, history, tests):
            try:
                run = run_steps(rows, *linear.kept_sweep(), scales, start, history, tests)
            except ZeroDivisionError:
                raise SolverError("block sweep: a diagonal block of the Jacobian is singular; try linear_solver = "
                                  "'direct'") from None  # fmt: skip
            linear.solves += run[10]
            return run

        return steps


def reaching(mesh, elements: slice) -> slice:
    """The elements whose tests reach the rows of ``elements`` (lo .. hi - 1): from lo - 1 where element lo - 1's
    last test row is the range's first (cG's shared rows), as :func:`statetime.fem.assembly.residual_rows`
    runs them."""
    return slice(max(elements.start - 1, 0) if mesh.shared_rows else elements.start, elements.stop)


def pack_kept(sweep, chunks, elements: slice) -> tuple[List, KeptSweep]:
    """A kept Jacobian (:attr:`statetime.fem.linear.BlockSweepSolver.kept`: its sweep, prepared chunks and
    range) packed for :func:`kept_sweep`: the range it was built on (an earlier window of the same node
    times, for a march) with its own coupling rows, as
    :meth:`statetime.fem.linear.BlockSweepSolver.resweep` sweeps it."""
    packed = chunk_list(chunks[0].blocks)
    for chunk in chunks[1:]:
        append_chunk(packed, chunk.blocks)
    starts = np.array([chunk.lo - elements.start for chunk in chunks], dtype=np.int64)
    return packed, KeptSweep(starts, elements.start, sweep.first, sweep.interval, sweep.s_own, sweep.s_last,
                     sweep.state, sweep.last_node, sweep.s_values)  # fmt: skip


# The typed list of a kept Jacobian's chunks is built in compiled code: a typed list's methods called from
# Python are compiled in every process, not cached (0.7 s on a first march, numba's typedlist.append), and a
# list built from its items types the first in Python (1 ms a Jacobian)


@numba.njit(cache=True, nogil=True)
def chunk_list(blocks):  # pragma: no cover - compiled
    """A typed list of one chunk's ``blocks``."""
    chunks = List()
    chunks.append(blocks)
    return chunks


@numba.njit(cache=True, nogil=True)
def append_chunk(chunks, blocks):  # pragma: no cover - compiled
    """``blocks`` appended to a typed list of chunks."""
    chunks.append(blocks)
