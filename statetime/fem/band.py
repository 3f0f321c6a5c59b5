"""Band storage of the state-time Jacobian: LAPACK general band plus the sliding model's
low-rank coupling, filled by scattering element blocks (a sink for the assembly).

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
import threading
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

SCATTER_ELEMENTS = 256  # elements per band-scatter sub-batch (its slab buffer stays in cache)


def bandwidths(order: int, node_size: int) -> tuple[int, int]:
    """(kl, ku) of the Jacobian for Lagrange degree ``order`` and ``node_size`` values per node."""
    return node_size * (order + 1) + node_size - 1, node_size * (order - 1) + node_size - 1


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


class BandSink:
    """Receives element Jacobians and writes them into band storage.

    ``workspace`` (a dict kept by the caller, e.g. for one Newton stage) lends its band
    buffer to each new Jacobian: memory already paged in, reused once the previous Jacobian
    is spent. :meth:`add_elements` may be called from several threads for disjoint element
    batches; the entries that cross a batch boundary are kept and added by :meth:`finish`.
    """

    def __init__(self, order: int, n_elements: int, n_unknowns: int, node_size: int,
                 workspace: dict | None = None) -> None:  # fmt: skip
        self.order, self.n_elements, self.node_size = order, n_elements, node_size
        self.kl, self.ku = bandwidths(order, node_size)
        shape = (2 * self.kl + self.ku + 1, n_unknowns)
        work = workspace if workspace is not None else {}
        band = work.get("band")
        if band is None or band.shape != shape:
            band = work["band"] = np.empty(shape, order="F")  # LAPACK layout: no copy
        self.band = band
        self._heads: list[tuple[int, NDArray]] = []

    def add_elements(self, elements: NDArray, je: NDArray) -> None:
        """Element Jacobians ``je`` (n, k+1, 15, k+1, 15) of consecutive ``elements``."""
        head = _scatter(self.band, je, elements, self.order, self.kl, self.ku, self.n_elements, self.node_size)
        if head is not None:
            self._heads.append((int(elements[0]), head))  # list.append is atomic

    def add_entries(self, rows: NDArray, cols: NDArray, values: NDArray) -> None:
        """Add single entries (global row, column indices); after every element batch."""
        self.band[self.kl + self.ku + rows - cols, cols] += values

    def finish_elements(self) -> None:
        """Add the batch-boundary entries once every batch is written."""
        ns = self.node_size
        slabs = self.band.T.reshape(self.n_elements, ns * self.order, -1)
        for first, head in self._heads:
            slabs[first - 1, ns * (self.order - 1) :] += head
        self._heads.clear()

    def jacobian(self, low_rank) -> Jacobian:
        return Jacobian(band=self.band, kl=self.kl, ku=self.ku, low_rank=low_rank)


@functools.cache
def _slab_maps(k: int, kl: int, ku: int, ns: int):
    """Where each element-Jacobian entry (a, ci, b, cj) lands in band storage.

    In LAPACK's (Fortran-ordered) band, the columns of element e's nodes 1..k form one
    contiguous slab of 15 k columns x (2 kl + ku + 1) rows. Entries with b >= 1 land in
    the element's own slab, entries with b = 0 in the last 15 columns of the previous
    element's slab. Returns (own_src, own_dst, prev_src, prev_dst): flat indices into the
    element Jacobian and into the slab (own) or its last 15 columns (prev).
    """
    rows = 2 * kl + ku + 1
    a, ci, b, cj = np.meshgrid(np.arange(k + 1), np.arange(ns), np.arange(k + 1), np.arange(ns), indexing="ij")
    src = np.ravel_multi_index((a, ci, b, cj), (k + 1, ns, k + 1, ns))
    band_row = kl + ku + ns * (a - b + 1) + ci - cj
    own = b >= 1
    own_dst = (ns * (b - 1) + cj) * rows + band_row
    prev_dst = cj * rows + band_row
    return src[own], own_dst[own], src[~own], prev_dst[~own]


def _scatter(band, je, elements, k, kl, ku, n_e, ns):
    """Write element Jacobians (n, k+1, 15, k+1, 15) into band storage.

    Each element's own slab is written whole (assignment, its zeros included), so the band
    buffer needs no clearing and can be reused from one Newton iteration to the next. The
    b = 0 entries are then added into the previous element's slab; for the batch's first
    element that slab belongs to another batch (possibly in another thread), so its block,
    shape (15, rows), is returned for the caller to add once every batch is written (None
    for element 0, whose node 0 is prescribed). The caller has zeroed the rows of the
    missing test N (last element, a = k).
    """
    own_src, own_dst, prev_src, prev_dst = _slab_maps(k, kl, ku, ns)
    rows = band.shape[0]
    slabs = band.T.reshape(n_e, ns * k, rows)  # a view: band is Fortran-ordered
    flat = je.reshape(len(elements), -1)
    step = SCATTER_ELEMENTS
    own_buffer, prev_buffer = _slab_buffers(step, ns * k * rows, ns * rows)
    head = None
    for lo in range(0, len(elements), step):  # sub-batches small enough to stay in cache
        part = flat[lo : lo + step]
        n = len(part)
        e0 = elements[lo]
        own, prev = own_buffer[:n], prev_buffer[:n]
        own[:, own_dst] = part[:, own_src]
        slabs[e0 : e0 + n] = own.reshape(n, ns * k, rows)
        prev[:, prev_dst] = part[:, prev_src]
        blocks = prev.reshape(n, ns, rows)
        if lo == 0:
            head = None if e0 == 0 else blocks[0].copy()
            blocks = blocks[1:]
            e0 += 1
        slabs[e0 - 1 : e0 - 1 + len(blocks), ns * (k - 1) :] += blocks
    return head


_BUFFERS = threading.local()


def _slab_buffers(count: int, own_size: int, prev_size: int) -> tuple[NDArray, NDArray]:
    """This thread's slab buffers, kept between calls: only structural positions are ever
    written, so the rest stays zero and the memory is paged in once."""
    key = (count, own_size, prev_size)
    if getattr(_BUFFERS, "key", None) != key:
        _BUFFERS.key, _BUFFERS.own, _BUFFERS.prev = key, np.zeros((count, own_size)), np.zeros((count, prev_size))
    return _BUFFERS.own, _BUFFERS.prev
