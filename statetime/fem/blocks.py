"""The Newton system as element blocks, solved by block forward substitution (docs/performance.md, 2).

Group the unknowns by element: U_e = the k nodes of element e after its start node
(15 k values, global columns 15 e k .. 15 (e + 1) k - 1), and the equations: R_e = the
rows of the tests of e's start and interior nodes and e's own Poisson rows (the same
global index range). Element e's equations involve only element e and the nodes of
element e - 1, so the Jacobian is block lower-triangular:

    A_e U_e + B_e U_{e-1} + C_e U_{e-2}[last node] = r_e

with A_e, B_e (15k x 15k) and C_e (15 x 15, acting on slot 0 of R_e only). Element e's
kernel block je (k+1 test slots a, k+1 trial nodes b) lands as

    a < k, b >= 1  -> A_e          a < k, b = 0 -> B_e (last node of U_{e-1})
    a = k, b >= 1  -> B_{e+1}      a = k, b = 0 -> C_{e+1}

The sliding linearisation adds, per inter-pulse interval j >= 1 with first element e0,
the rank-2 term E_j s_j with s_j = S_j du = (dV_h, dc_h), a function of U_{e0} and the
last node of U_{e0-1}: it is folded into A_{e0} and B_{e0}, and is a known right-hand
side for every later row of the interval (still lower-triangular, solved exactly).

Nothing here stores the whole Jacobian: the sweep takes element chunks in time order and
carries the last element's slot-k rows and the recurrence state to the next chunk. The
diagonal blocks A_e are stored and factored in an elimination order that keeps their
structure (:func:`elimination_order`): three small Poisson blocks, then a Schur complement.
"""

from __future__ import annotations

import dataclasses
import functools
from collections import namedtuple
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

# The sweep is a sequential recurrence over every element (135,360 at the paper's size): a
# Python loop of NumPy calls costs ~5 us per element in call overhead alone. So the recurrence
# is compiled, and the diagonal blocks (which do not depend on it) are factored beforehand, in
# the threads that run the element kernels; the loop itself only does the block solves.


@numba.njit(cache=True, nogil=True)
def _lu_range(a, lo, hi, piv):  # pragma: no cover
    """LU factorisation with partial pivoting of the diagonal sub-block a[lo:hi, lo:hi], in
    place (LAPACK's getrf layout: unit lower L below the diagonal, U on and above). Row swaps
    act on whole rows of ``a`` and are recorded in piv[lo:hi] (absolute row numbers).
    Returns False for an exactly singular sub-block."""
    m = a.shape[1]
    for col in range(lo, hi):
        pivot = col
        best = abs(a[col, col])
        for row in range(col + 1, hi):
            if abs(a[row, col]) > best:
                best, pivot = abs(a[row, col]), row
        piv[col] = pivot
        if best == 0.0:
            return False
        if pivot != col:
            for j in range(m):
                a[col, j], a[pivot, j] = a[pivot, j], a[col, j]
        inv = 1.0 / a[col, col]
        for row in range(col + 1, hi):
            f = a[row, col] * inv
            a[row, col] = f
            for j in range(col + 1, hi):
                a[row, j] -= f * a[col, j]
    return True


@numba.njit(cache=True, nogil=True)
def _lu_apply(a, lo, hi, piv, x, swaps):  # pragma: no cover
    """x[lo:hi] <- (L U)^-1 x[lo:hi] for a sub-block factored by :func:`_lu_range`, after its
    row swaps when ``swaps``."""
    if swaps:
        for i in range(lo, hi):
            p = piv[i]
            if p != i:
                x[i], x[p] = x[p], x[i]
    for i in range(lo, hi):
        acc = x[i]
        for j in range(lo, i):
            acc -= a[i, j] * x[j]
        x[i] = acc
    for i in range(hi - 1, lo - 1, -1):
        acc = x[i]
        for j in range(i + 1, hi):
            acc -= a[i, j] * x[j]
        x[i] = acc / a[i, i]


@functools.cache
def block_layout(order: int, node_size: int, poisson: int | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """The diagonal blocks' layout for groups of ``order`` nodes of ``node_size`` values, computed
    once (every march window asks): (the :func:`elimination_order` (m,), its inverse ``position``
    (natural index -> ordered index) (m,), and ``gather`` (m, m): where ordered entry (i, j) of A_e
    lies in element e's flattened Jacobian je (slots k + 1, fields n_s, slots, fields)), read-only.
    ``poisson``: the first slot of the attitude C whose Poisson rows structure the block (the rigid body's);
    None: a generic model's block, in the natural order, one dense LU."""
    ordering = (elimination_order(order, node_size, poisson) if poisson is not None
                else np.arange(node_size * order, dtype=np.int64))  # fmt: skip
    position = np.argsort(ordering)
    row_size = (order + 1) * node_size
    # ordered (i, j): test row order[i] (slot < k), trial column order[j] of the slots 1 .. k
    gather = ordering[:, None] * row_size + node_size + ordering[None, :]
    for table in (ordering, position, gather):
        table.flags.writeable = False
    return ordering, position, gather


def elimination_order(order: int, node_size: int, attitude: int) -> NDArray:
    """The order in which a diagonal block's unknowns are eliminated, (n_s k,) int for a group
    of k nodes of n_s values whose attitude C (9 values, row-major) starts at slot ``attitude``: the
    entries C[1, :], C[2, :], C[0, :] of every node (three blocks of 3 k), then every other field (cG:
    x and q, the last 6 k; dG: x, v and w, the last 9 k).

    The Poisson rows of C[i, :] involve only C[i, :] and the rates (cG: C' - C [q' x]; dG:
    C' - C [w x]; row by row), so in this order the block is

        [ D_1  0    0    G_1 ]      D_i (3k x 3k): Poisson rows of C[i, :] on C[i, :]
        [ 0    D_2  0    G_2 ]      G_i: the same rows on (x, q) (zero on x)
        [ 0    0    D_0  G_0 ]      F_i: Newton and Euler rows on C[i, :]
        [ F_1  F_2  F_0  A   ]      A (6k x 6k): on (x, q)

    and :func:`_condense` eliminates the three D_i (each with partial pivoting) and then the
    Schur complement S = A - sum F_i D_i^-1 G_i (with partial pivoting): about 3,000 flops
    for k = 2 against 18,000 for a dense LU of the 30 x 30 block."""
    c_rows = [np.arange(attitude + 3 * i, attitude + 3 * i + 3) for i in range(3)]  # C[i, :], row-major
    rest = np.setdiff1d(np.arange(node_size), np.arange(attitude, attitude + 9))
    fields = [c_rows[1], c_rows[2], c_rows[0], rest]
    nodes = node_size * np.arange(order)
    return np.concatenate([(nodes[:, None] + f[None, :]).ravel() for f in fields]).astype(np.int64)


@numba.njit(cache=True, nogil=True)
def _condense(a, piv, nc):  # pragma: no cover
    """Factor an ordered block (:func:`elimination_order`; ``nc`` = 3 k, the order of each
    Poisson block D_i) in place: LU of each D_i over its rows, W_i = D_i^-1 G_i where G_i was,
    F_i kept, LU of S where A was. False if singular."""
    m = a.shape[0]
    s0 = 3 * nc
    # the columns of each G_i that are not zero (the Poisson rows of C[i, :] see only the rates): W_i
    # = D_i^-1 G_i is zero in the others, and the row operations below skip them
    cols = np.empty((3, m - s0), dtype=np.int64)
    count = np.zeros(3, dtype=np.int64)
    for blk in range(3):
        for j in range(s0, m):
            for i in range(blk * nc, (blk + 1) * nc):
                if a[i, j] != 0.0:
                    cols[blk, count[blk]] = j
                    count[blk] += 1
                    break
    for blk in range(3):
        lo, hi = blk * nc, (blk + 1) * nc
        if not _lu_range(a, lo, hi, piv):
            return False
        # W = U^-1 L^-1 G (G's rows were swapped with the rows of D), row by row so that the
        # inner loops run along contiguous rows
        for i in range(lo, hi):
            for t in range(lo, i):
                f = a[i, t]
                for q in range(count[blk]):
                    j = cols[blk, q]
                    a[i, j] -= f * a[t, j]
        for i in range(hi - 1, lo - 1, -1):
            for t in range(i + 1, hi):
                f = a[i, t]
                for q in range(count[blk]):
                    j = cols[blk, q]
                    a[i, j] -= f * a[t, j]
            inv = 1.0 / a[i, i]
            for q in range(count[blk]):
                j = cols[blk, q]
                a[i, j] *= inv
    for r in range(s0, m):  # S = A - F W
        for t in range(s0):
            f = a[r, t]
            if f != 0.0:  # F is sparse by structure: each Newton row sees one C[i, :], Euler rows C11
                blk = t // nc
                for q in range(count[blk]):
                    j = cols[blk, q]
                    a[r, j] -= f * a[t, j]
    return _lu_range(a, s0, m, piv)


@numba.njit(cache=True, nogil=True)
def _solve_condensed(a, piv, x, nc, count, cols):  # pragma: no cover
    """x <- A^-1 x (ordered, (m,)) for a block factored by :func:`_condense`. The products with F
    and W run over the columns ``cols[i, :count[i]]`` of each row i (:func:`_off_diagonal_pattern`:
    every entry of those parts that can be non-zero, in increasing order, so that each product sums
    the same terms in the same order as over the whole row)."""
    m = x.shape[0]
    s0 = 3 * nc
    for blk in range(3):  # y_i = D_i^-1 r_i
        _lu_apply(a, blk * nc, (blk + 1) * nc, piv, x, True)
    for i in range(s0, m):  # S's row swaps moved F's rows too: z = P^T r - F' y
        p = piv[i]
        if p != i:
            x[i], x[p] = x[p], x[i]
    for r in range(s0, m):
        acc = x[r]
        for q in range(count[r]):
            t = cols[r, q]
            acc -= a[r, t] * x[t]
        x[r] = acc
    _lu_apply(a, s0, m, piv, x, False)
    for t in range(s0):  # C_i = y_i - W_i (x, q)
        acc = x[t]
        for q in range(count[t]):
            j = cols[t, q]
            acc -= a[t, j] * x[j]
        x[t] = acc


@numba.njit(cache=True, nogil=True)
def factor_blocks(a, piv, ok, nc):  # pragma: no cover
    """Factor every ordered block a[e] (n, m, m) in place (:func:`_condense`); pivots into
    piv (n, m); ok[e] False for an exactly singular block. Releases the GIL: runs beside the
    kernels in other threads."""
    for e in range(a.shape[0]):
        ok[e] = _condense(a[e], piv[e], nc)


@numba.njit(cache=True, nogil=True)
def _columns(seen, count, cols):  # pragma: no cover
    """A pattern from its mask ``seen`` (m, m): each row i's columns where it is True, increasing, into
    cols[i, :count[i]]."""
    m = seen.shape[0]
    for i in range(m):
        count[i] = 0
        for j in range(m):
            if seen[i, j]:
                cols[i, count[i]] = j
                count[i] += 1


@numba.njit(cache=True, nogil=True)
def _off_diagonal_pattern(lu, nc, count, cols):  # pragma: no cover
    """Where the factored blocks lu (n, m, m) of a chunk (:func:`_condense`) can be non-zero off their
    factored diagonal parts, for all n at once: row i < 3 nc of W (columns 3 nc .. m - 1), row i >=
    3 nc of F (columns 0 .. 3 nc - 1), as the columns cols[i, :count[i]] (increasing) where any of the
    n blocks has a non-zero. The Poisson rows of C[i, :] see only the rates, the Newton and Euler rows
    only some entries of C: W and F are mostly zeros by structure (dG(4): 675 and 225 of 2,025), and
    the sweep's products skip them (the zeros they skip add nothing: the same sums, term for term)."""
    n, m = lu.shape[0], lu.shape[1]
    s0 = 3 * nc
    seen = np.zeros((m, m), dtype=np.bool_)
    for e in range(n):  # one pass over the blocks, in memory order, without a branch per entry
        for i in range(m):
            lo, hi = (s0, m) if i < s0 else (0, s0)
            for j in range(lo, hi):
                seen[i, j] |= lu[e, i, j] != 0.0
    _columns(seen, count, cols)


@numba.njit(cache=True, nogil=True)
def _coupling_pattern(b, b_first, ns, count, cols):  # pragma: no cover
    """Where the blocks B (n, m, m) of a chunk can be non-zero: each row's columns cols[i, :count[i]]
    (increasing) of the range that :func:`sweep_recurrence` reads (from ``b_first`` in the first node's rows, the
    last node of U_{e-1} in the others) where any of the n blocks has a non-zero (dG's B is the upwind
    value: one entry per row of the first node's tests)."""
    n, m = b.shape[0], b.shape[1]
    seen = np.zeros((m, m), dtype=np.bool_)
    for e in range(n):  # one pass over the blocks, in memory order, without a branch per entry
        for i in range(m):
            for j in range(b_first if i < ns else m - ns, m):
                seen[i, j] |= b[e, i, j] != 0.0
    _columns(seen, count, cols)


@numba.njit(cache=True, nogil=True)
def _first_block(a_first, e_own, s_own, order, piv, nc):  # pragma: no cover
    """The factored block of an element that opens a sliding interval: A + E S (ordered;
    E S touches the Newton and Euler rows on x and C11 only, so the structure holds)."""
    m = a_first.shape[0]
    a = a_first.copy()
    for i in range(m):
        for jj in range(m):
            a[i, jj] += e_own[order[i], 0] * s_own[0, order[jj]] + e_own[order[i], 1] * s_own[1, order[jj]]
    if not _condense(a, piv, nc):
        raise ZeroDivisionError("singular diagonal block")
    return a


@numba.njit(cache=True, nogil=True)
def _lu_solve_ordered(lu, piv, order, x, work, nc, count, cols):  # pragma: no cover
    """Overwrite x (m,) with the solution for a block factored by :func:`factor_blocks` (its
    off-diagonal pattern ``count``, ``cols``: :func:`_solve_condensed`)."""
    m = x.shape[0]
    for i in range(m):
        work[i] = x[order[i]]
    _solve_condensed(lu, piv, work, nc, count, cols)
    for i in range(m):
        x[order[i]] = work[i]


@numba.njit(cache=True, nogil=True)
def _lu_apply_columns(a, lo, hi, piv, x, swaps):  # pragma: no cover
    """:func:`_lu_apply` for many columns, x (m, R): row operations along contiguous rows.
    Kept apart from the one-column version on purpose: the serial sweep's critical path
    solves one column per element, and this form with R = 1 made it 28 % slower (1.52 ->
    1.95 us per element, type200-3s)."""
    r = x.shape[1]
    if swaps:
        for i in range(lo, hi):
            p = piv[i]
            if p != i:
                for col in range(r):
                    x[i, col], x[p, col] = x[p, col], x[i, col]
    for i in range(lo, hi):
        for j in range(lo, i):
            f = a[i, j]
            if f != 0.0:
                for col in range(r):
                    x[i, col] -= f * x[j, col]
    for i in range(hi - 1, lo - 1, -1):
        for j in range(i + 1, hi):
            f = a[i, j]
            if f != 0.0:
                for col in range(r):
                    x[i, col] -= f * x[j, col]
        inv = 1.0 / a[i, i]
        for col in range(r):
            x[i, col] *= inv


@numba.njit(cache=True, nogil=True)
def _solve_ordered_columns(lu, piv, order, b, nc):  # pragma: no cover
    """X (m, R) with A X = B for a block factored by :func:`factor_blocks` (the steps of
    :func:`_solve_condensed`, each carried along the R columns)."""
    m, r = b.shape
    s0 = 3 * nc
    x = np.empty((m, r))
    for i in range(m):
        for col in range(r):
            x[i, col] = b[order[i], col]
    for blk in range(3):
        _lu_apply_columns(lu, blk * nc, (blk + 1) * nc, piv, x, True)
    for i in range(s0, m):
        p = piv[i]
        if p != i:
            for col in range(r):
                x[i, col], x[p, col] = x[p, col], x[i, col]
    for row in range(s0, m):
        for t in range(s0):
            f = lu[row, t]
            if f != 0.0:
                for col in range(r):
                    x[row, col] -= f * x[t, col]
    _lu_apply_columns(lu, s0, m, piv, x, False)
    for t in range(s0):
        for j in range(s0, m):
            f = lu[t, j]
            if f != 0.0:
                for col in range(r):
                    x[t, col] -= f * x[j, col]
    out = np.empty((m, r))
    for i in range(m):
        for col in range(r):
            out[order[i], col] = x[i, col]
    return out


@numba.njit(cache=True, nogil=True)
def _split(je, je_ext, has_ext, interval, gather, a, b, c, e_own, e_prev):  # pragma: no cover
    """Element Jacobians je (n, (k+1) 15 (k+1) 15), each flattened, -> the blocks A (n, m, m; rows
    and columns in the elimination order: A[i, j] = je[gather[i, j]], :func:`block_layout`), B (n, m,
    m), C (n, 15, 15) of groups lo .. lo + n - 1 (module docstring; element lo - 1's slot-k rows are
    joined later), and the sliding columns je_ext (n, k+1, 15, 2) -> E_own (n, m, 2), E_prev (n, 15,
    2) (zero in interval 0, which expands about the fixed initial state). Every output entry is
    written, each block row by row (a gather: writes in the order of the elimination would scatter)."""
    n, m, ns = je.shape[0], a.shape[1], c.shape[1]
    k = m // ns
    k1 = k + 1
    row_size = k1 * ns  # a test row's entries in the flattened je: trial slots sb and fields j
    last = k * ns * row_size  # where slot k's rows start
    for e in range(n):
        src = je[e]
        for i in range(m):
            for j in range(m):
                a[e, i, j] = src[gather[i, j]]
        b[e] = 0.0
        c[e] = 0.0
        for row in range(m):  # the last node of U_{e-1} is slot 0 of element e
            for j in range(ns):
                b[e, row, (k - 1) * ns + j] = src[row * row_size + j]
        if e > 0:  # element e - 1's last test row is group e's first node row
            prev = je[e - 1]
            for i in range(ns):
                at = last + i * row_size
                for col in range(m):
                    b[e, i, col] += prev[at + ns + col]
                for j in range(ns):
                    c[e, i, j] = prev[at + j]
        e_own[e] = 0.0
        e_prev[e] = 0.0
        if has_ext:
            if interval[e] > 0:
                for sa in range(k):
                    for i in range(ns):
                        for s in range(2):
                            e_own[e, sa * ns + i, s] = je_ext[e, sa, i, s]
            if e > 0 and interval[e - 1] > 0:
                for i in range(ns):
                    for s in range(2):
                        e_prev[e, i, s] = je_ext[e - 1, k, i, s]


@numba.njit(cache=True, nogil=True)
def _add_entries(a, b, lo, rows, cols, values, position, ns):  # pragma: no cover
    """Add single entries (global rows and columns, all in groups lo .. lo + n - 1) into the ordered
    diagonal blocks A (n, m, m) or into B (n, m, m); False (nothing added past the first bad
    entry) for an entry that neither holds or that lies where :func:`sweep_recurrence` does not read B."""
    m = a.shape[1]
    for t in range(rows.shape[0]):
        group, col_group = rows[t] // m, cols[t] // m
        i, j = rows[t] % m, cols[t] % m
        if col_group == group:
            a[group - lo, position[i], position[j]] += values[t]
        elif col_group == group - 1 and (i < ns or j >= m - ns):
            b[group - lo, i, j] += values[t]
        else:
            return False
    return True


# What the compiled sweeps take, packed and named (numba passes a named tuple as one typed argument):
# a chunk's blocks: ``lu``/``piv`` the factored diagonal blocks (:func:`factor_blocks`; ``order``
# their elimination order), ``a_first`` the unfactored (ordered) blocks of the elements that open
# a sliding interval, in time order (their block gains E S first), B, C and the sliding columns
# E (own interval, previous interval) of each group (:meth:`BlockSweep.prepare`);
# ``poisson`` the order 3 k of each Poisson block D_i (:func:`_condense`), ``b_first`` the first
# column of B that can be non-zero (0 when element e - 1's last test row is shared with group e, as in
# cG; m - n_s when group e reads only the last node of U_{e-1}, as in dG, whose C is then zero);
# ``pattern`` where the blocks' off-diagonal parts can be non-zero (:data:`Pattern`).
ChunkBlocks = namedtuple("ChunkBlocks", "lu piv order poisson b_first a_first b c e_own e_prev pattern")
# the columns (m, m) that can be non-zero in each row (m,) of the factored blocks' W and F
# (:func:`_off_diagonal_pattern`) and of B (:func:`_coupling_pattern`); ``dense_*`` every column of W
# and F, for a block factored in the sweep (an interval's first, which gains the rank-2 E S);
Pattern = namedtuple("Pattern", "a_count a_cols b_count b_cols dense_count dense_cols")


@functools.cache
def dense_pattern(m: int, poisson: int, node_size: int, b_first: int) -> Pattern:
    """Every column that the sweep's products may read (:data:`Pattern`): W and F of ordered blocks of
    size ``m`` with Poisson blocks of order ``poisson`` (:func:`_condense`), B from ``b_first`` in the
    first node's rows and on the last node of U_{e-1} in the others. Computed once per layout (every
    Jacobian of a march asks) and shared: never written."""
    s0 = 3 * poisson
    rows = np.arange(m)
    a_count = np.where(rows < s0, m - s0, s0).astype(np.int64)
    a_cols = np.zeros((m, m), dtype=np.int64)
    a_cols[:s0, : m - s0] = np.arange(s0, m)
    a_cols[s0:, :s0] = np.arange(s0)
    b_start = np.where(rows < node_size, b_first, m - node_size)
    b_count = (m - b_start).astype(np.int64)
    b_cols = np.zeros((m, m), dtype=np.int64)
    for i in range(m):
        b_cols[i, : b_count[i]] = np.arange(b_start[i], m)
    return Pattern(a_count, a_cols, b_count, b_cols, a_count, a_cols)


# the sliding coupling of the chunk's groups: which open an interval, S_j on U_{e0} and on the
# last node of U_{e0-1} (every interval), and each group's interval;
Coupling = namedtuple("Coupling", "first s_own s_last interval")
# the recurrence state: U_{e-1} (m, ...), the last node of U_{e-2} (15, ...), the expansion-point
# increments of every interval (P + 1, 2, ...), filled as their first elements are solved.
Recurrence = namedtuple("Recurrence", "state last_node s_values")


@numba.njit(cache=True, nogil=True)
def sweep_recurrence(blocks, coupling, rhs, recurrence):  # pragma: no cover
    """Block forward substitution over one chunk (compiled; the packed arguments above).

    The recurrence's ``state`` (m,) is U_{lo-1} on entry and U_{hi-1} on exit; ``last_node``
    (15,) the last node of U_{lo-2} likewise; ``s_values`` (P + 1, 2). Returns the solution
    (n, m), or raises ZeroDivisionError for a singular block. Written as loops into the
    solution rows: no temporary per element (the recurrence runs once per element and Newton
    step).
    """
    lu, piv, order, nc, b_first, a_first, b, c, e_own, e_prev, pattern = blocks
    a_count, a_cols, b_count, b_cols, dense_count, dense_cols = pattern
    first, s_own, s_last, interval = coupling
    state, last_node, s_values = recurrence
    n, m = rhs.shape
    ns = last_node.shape[0]
    out = np.empty((n, m))
    work_piv = np.empty(m, dtype=piv.dtype)
    work = np.empty(m)
    s_tail = np.empty(2)
    opened = 0  # intervals opened so far in this chunk: index into a_first
    tail = m - ns
    for e in range(n):
        j = interval[e]
        x = out[e]
        for i in range(m):  # r_e - B_e U_{e-1}, over the columns where the chunk's B is non-zero
            acc = rhs[e, i]
            for q in range(b_count[i]):
                col = b_cols[i, q]
                acc -= b[e, i, col] * state[col]
            x[i] = acc
        if b_first == 0:  # - C_e (last node of U_{e-2}), slot-0 rows only: rows shared with e - 1 (cG)
            for i in range(ns):
                acc = 0.0
                for col in range(ns):
                    acc += c[e, i, col] * last_node[col]
                x[i] -= acc
        if first[e]:  # first element of interval j >= 1: s_j depends on U_e itself
            a_e = _first_block(a_first[opened], e_own[e], s_own[j], order, work_piv, nc)
            opened += 1
            for r in range(2):
                acc = 0.0
                for col in range(ns):
                    acc += s_last[j, r, col] * state[tail + col]
                s_tail[r] = acc
            for i in range(m):
                x[i] -= e_own[e, i, 0] * s_tail[0] + e_own[e, i, 1] * s_tail[1]
            for i in range(ns):  # the pulse node's row: interval j - 1
                x[i] -= e_prev[e, i, 0] * s_values[j - 1, 0] + e_prev[e, i, 1] * s_values[j - 1, 1]
            _lu_solve_ordered(a_e, work_piv, order, x, work, nc, dense_count, dense_cols)
            for r in range(2):
                acc = s_tail[r]
                for col in range(m):
                    acc += s_own[j, r, col] * x[col]
                s_values[j, r] = acc
        else:
            s0, s1 = s_values[j, 0], s_values[j, 1]
            if s0 != 0.0 or s1 != 0.0:
                for i in range(m):
                    x[i] -= e_own[e, i, 0] * s0 + e_own[e, i, 1] * s1
                for i in range(ns):
                    x[i] -= e_prev[e, i, 0] * s0 + e_prev[e, i, 1] * s1
            _lu_solve_ordered(lu[e], piv[e], order, x, work, nc, a_count, a_cols)
        for col in range(ns):
            last_node[col] = state[tail + col]
        for col in range(m):
            state[col] = x[col]
    return out


@numba.njit(cache=True, nogil=True)
def _sweep_columns(blocks, coupling, rhs, recurrence):  # pragma: no cover
    """The recurrence of :func:`sweep_recurrence` carried for R columns at once, without keeping the
    solution: the recurrence's ``state`` (m, R), ``last_node`` (15, R) and ``s_values``
    (P + 1, 2, R) are updated in place; ``rhs`` (n, m) enters column 0 only (the other columns
    carry the response to unit interface values: the propagator of a time slab)."""
    lu, piv, order, nc, b_first, a_first, b, c, e_own, e_prev, pattern = blocks
    first, s_own, s_last, interval = coupling
    state, last_node, s_values = recurrence
    n, m = rhs.shape
    r = state.shape[1]
    ns = last_node.shape[0]
    work_piv = np.empty(m, dtype=piv.dtype)
    opened = 0  # intervals opened so far in this chunk: index into a_first
    for e in range(n):
        j = interval[e]
        rhs_e = -(np.ascontiguousarray(b[e][:, b_first:]) @ np.ascontiguousarray(state[b_first:]))
        rhs_e[:, 0] += rhs[e]
        if b_first == 0:
            rhs_e[:ns] -= c[e] @ last_node
        tail = np.ascontiguousarray(state[m - ns :])
        if first[e]:
            a_e = _first_block(a_first[opened], e_own[e], s_own[j], order, work_piv, nc)
            opened += 1
            rhs_e -= e_own[e] @ (s_last[j] @ tail)
            rhs_e[:ns] -= e_prev[e] @ np.ascontiguousarray(s_values[j - 1])
            x = _solve_ordered_columns(a_e, work_piv, order, rhs_e, nc)
            s_values[j] = s_own[j] @ x + s_last[j] @ tail
        else:
            sj = np.ascontiguousarray(s_values[j])
            rhs_e -= e_own[e] @ sj
            rhs_e[:ns] -= e_prev[e] @ sj
            x = _solve_ordered_columns(lu[e], piv[e], order, rhs_e, nc)
        last_node[:] = tail
        state[:] = x
    return r


@numba.njit(cache=True, nogil=True)
def _element_maps(blocks, coupling, rhs, opened_before, maps, offsets):  # pragma: no cover
    """Each element's step of the recurrence of :func:`sweep_recurrence` as an affine map of the interface
    z = (U_{e-1} (m), the last node of U_{e-2} (n_s), the sliding increment of U_{e-1}'s
    interval (2)): z_{e+1} = maps[e] z_e + offsets[e], for the n elements of one chunk
    (independent of each other: no recurrence). ``opened_before[e]``: the intervals the chunk
    opens before element e (the index into ``a_first``)."""
    lu, piv, order, nc, b_first, a_first, b, c, e_own, e_prev, pattern = blocks
    first, s_own, s_last, interval = coupling
    n, m = rhs.shape
    ns = c.shape[1]
    nz = m + ns + 2
    work_piv = np.empty(m, dtype=piv.dtype)
    eye = np.eye(nz)
    for e in range(n):
        j = interval[e]
        state = np.ascontiguousarray(eye[:m])  # column 0 of the maps is the offset: kept apart below
        last_node = np.ascontiguousarray(eye[m : m + ns])
        s_in = np.ascontiguousarray(eye[m + ns :])
        rhs_e = -(np.ascontiguousarray(b[e][:, b_first:]) @ np.ascontiguousarray(state[b_first:]))
        if b_first == 0:
            rhs_e[:ns] -= c[e] @ last_node
        tail = np.ascontiguousarray(state[m - ns :])
        columns = np.empty((m, nz + 1))  # the response to z (nz columns), then the right-hand side
        if first[e]:
            a_e = _first_block(a_first[opened_before[e]], e_own[e], s_own[j], order, work_piv, nc)
            rhs_e -= e_own[e] @ (s_last[j] @ tail)
            rhs_e[:ns] -= e_prev[e] @ s_in
            columns[:, :nz] = rhs_e
            columns[:, nz] = rhs[e]
            x = _solve_ordered_columns(a_e, work_piv, order, columns, nc)
            s_out = s_own[j] @ x + s_last[j] @ np.concatenate((tail, np.zeros((ns, 1))), axis=1)
        else:
            rhs_e -= e_own[e] @ s_in
            rhs_e[:ns] -= e_prev[e] @ s_in
            columns[:, :nz] = rhs_e
            columns[:, nz] = rhs[e]
            x = _solve_ordered_columns(lu[e], piv[e], order, columns, nc)
            s_out = np.concatenate((s_in, np.zeros((2, 1))), axis=1)
        maps[e, :m] = x[:, :nz]
        offsets[e, :m] = x[:, nz]
        maps[e, m : m + ns] = tail
        offsets[e, m : m + ns] = 0.0
        maps[e, m + ns :] = s_out[:, :nz]
        offsets[e, m + ns :] = s_out[:, nz]


@dataclass
class PreparedChunk:
    """The blocks of the groups lo .. lo + n - 1, their diagonal blocks factored
    (:meth:`BlockSweep.prepare`); ``tail`` the last element's slot-k rows, which the next chunk's
    first group adds (:meth:`BlockSweep.join`, once: ``joined``)."""

    lo: int
    blocks: ChunkBlocks
    tail: tuple
    joined: bool = False

    @property
    def n(self) -> int:
        return len(self.blocks.lu)


class BlockSweep:
    """Receives element Jacobians chunk by chunk (in time order) and sweeps each chunk.

    Parameters
    ----------
    order : int - the mesh's stride (nodes per group: k for cG, k + 1 for dG).
    n_elements : int.
    element_interval : ndarray of int (n_e,) - inter-pulse interval of each element.
    interval_first_element : ndarray of int (P + 1,).
    s_rows : tuple (s_own (P+1, 2, m), s_last (P+1, 2, n_s)) or None - the sliding model's
        S_j split into its action on U_{e0} and on the last node of U_{e0-1}.
    node_size : int - values per node n_s (15 cG, 18 dG).
    poisson : int or None - the first slot of the attitude C whose Poisson rows structure the blocks (the
        rigid body's, :func:`elimination_order`); None: a generic model's, factored whole.
    shared_rows : bool - element e - 1's last test row belongs to group e (cG); False when each
        element's equations are its own (dG): B then acts on the last node of U_{e-1} only, C is zero.
    """

    def __init__(self, order: int, n_elements: int, element_interval: NDArray, interval_first_element: NDArray,
                 s_rows=None, *, node_size: int, shared_rows: bool = True,
                 poisson: int | None = None) -> None:  # fmt: skip
        self.k, self.n_elements, self.node_size = order, n_elements, node_size
        self.m = node_size * order
        self.b_first = 0 if shared_rows else self.m - node_size
        self.poisson = 3 * order if poisson is not None else 0  # the order of each Poisson block D_i (none: one LU)
        # ordered index -> natural index, its inverse, and where A_e's entries lie in je
        self.order, self.position, self.gather = block_layout(order, node_size, poisson)
        self.interval = np.ascontiguousarray(element_interval, dtype=np.int64)
        is_first = np.zeros(n_elements, dtype=np.bool_)
        is_first[interval_first_element[1:]] = True
        self.first = is_first if s_rows is not None else np.zeros(n_elements, dtype=np.bool_)
        p1 = len(interval_first_element)
        if s_rows is None:
            s_rows = (np.zeros((p1, 2, self.m)), np.zeros((p1, 2, node_size)))
        self.s_own, self.s_last = (np.ascontiguousarray(s) for s in s_rows)
        self.s_values = np.zeros((p1, 2))
        self.dense = dense_pattern(self.m, self.poisson, node_size, self.b_first)
        self.restart()
        self.carry = None  # element lo-1's slot-k rows: (je (15, k+1, 15), je_ext (15, 2) or None)
        self.pending: list[tuple[NDArray, NDArray, NDArray]] = []  # single entries (impulse terms)

    @classmethod
    def for_mesh(cls, mesh, s_rows=None) -> BlockSweep:
        """The sweep of a :class:`statetime.fem.mesh.TemporalMesh` (its stride and node size)."""
        return cls(mesh.stride, mesh.n_elements, mesh.element_interval, mesh.interval_first_element, s_rows=s_rows,
                   node_size=mesh.node_size, shared_rows=mesh.shared_rows, poisson=mesh.poisson_blocks)  # fmt: skip

    def restart(self) -> None:
        """Zero the recurrence state, to sweep the same (joined) chunks again for another
        right-hand side."""
        self.state = np.zeros(self.m)  # U_{-1}: node 0 is prescribed, its increment is zero
        self.last_node = np.zeros(self.node_size)
        self.s_values[:] = 0.0

    def add_entries(self, rows: NDArray, cols: NDArray, values: NDArray) -> None:
        """Single entries in global (row, column) indices; added when their chunk is prepared.
        Call before preparing any chunk."""
        rows, cols, values = np.ravel(rows), np.ravel(cols), np.ravel(values)
        by_row = np.argsort(rows, kind="stable")  # sorted, so that each chunk finds its own by bisection
        self.pending.append((rows[by_row], cols[by_row], values[by_row]))

    def prepare(self, lo: int, je: NDArray, je_ext: NDArray | None) -> PreparedChunk:
        """Blocks of groups lo .. lo + n - 1 from their element Jacobians ``je``
        (n, k+1, 15, k+1, 15) and expansion columns ``je_ext`` (n, k+1, 15, 2) or None, with
        the diagonal blocks factored. Independent of the other chunks (the rows that the
        previous chunk's last element adds are joined in :meth:`sweep`), so chunks can be
        prepared in parallel threads."""
        k, m, ns = self.k, self.m, self.node_size
        n = je.shape[0]
        hi = lo + n
        a, b = np.empty((n, m, m)), np.empty((n, m, m))
        c, e_own, e_prev = np.empty((n, ns, ns)), np.empty((n, m, 2)), np.empty((n, ns, 2))
        has_ext = je_ext is not None
        _split(np.ascontiguousarray(je).reshape(n, -1), je_ext if has_ext else np.zeros((1, 1, 1, 1)), has_ext,
               self.interval[lo:hi], self.gather, a, b, c, e_own, e_prev)  # fmt: skip
        first = self.first[lo:hi]
        self._add_pending(lo, hi, a, b)
        a_first = a[first]  # a copy, before factoring: one block per interval opened in this chunk
        piv = np.empty((n, m), dtype=np.int64)
        ok = np.empty(n, dtype=np.bool_)
        factor_blocks(a, piv, ok, self.poisson)
        if not np.all(ok | first):
            raise ZeroDivisionError("singular diagonal block")
        tail = (je[-1, k].copy(), None if je_ext is None else je_ext[-1, k].copy())
        blocks = ChunkBlocks(a, piv, self.order, self.poisson, self.b_first, a_first, b, c, e_own, e_prev, self.dense)
        return PreparedChunk(lo=lo, blocks=blocks, tail=tail)

    def sparsify(self, chunk: PreparedChunk) -> PreparedChunk:
        """The chunk, swept from now on over the columns where its blocks can be non-zero
        (:data:`Pattern`), for a chunk that will be swept again (a kept Jacobian: a march window's
        chord steps). Called after its first sweep, so that B includes the rows joined to it. A
        chunk swept once is swept over every column: finding its pattern costs a pass over its blocks,
        about what the products it saves cost."""
        if not chunk.joined:
            raise ValueError("a chunk's pattern is taken after its first sweep, which joins the rows before it")
        m, blocks = self.m, chunk.blocks
        a_count, a_cols = np.empty(m, dtype=np.int64), np.empty((m, m), dtype=np.int64)
        b_count, b_cols = np.empty(m, dtype=np.int64), np.empty((m, m), dtype=np.int64)
        _off_diagonal_pattern(blocks.lu, self.poisson, a_count, a_cols)
        _coupling_pattern(blocks.b, self.b_first, self.node_size, b_count, b_cols)
        pattern = Pattern(a_count, a_cols, b_count, b_cols, self.dense.dense_count, self.dense.dense_cols)
        return dataclasses.replace(chunk, blocks=blocks._replace(pattern=pattern))

    def join(self, chunk: PreparedChunk) -> PreparedChunk:
        """Add to a prepared chunk's first group the rows that the previous chunk's last
        element contributes (chunks strictly in time order; once per chunk)."""
        if chunk.joined:
            return chunk
        lo, b, c, e_prev = chunk.lo, chunk.blocks.b, chunk.blocks.c, chunk.blocks.e_prev
        if self.carry is not None:  # rows of group lo that the previous chunk's last element adds
            carry_je, carry_ext = self.carry
            b[0, : self.node_size] += carry_je[:, 1:, :].reshape(self.node_size, self.m)
            c[0] = carry_je[:, 0, :]
            if carry_ext is not None and self.interval[lo - 1] > 0:
                e_prev[0] = carry_ext
        self.carry = chunk.tail
        chunk.joined = True
        return chunk

    def _coupling(self, chunk: PreparedChunk) -> Coupling:
        groups = slice(chunk.lo, chunk.lo + chunk.n)
        return Coupling(self.first[groups], self.s_own, self.s_last, self.interval[groups])

    def sweep(self, chunk: PreparedChunk, rhs: NDArray) -> NDArray:
        """Solve a prepared chunk (chunks strictly in time order) for its right-hand side
        ``rhs`` (n, 15k); returns its solution (n, 15k). The recurrence state (``state``,
        ``last_node``, ``s_values``) carries over from the previous chunk."""
        self.join(chunk)
        recurrence = Recurrence(self.state, self.last_node, self.s_values)
        return sweep_recurrence(chunk.blocks, self._coupling(chunk), np.ascontiguousarray(rhs), recurrence)

    def sweep_columns(self, chunk: PreparedChunk, rhs: NDArray, state: NDArray, last_node: NDArray,
                      s_values: NDArray) -> None:  # fmt: skip
        """The recurrence over a prepared chunk for many columns (:func:`_sweep_columns`):
        ``state`` (m, R), ``last_node`` (15, R), ``s_values`` (P + 1, 2, R) in place."""
        self.join(chunk)
        _sweep_columns(chunk.blocks, self._coupling(chunk), np.ascontiguousarray(rhs),
                       Recurrence(state, last_node, s_values))  # fmt: skip

    def element_maps(self, chunk: PreparedChunk, rhs: NDArray) -> tuple[NDArray, NDArray]:
        """Each element's step as an affine map of the interface (:func:`_element_maps`):
        (maps (n, n_z, n_z), offsets (n, n_z)), n_z = 15 k + 17 (cG) or 18 (k + 2) + 2 (dG).
        Chunks strictly in time order (each is joined to the one before)."""
        self.join(chunk)
        n, m, ns = chunk.n, self.m, self.node_size
        nz = m + ns + 2
        first = self.first[chunk.lo : chunk.lo + n]
        opened_before = (np.cumsum(first) - first).astype(np.int64)
        maps, offsets = np.empty((n, nz, nz)), np.empty((n, nz))
        _element_maps(chunk.blocks, self._coupling(chunk), np.ascontiguousarray(rhs), opened_before, maps, offsets)
        return maps, offsets

    def _add_pending(self, lo: int, hi: int, a: NDArray, b: NDArray) -> None:
        """Add the single entries whose rows fall in groups lo .. hi - 1 into A (ordered) or B (reads
        the entries only: chunks may be prepared in parallel)."""
        m = self.m
        for rows, cols, values in self.pending:
            inside = slice(*np.searchsorted(rows, [lo * m, hi * m]))
            rows, cols, values = rows[inside], cols[inside], values[inside]
            if not len(rows):
                continue
            if not _add_entries(a, b, lo, rows, cols, values, self.position, self.node_size):
                raise ValueError(
                    "an entry outside the diagonal and first sub-diagonal blocks, or in a row of "
                    "B past its first node on a column before its last (the sweep reads neither)"
                )
