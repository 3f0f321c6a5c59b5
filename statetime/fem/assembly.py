"""Global residual and Jacobian of the state-time system.

The element kernels (:mod:`statetime.fem.rigid_body.element`) run over batches of elements, in
threads; their residuals are summed into the nodal rows here and their Jacobians are handed
to a *sink* that owns the storage (:class:`statetime.fem.band.BandSink` for the banded
solvers), so that neither the kernels nor Newton know how the Jacobian is stored. The
natural (initial-velocity) and impulse terms are added last.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from statetime.errors import UsageError
from statetime.fem.band import BandSink, Jacobian

# elements per batch of element Jacobians: bounds temporary memory, and a batch's blocks
# (16 KB per element at k = 2) stay in the core's cache between the kernel and the
# factorisation (type200-3s, one thread: 64: 3.5-4.0 s, 128: 2.9, 256: 2.6, 1024: 2.7-2.9)
CHUNK_ELEMENTS = 256
# a serial residual over at most this many elements is one kernel call (a march window of one pulse
# interval, 360 elements at the paper's size): its per-call costs are then paid once per window
SERIAL_BATCH_ELEMENTS = 4 * CHUNK_ELEMENTS


def resolve_threads(threads: int | None) -> int:
    """Worker threads for assembly: the argument, else $STATETIME_THREADS, else every core."""
    if threads is None:
        text = os.environ.get("STATETIME_THREADS", "").strip()
        try:
            threads = int(text or 0)
        except ValueError:
            raise UsageError(f"STATETIME_THREADS: must be an integer >= 0 (0: every core), got {text!r}") from None
        if threads < 0:
            raise UsageError(f"STATETIME_THREADS: must be an integer >= 0 (0: every core), got {threads}")
    elif threads < 0:
        raise UsageError(f"threads: must be >= 0 (0: every core), got {threads}")
    return threads if threads > 0 else (os.cpu_count() or 1)


def nodal_values(problem, u: NDArray) -> NDArray:
    """Unknown vector (n_s N,) -> nodal array (N + 1, n_s) with node 0 prescribed."""
    return np.vstack((problem.prescribed_node()[None, :], u.reshape(-1, problem.mesh.node_size)))


def interval_expansions(problem, model, nodal: NDArray) -> NDArray | None:
    """Each interval's sliding expansion values (P + 1, POINT_SIZE), or None when the model does not slide."""
    if not model.sliding_active:
        return None
    return problem.formulation.expansion_points(problem, model, nodal)[2]


def element_batches(n_elements: int, start: int = 0) -> list[slice]:
    """Consecutive element batches of at most CHUNK_ELEMENTS, from ``start``."""
    return [slice(s, min(s + CHUNK_ELEMENTS, n_elements)) for s in range(start, n_elements, CHUNK_ELEMENTS)]


def evaluate(problem, u: NDArray, scale: float, *, jacobian: bool = True, workspace: dict | None = None,
             threads: int | None = None) -> tuple[NDArray, Jacobian | None]:  # fmt: skip
    """Residual vector (15 N,) and, optionally, the exact assembled Jacobian of the whole
    flight at unknowns ``u``.

    ``scale`` multiplies every aerodynamic coefficient (the continuation parameter).
    ``workspace``: see :class:`BandSink`. ``threads``: element batches assembled in
    parallel (None: $STATETIME_THREADS, else every core).
    """
    return evaluate_model(problem, problem.aero(scale), nodal_values(problem, u), jacobian=jacobian,
                          workspace=workspace, threads=threads)  # fmt: skip


def evaluate_model(problem, model, nodal: NDArray, *, jacobian: bool = True, workspace: dict | None = None,
                   threads: int | None = None) -> tuple[NDArray, Jacobian | None]:  # fmt: skip
    """:func:`evaluate` with the model (at its scale) and the nodal array (N + 1, 15) given."""
    mesh = problem.mesh
    sink = BandSink(mesh.order, mesh.n_elements, mesh.n_unknowns, mesh.node_size, workspace) if jacobian else None
    _, rows, ext_blocks = _element_rows(problem, model, nodal, slice(0, mesh.n_elements), sink, threads)
    problem.formulation.natural_terms(problem, nodal, rows, slice(0, mesh.n_elements))
    if sink is not None:
        problem.formulation.impulse_jacobian(problem, sink)
    r = rows[:-1].ravel()
    if sink is None:
        return r, None
    low_rank = _low_rank(problem, model, nodal, ext_blocks, mesh.n_unknowns) if ext_blocks else None
    return r, sink.jacobian(low_rank)


def residual_rows(problem, model, nodal: NDArray, elements: slice, *,
                  threads: int | None = None) -> tuple[int, NDArray]:  # fmt: skip
    """The residual rows that the elements lo - 1 .. hi - 1 of ``elements`` touch, with the
    natural and impulse terms of the nodes lo k .. hi k - 1: (first = max(lo - 1, 0), rows
    of the nodes first k .. hi k, shape ((hi - first) k + 1, n_s)); first = lo where no row is
    shared between elements (dG: element lo - 1 adds nothing to the range)."""
    first, rows, _ = _element_rows(problem, model, nodal, elements, None, threads)
    problem.formulation.natural_terms(problem, nodal, rows, elements)
    return first, rows


def element_residuals(problem, model, nodal: NDArray, elements: slice) -> NDArray:
    """The element residuals re (n, s+1, n_s) of ``elements``, in one batch."""
    points = interval_expansions(problem, model, nodal)
    return problem.formulation.element_terms(problem, model, nodal, points, elements, jacobian=False)[0]


def _element_rows(problem, model, nodal, elements: slice, sink, threads):
    """Run the element kernels over the elements max(lo - 1, 0) .. hi - 1 in batches (in
    threads: time elements are independent and the kernels release the GIL), sum their
    residuals into the rows of the nodes they touch, hand their Jacobians to ``sink``.
    Returns (first element, rows ((hi - first) k + 1, 15), the sliding expansion columns)."""
    mesh = problem.mesh
    k, n_e = mesh.stride, mesh.n_elements
    # element lo - 1 adds its last test row to the range's first row where that row is shared (cG)
    first = max(elements.start - 1, 0) if mesh.shared_rows else elements.start
    interval_points = interval_expansions(problem, model, nodal)
    terms = problem.formulation.element_terms

    def batch(sl: slice):
        re, je, je_ext = terms(problem, model, nodal, interval_points, sl, jacobian=sink is not None)
        if sink is not None:
            if sl.stop == n_e:
                je[-1, k] = 0.0  # the test function of the last node N does not exist
            sink.add_elements(np.arange(sl.start, sl.stop), je)
        return sl, re, je_ext

    batches = element_batches(elements.stop, first)
    workers = min(resolve_threads(threads), len(batches))
    if workers == 1 and elements.stop - first <= SERIAL_BATCH_ELEMENTS:
        batches = [slice(first, elements.stop)]  # a march window: one kernel call
    if workers > 1:
        with ThreadPoolExecutor(workers) as pool:
            results = list(pool.map(batch, batches))
    else:
        results = [batch(sl) for sl in batches]
    rows = np.zeros(((elements.stop - first) * k + 1, mesh.node_size))
    ext_blocks = []
    for sl, re, je_ext in results:  # serial pass: rows shared by neighbouring elements
        a, b = k * (sl.start - first), k * (sl.stop - first)
        rows[a:b] += re[:, :k].reshape(-1, mesh.node_size)
        rows[a + k : b + 1 : k] += re[:, k]
        if je_ext is not None:
            ext_blocks.append((np.arange(sl.start, sl.stop), je_ext))
    if sink is not None:
        sink.finish_elements()
    return first, rows, ext_blocks


def element_jacobians(problem, model, nodal, *, elements: slice | None = None, chunk: int = CHUNK_ELEMENTS,
                      threads: int | None = None, then=None):  # fmt: skip
    """Element Jacobians in time order, chunk by chunk: yields (first element, je
    (n, k+1, 15, k+1, 15), je_ext (n, k+1, 15, 2) or None), or ``then(first, je, je_ext)``
    computed in the worker thread. Workers run ahead of the consumer by at most one chunk
    each, so memory is bounded whatever the mesh size and the consumer's work overlaps
    theirs. ``elements`` (default all) is the range to assemble, in chunks of ``chunk``.
    The rows of the missing test N (last element, slot k) are zero."""
    mesh = problem.mesh
    k, n_e = mesh.stride, mesh.n_elements
    interval_points = interval_expansions(problem, model, nodal)
    terms = problem.formulation.element_terms

    def batch(sl: slice):
        _, je, je_ext = terms(problem, model, nodal, interval_points, sl, jacobian=True)
        if sl.stop == n_e:
            je[-1, k] = 0.0
        out = (sl.start, je, je_ext)
        return out if then is None else then(*out)

    elements = elements or slice(0, n_e)
    batches = [slice(s, min(s + chunk, elements.stop)) for s in range(elements.start, elements.stop, chunk)]
    workers = min(resolve_threads(threads), len(batches))
    if workers <= 1:
        for sl in batches:
            yield batch(sl)
        return
    with ThreadPoolExecutor(workers) as pool:
        ahead = [pool.submit(batch, sl) for sl in batches[:workers]]
        for i in range(len(batches)):
            result = ahead.pop(0).result()
            if i + workers < len(batches):
                ahead.append(pool.submit(batch, batches[i + workers]))
            yield result


def _low_rank(problem, model, nodal, ext_blocks, n):
    """E (n x 2P) and S (2P x n) of the expansion-point coupling (intervals j >= 1)."""
    mesh, k = problem.mesh, problem.mesh.order
    ns = mesh.node_size
    e_rows, e_cols, e_vals = [], [], []
    for elements, je_ext in ext_blocks:
        interval = mesh.element_interval[elements]
        keep = interval >= 1
        els, blk, interval = elements[keep], je_ext[keep], interval[keep]
        rows = ns * (k * els[:, None, None, None] + np.arange(k + 1)[None, :, None, None])
        rows = rows + np.arange(ns)[None, None, :, None]
        cols = 2 * (interval[:, None, None, None] - 1) + np.arange(2)[None, None, None, :]
        rows, cols = np.broadcast_arrays(rows, cols)
        ok = (rows < n) & (blk != 0.0)
        e_rows.append(rows[ok])
        e_cols.append(cols[ok])
        e_vals.append(blk[ok])
    n_ext = 2 * (len(mesh.interval_first_element) - 1)
    e = sp.csc_matrix((np.concatenate(e_vals), (np.concatenate(e_rows), np.concatenate(e_cols))), shape=(n, n_ext))
    # S from the same per-interval rows that the block sweep takes: on U_{e0} and on the start node of e0
    s_own, s_last = problem.formulation.sliding_rows(problem, model, nodal)
    first = mesh.interval_first_element[1:]
    m = ns * k
    own_cols = m * first[:, None] + np.arange(m)[None, :]  # (P, 15 k)
    last_cols = ns * (k * first[:, None] - 1) + np.arange(ns)[None, :]  # (P, 15)
    rows = np.arange(n_ext).reshape(-1, 2)
    s = sp.csr_matrix((np.concatenate((s_own[1:].ravel(), s_last[1:].ravel())),
                       (np.concatenate((np.broadcast_to(rows[:, :, None], s_own[1:].shape).ravel(),
                                        np.broadcast_to(rows[:, :, None], s_last[1:].shape).ravel())),
                        np.concatenate((np.broadcast_to(own_cols[:, None, :], s_own[1:].shape).ravel(),
                                        np.broadcast_to(last_cols[:, None, :], s_last[1:].shape).ravel())))),
                      shape=(n_ext, n))  # fmt: skip
    s.eliminate_zeros()
    return e, s
