"""Global residual and Jacobian of the state-time system.

The element kernels (:mod:`statetime.fem.element`) run over batches of elements, in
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

from statetime.aero import TINY_SPEED
from statetime.errors import UsageError
from statetime.fem import element
from statetime.fem.band import BandSink, Jacobian
from statetime.fem.element import element_terms
from statetime.state import C11, NODE_SIZE, C, Q, X

# elements per batch of element Jacobians: bounds temporary memory, and a batch's blocks
# (16 KB per element at k = 2) stay in the core's cache between the kernel and the
# factorisation (type200-3s, one thread: 64: 3.5-4.0 s, 128: 2.9, 256: 2.6, 1024: 2.7-2.9)
CHUNK_ELEMENTS = 256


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
    """Unknown vector (15 N,) -> nodal array (N + 1, 15) with node 0 prescribed."""
    return np.vstack((problem.prescribed_node()[None, :], u.reshape(-1, NODE_SIZE)))


def expansion_points(problem, model, nodal: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """Sliding expansion point (v_h (3), c_h) of every interval, and its expansion values
    (P + 1, POINT_SIZE) (:meth:`statetime.aero.AeroModel.expansion_values`).

    Interval 0 expands about the initial state; interval j >= 1 about the state just after
    pulse j - 1: c_h = C11 at the pulse node and v_h = x' of the interpolant at the start of
    the interval's first element.
    """
    mesh, tb = problem.mesh, problem.tables
    first = mesh.interval_first_element
    nodes = mesh.element_nodes[first]
    v_h = np.einsum("b,jbi->ji", tb.dpsi_start, nodal[nodes, X]) / mesh.lengths[first][:, None]
    c_h = nodal[nodes[:, 0], C11].copy()
    v_h[0], c_h[0] = problem.v0, problem.c0[0, 0]
    return v_h, c_h, model.expansion_values(v_h, c_h)


def element_expansions(problem, model, nodal: NDArray) -> NDArray | None:
    """Each element's sliding expansion values (n_e, POINT_SIZE), or None."""
    if not model.sliding_active:
        return None
    _, _, points = expansion_points(problem, model, nodal)
    return points[problem.mesh.element_interval]


def element_batches(n_elements: int, start: int = 0) -> list[slice]:
    """Consecutive element batches of at most CHUNK_ELEMENTS, from ``start``."""
    return [slice(s, min(s + CHUNK_ELEMENTS, n_elements)) for s in range(start, n_elements, CHUNK_ELEMENTS)]


def element_inputs(problem, nodal: NDArray, point_elem: NDArray | None, elements: slice):
    """What the kernels take for ``elements``: nodal values (n, k+1, 15), lengths (n,) and
    each element's sliding expansion values (n, POINT_SIZE) (or None)."""
    ye = nodal[problem.mesh.element_nodes[elements]]
    return ye, problem.mesh.lengths[elements], None if point_elem is None else point_elem[elements]


def evaluate(problem, u: NDArray, scale: float, *, jacobian: bool = True, workspace: dict | None = None,
             threads: int | None = None) -> tuple[NDArray, Jacobian | None]:  # fmt: skip
    """Residual vector (15 N,) and, optionally, the exact Jacobian at unknowns ``u``.

    ``scale`` multiplies every aerodynamic coefficient (the continuation parameter).
    ``workspace``: see :class:`BandSink`. ``threads``: element batches assembled in
    parallel (None: $STATETIME_THREADS, else every core).
    """
    mesh = problem.mesh
    nodal = nodal_values(problem, u)
    model = problem.aero(scale)
    sink = BandSink(mesh.order, mesh.n_elements, mesh.n_unknowns, workspace) if jacobian else None
    residual, ext_blocks = _element_batches(problem, model, nodal, sink, threads)
    _natural_and_impulse_terms(problem, nodal, residual, sink)
    r = residual[:-1].ravel()
    if sink is None:
        return r, None
    low_rank = None
    if ext_blocks:
        v_h, _, _ = expansion_points(problem, model, nodal)
        low_rank = _low_rank(problem, v_h, ext_blocks, mesh.n_unknowns)
    return r, sink.jacobian(low_rank)


def _element_batches(problem, model, nodal, sink, threads):
    """Run the element kernels over batches (in threads: time elements are independent and
    NumPy releases the GIL), sum their residuals into nodal rows (N + 1, 15), hand their
    Jacobians to ``sink``. Returns the residual and the sliding expansion columns."""
    mesh = problem.mesh
    k, n_e = mesh.order, mesh.n_elements
    point_elem = element_expansions(problem, model, nodal)

    def batch(sl: slice):
        ye, lengths, expansion = element_inputs(problem, nodal, point_elem, sl)
        re, je, je_ext = element_terms(problem, model, ye, lengths, expansion, jacobian=sink is not None)
        if sink is not None:
            if sl.stop == n_e:
                je[-1, k] = 0.0  # the test function of the last node N does not exist
            sink.add_elements(np.arange(sl.start, sl.stop), je)
        return sl, re, je_ext

    batches = element_batches(n_e)
    workers = min(resolve_threads(threads), len(batches))
    if workers > 1:
        with ThreadPoolExecutor(workers) as pool:
            results = list(pool.map(batch, batches))
    else:
        results = [batch(sl) for sl in batches]
    residual = np.zeros((mesh.n_nodes, NODE_SIZE))
    ext_blocks = []
    for sl, re, je_ext in results:  # serial pass: rows shared by neighbouring elements
        residual[k * sl.start : k * sl.stop] += re[:, :k].reshape(-1, NODE_SIZE)
        residual[k * (sl.start + 1) : k * sl.stop + 1 : k] += re[:, k]
        if je_ext is not None:
            ext_blocks.append((np.arange(sl.start, sl.stop), je_ext))
    if sink is not None:
        sink.finish_elements()
    return residual, ext_blocks


def _natural_and_impulse_terms(problem, nodal, residual, sink) -> None:
    """-m v0, -I w0 at node 0 and -C G_h, -H_h at each pulse node (and d(C G_h)/dC)."""
    residual[0, X] -= problem.mass * problem.v0
    residual[0, Q] -= problem.inertia * problem.w0
    pulse_nodes = problem.mesh.pulse_nodes
    if not len(pulse_nodes):
        return
    c_pulse = nodal[pulse_nodes, C].reshape(-1, 3, 3)
    residual[pulse_nodes, X] -= np.einsum("hij,hj->hi", c_pulse, problem.linear_impulse)
    residual[pulse_nodes, Q] -= problem.angular_impulse
    if sink is not None:
        impulse_jacobian(problem, sink)


def impulse_jacobian(problem, sink, elements: slice | None = None) -> None:
    """d(-C(t_h) G_h)/dC at every pulse node (of the pulses at the nodes of ``elements``, if
    given): single entries into ``sink`` (global indices)."""
    pulse_nodes, impulses = problem.mesh.pulse_nodes, problem.linear_impulse
    if elements is not None:
        k = problem.mesh.order
        near = (pulse_nodes >= elements.start * k) & (pulse_nodes <= elements.stop * k)
        pulse_nodes, impulses = pulse_nodes[near], impulses[near]
    if not len(pulse_nodes):
        return
    rows = NODE_SIZE * pulse_nodes[:, None, None] + X.start + np.arange(3)[None, :, None]
    cols = NODE_SIZE * (pulse_nodes[:, None, None] - 1) + C.start + 3 * np.arange(3)[None, :, None]
    cols = cols + np.arange(3)[None, None, :]
    vals = -np.broadcast_to(impulses[:, None, :], cols.shape)
    sink.add_entries(np.broadcast_to(rows, cols.shape), cols, vals)


def element_jacobians(problem, model, nodal, *, elements: slice | None = None, chunk: int = CHUNK_ELEMENTS,
                      threads: int | None = None, then=None):  # fmt: skip
    """Element Jacobians in time order, chunk by chunk: yields (first element, je
    (n, k+1, 15, k+1, 15), je_ext (n, k+1, 15, 2) or None), or ``then(first, je, je_ext)``
    computed in the worker thread. Workers run ahead of the consumer by at most one chunk
    each, so memory is bounded whatever the mesh size and the consumer's work overlaps
    theirs. ``elements`` (default all) is the range to assemble, in chunks of ``chunk``.
    The rows of the missing test N (last element, slot k) are zero."""
    mesh = problem.mesh
    k, n_e = mesh.order, mesh.n_elements
    point_elem = element_expansions(problem, model, nodal)

    def batch(sl: slice):
        fields = element.gauss_fields(model, *element_inputs(problem, nodal, point_elem, sl))
        je, je_ext = element.element_jacobian(problem, fields)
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


def _low_rank(problem, v_h, ext_blocks, n):
    """E (n x 2P) and S (2P x n) of the expansion-point coupling (intervals j >= 1)."""
    mesh, tb, k = problem.mesh, problem.tables, problem.mesh.order
    e_rows, e_cols, e_vals = [], [], []
    for elements, je_ext in ext_blocks:
        interval = mesh.element_interval[elements]
        keep = interval >= 1
        els, blk, interval = elements[keep], je_ext[keep], interval[keep]
        rows = NODE_SIZE * (k * els[:, None, None, None] + np.arange(k + 1)[None, :, None, None])
        rows = rows + np.arange(NODE_SIZE)[None, None, :, None]
        cols = 2 * (interval[:, None, None, None] - 1) + np.arange(2)[None, None, None, :]
        rows, cols = np.broadcast_arrays(rows, cols)
        ok = (rows < n) & (blk != 0.0)
        e_rows.append(rows[ok])
        e_cols.append(cols[ok])
        e_vals.append(blk[ok])
    n_ext = 2 * (len(mesh.interval_first_element) - 1)
    e = sp.csc_matrix((np.concatenate(e_vals), (np.concatenate(e_rows), np.concatenate(e_cols))), shape=(n, n_ext))
    first = mesh.interval_first_element[1:]
    nodes = mesh.element_nodes[first]  # (P, k+1)
    speed = np.linalg.norm(v_h[1:], axis=1)
    unit = v_h[1:] / np.maximum(speed, TINY_SPEED)[:, None]
    dv = unit[:, None, :] * tb.dpsi_start[None, :, None] / mesh.lengths[first][:, None, None]  # (P, k+1, 3)
    s_rows = np.broadcast_to(2 * np.arange(len(first))[:, None, None], dv.shape)
    s_cols = NODE_SIZE * (nodes[:, :, None] - 1) + X.start + np.arange(3)[None, None, :]
    rows = [s_rows.ravel(), 2 * np.arange(len(first)) + 1]
    cols = [s_cols.ravel(), NODE_SIZE * (nodes[:, 0] - 1) + C11]
    vals = [dv.ravel(), np.ones(len(first))]
    s = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_ext, n))
    return e, s
