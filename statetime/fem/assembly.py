"""Global residual and Jacobian of the state-time system, assembled straight into band
storage.

Row ordering: the equations of test index r (Newton, Euler, Poisson slot r) are rows
15 r .. 15 r + 14, r = 0..N-1. Column ordering: unknown node n >= 1 at 15 (n - 1). An
element entry (a, ci; b, cj) therefore sits on the band diagonal offset
i - j = 15 (a - b + 1) + ci - cj, so kl = 15 (k + 1) + 14 and ku = 15 (k - 1) + 14.

The sliding linearisation makes every element of an inter-pulse interval depend on the
interval's expansion point (V_h, c_h), itself a function of the unknowns just after the
pulse. That coupling is kept exact as a low-rank term: J = B + E S, with B banded,
E (n x 2P) and S (2P x n) sparse.
"""

from __future__ import annotations

import functools
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from statetime import aero as aero_model
from statetime.fem.element import element_terms
from statetime.fem.mesh import NODE_SIZE

SCATTER_ELEMENTS = 256  # elements per band-scatter sub-batch (its slab buffer stays in cache)
CHUNK_ELEMENTS = 1024  # elements per batch of element Jacobians (bounds temporary memory)


def bandwidths(order: int) -> tuple[int, int]:
    """(kl, ku) of the Jacobian for Lagrange degree ``order``."""
    return NODE_SIZE * (order + 1) + NODE_SIZE - 1, NODE_SIZE * (order - 1) + NODE_SIZE - 1


@dataclass
class Jacobian:
    """J = B + E S. ``band`` is LAPACK general-band storage with kl extra rows on top
    (shape (2 kl + ku + 1, n)); ``low_rank`` is None or (E, S) as sparse matrices."""

    band: NDArray
    kl: int
    ku: int
    low_rank: tuple[sp.csc_matrix, sp.csr_matrix] | None

    @property
    def n(self) -> int:
        return self.band.shape[1]

    def banded_dia(self) -> sp.dia_matrix:
        """B as a SciPy DIA matrix (a copy of the band's data: C-level products)."""
        offsets = self.ku - np.arange(self.kl + self.ku + 1)
        return sp.dia_matrix((np.ascontiguousarray(self.band[self.kl :]), offsets), shape=(self.n, self.n))

    def banded_csr(self) -> sp.csr_matrix:
        """B as CSR (for ILU and the sparse cross-check)."""
        return self.banded_dia().tocsr()

    def csr(self) -> sp.csr_matrix:
        """The whole J as CSR."""
        b = self.banded_csr()
        if self.low_rank is None:
            return b
        e, s = self.low_rank
        return (b + e @ s).tocsr()

    def operator(self):
        """x -> J x without forming J (B as DIA, plus E (S x)); valid after the band is
        factored in place, since it holds its own copy of B."""
        b = self.banded_dia()
        if self.low_rank is None:
            return b.dot
        e, s = self.low_rank
        return lambda x: b.dot(x) + e @ (s @ x)

    def matvec(self, x: NDArray) -> NDArray:
        """J x without forming J (builds the operator each call: for checks, not loops)."""
        return self.operator()(x)


def expansion_points(problem, ac, nodal: NDArray) -> tuple[NDArray, NDArray, dict | None]:
    """Sliding expansion point (v_h (3), c_h) of every interval and per element.

    Interval 0 expands about the initial state; interval j >= 1 about the state just after
    pulse j - 1: c_h = C11 at the pulse node and v_h = x' of the interpolant at the start of
    the interval's first element.
    """
    mesh, tb = problem.mesh, problem.tables
    first = mesh.interval_first_element
    nodes = mesh.element_nodes[first]
    v_h = np.einsum("b,jbi->ji", tb.dpsi_start, nodal[nodes, 0:3]) / mesh.lengths[first][:, None]
    c_h = nodal[nodes[:, 0], 6].copy()
    v_h[0], c_h[0] = problem.v0, problem.c0[0, 0]
    point = aero_model.expansion_values(v_h, c_h, ac)
    return v_h, c_h, point


def nodal_values(problem, u: NDArray) -> NDArray:
    """Unknown vector (15 N,) -> nodal array (N + 1, 15) with node 0 prescribed."""
    return np.vstack((problem.prescribed_node()[None, :], u.reshape(-1, NODE_SIZE)))


def evaluate(problem, u: NDArray, scale: float, *, jacobian: bool = True, workspace: dict | None = None,
             threads: int | None = None) -> tuple[NDArray, Jacobian | None]:  # fmt: skip
    """Residual vector (15 N,) and, optionally, the exact Jacobian at unknowns ``u``.

    ``scale`` multiplies every aerodynamic coefficient (the continuation parameter).
    ``workspace`` (a dict kept by the caller) lends its band buffer to the new Jacobian:
    memory already paged in, reused once the previous Jacobian is spent. ``threads``:
    element batches assembled in parallel (None: $STATETIME_THREADS, else every core).
    """
    mesh = problem.mesh
    k, n_e, n_nodes = mesh.order, mesh.n_elements, mesh.n_nodes
    nodal = nodal_values(problem, u)
    ac = problem.aero(scale)
    point_elem = None
    if problem.sliding and ac.active:
        v_h, c_h, point = expansion_points(problem, ac, nodal)
        point_elem = {key: val[mesh.element_interval] for key, val in point.items()}
    residual = np.zeros((n_nodes, NODE_SIZE))
    kl, ku = bandwidths(k)
    n = mesh.n_unknowns
    work = workspace if workspace is not None else {}
    band = None
    if jacobian:
        band = work.get("band")
        if band is None or band.shape != (2 * kl + ku + 1, n):
            band = work["band"] = np.empty((2 * kl + ku + 1, n), order="F")  # LAPACK layout: no copy

    def chunk(sl: slice):
        ye = nodal[mesh.element_nodes[sl]]
        expansion = None if point_elem is None else {key: val[sl] for key, val in point_elem.items()}
        re, je, je_ext = element_terms(problem, ac, ye, mesh.lengths[sl], expansion, jacobian=jacobian)
        head = _scatter(band, je, np.arange(sl.start, sl.stop), k, kl, ku, n_e) if jacobian else None
        return sl, re, head, je_ext

    chunks = [slice(s, min(s + CHUNK_ELEMENTS, n_e)) for s in range(0, n_e, CHUNK_ELEMENTS)]
    workers = min(resolve_threads(threads), len(chunks))
    if workers > 1:  # time elements are independent: chunks in threads (NumPy releases the GIL)
        with ThreadPoolExecutor(workers) as pool:
            results = list(pool.map(chunk, chunks))
    else:
        results = [chunk(sl) for sl in chunks]
    ext_blocks = []
    slabs = band.T.reshape(n_e, NODE_SIZE * k, -1) if jacobian else None
    for sl, re, head, je_ext in results:  # serial pass: shared rows and chunk-boundary slabs
        residual[k * sl.start : k * sl.stop] += re[:, :k].reshape(-1, NODE_SIZE)
        residual[k * (sl.start + 1) : k * sl.stop + 1 : k] += re[:, k]
        if head is not None:
            slabs[sl.start - 1, NODE_SIZE * (k - 1) :] += head
        if je_ext is not None:
            ext_blocks.append((np.arange(sl.start, sl.stop), je_ext))
    residual[0, 0:3] -= problem.mass * problem.v0
    residual[0, 3:6] -= problem.inertia * problem.w0
    pulse_nodes = mesh.pulse_nodes
    if len(pulse_nodes):
        c_pulse = nodal[pulse_nodes, 6:15].reshape(-1, 3, 3)
        residual[pulse_nodes, 0:3] -= np.einsum("hij,hj->hi", c_pulse, problem.linear_impulse)
        residual[pulse_nodes, 3:6] -= problem.angular_impulse
        if jacobian:
            rows = NODE_SIZE * pulse_nodes[:, None, None] + np.arange(3)[None, :, None]
            cols = NODE_SIZE * (pulse_nodes[:, None, None] - 1) + 6 + 3 * np.arange(3)[None, :, None]
            cols = cols + np.arange(3)[None, None, :]
            vals = -np.broadcast_to(problem.linear_impulse[:, None, :], cols.shape)
            rows = np.broadcast_to(rows, cols.shape)
            band[kl + ku + rows - cols, cols] += vals
    r = residual[:-1].ravel()
    if not jacobian:
        return r, None
    low_rank = None
    if ext_blocks:
        low_rank = _low_rank(problem, v_h, ext_blocks, n)
    return r, Jacobian(band=band, kl=kl, ku=ku, low_rank=low_rank)


@functools.cache
def _slab_maps(k: int, kl: int, ku: int):
    """Where each element-Jacobian entry (a, ci, b, cj) lands in band storage.

    In LAPACK's (Fortran-ordered) band, the columns of element e's nodes 1..k form one
    contiguous slab of 15 k columns x (2 kl + ku + 1) rows. Entries with b >= 1 land in
    the element's own slab, entries with b = 0 in the last 15 columns of the previous
    element's slab. Returns (own_src, own_dst, prev_src, prev_dst): flat indices into the
    element Jacobian and into the slab (own) or its last 15 columns (prev).
    """
    rows = 2 * kl + ku + 1
    a, ci, b, cj = np.meshgrid(np.arange(k + 1), np.arange(NODE_SIZE), np.arange(k + 1), np.arange(NODE_SIZE),
                               indexing="ij")  # fmt: skip
    src = np.ravel_multi_index((a, ci, b, cj), (k + 1, NODE_SIZE, k + 1, NODE_SIZE))
    band_row = kl + ku + NODE_SIZE * (a - b + 1) + ci - cj
    own = b >= 1
    own_dst = (NODE_SIZE * (b - 1) + cj) * rows + band_row
    prev_dst = cj * rows + band_row
    return src[own], own_dst[own], src[~own], prev_dst[~own]


def _scatter(band, je, elements, k, kl, ku, n_e):
    """Write element Jacobians (n, k+1, 15, k+1, 15) into band storage.

    Each element's own slab is written whole (assignment, its zeros included), so the band
    buffer needs no clearing and can be reused from one Newton iteration to the next. The
    b = 0 entries are then added into the previous element's slab; for the batch's first
    element that slab belongs to another batch (possibly in another thread), so its block,
    shape (15, rows), is returned for the caller to add once every batch is written (None
    for element 0, whose node 0 is prescribed). The missing test N (last element, a = k)
    is dropped.
    """
    own_src, own_dst, prev_src, prev_dst = _slab_maps(k, kl, ku)
    rows = band.shape[0]
    slabs = band.T.reshape(n_e, NODE_SIZE * k, rows)  # a view: band is Fortran-ordered
    if elements[-1] == n_e - 1:
        je[-1, k] = 0.0  # test N does not exist
    flat = je.reshape(len(elements), -1)
    step = SCATTER_ELEMENTS
    own_buffer, prev_buffer = _slab_buffers(step, NODE_SIZE * k * rows, NODE_SIZE * rows)
    head = None
    for lo in range(0, len(elements), step):  # sub-batches small enough to stay in cache
        part = flat[lo : lo + step]
        n = len(part)
        e0 = elements[lo]
        own, prev = own_buffer[:n], prev_buffer[:n]
        own[:, own_dst] = part[:, own_src]
        slabs[e0 : e0 + n] = own.reshape(n, NODE_SIZE * k, rows)
        prev[:, prev_dst] = part[:, prev_src]
        blocks = prev.reshape(n, NODE_SIZE, rows)
        if lo == 0:
            head = None if e0 == 0 else blocks[0].copy()
            blocks = blocks[1:]
            e0 += 1
        slabs[e0 - 1 : e0 - 1 + len(blocks), NODE_SIZE * (k - 1) :] += blocks
    return head


_BUFFERS = threading.local()


def _slab_buffers(count: int, own_size: int, prev_size: int) -> tuple[NDArray, NDArray]:
    """This thread's slab buffers, kept between calls: only structural positions are ever
    written, so the rest stays zero and the memory is paged in once."""
    key = (count, own_size, prev_size)
    if getattr(_BUFFERS, "key", None) != key:
        _BUFFERS.key, _BUFFERS.own, _BUFFERS.prev = key, np.zeros((count, own_size)), np.zeros((count, prev_size))
    return _BUFFERS.own, _BUFFERS.prev


def resolve_threads(threads: int | None) -> int:
    """Worker threads for assembly: the argument, else $STATETIME_THREADS, else every core."""
    if threads is None:
        threads = int(os.environ.get("STATETIME_THREADS", "0") or 0)
    return threads if threads > 0 else (os.cpu_count() or 1)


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
    unit = v_h[1:] / np.maximum(speed, aero_model.TINY_SPEED)[:, None]
    dv = unit[:, None, :] * tb.dpsi_start[None, :, None] / mesh.lengths[first][:, None, None]  # (P, k+1, 3)
    s_rows = np.broadcast_to(2 * np.arange(len(first))[:, None, None], dv.shape)
    s_cols = NODE_SIZE * (nodes[:, :, None] - 1) + np.arange(3)[None, None, :]
    rows = [s_rows.ravel(), 2 * np.arange(len(first)) + 1]
    cols = [s_cols.ravel(), NODE_SIZE * (nodes[:, 0] - 1) + 6]
    vals = [dv.ravel(), np.ones(len(first))]
    s = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_ext, n))
    return e, s
