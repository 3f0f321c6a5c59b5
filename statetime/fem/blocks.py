"""The Newton system as element blocks, solved by block forward substitution (scale.md, 2).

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
carries the last element's slot-k rows and the recurrence state to the next chunk.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.state import NODE_SIZE

# The sweep is a sequential recurrence over every element (135,360 at the paper's size): a
# Python loop of NumPy calls costs ~5 us per element in call overhead alone. So the recurrence
# is compiled, and the diagonal blocks (which do not depend on it) are factored beforehand, in
# the threads that run the element kernels; the loop itself only does two triangular solves.


@numba.njit(cache=True, nogil=True)
def _lu_inplace(a, piv):  # pragma: no cover
    """LU factorisation with partial pivoting of one small dense block, in place (LAPACK's
    getrf layout: unit lower L below the diagonal, U on and above; row swaps in ``piv``).
    Returns False for an exactly singular block."""
    m = a.shape[0]
    for col in range(m):
        pivot = col
        best = abs(a[col, col])
        for row in range(col + 1, m):
            if abs(a[row, col]) > best:
                best, pivot = abs(a[row, col]), row
        piv[col] = pivot
        if best == 0.0:
            return False
        if pivot != col:
            for j in range(m):
                a[col, j], a[pivot, j] = a[pivot, j], a[col, j]
        inv = 1.0 / a[col, col]
        for row in range(col + 1, m):
            f = a[row, col] * inv
            a[row, col] = f
            for j in range(col + 1, m):
                a[row, j] -= f * a[col, j]
    return True


@numba.njit(cache=True, nogil=True)
def factor_blocks(a, piv, ok):  # pragma: no cover
    """Factor every block a[e] (n, m, m) in place; pivots into piv (n, m); ok[e] False for
    an exactly singular block. Releases the GIL: runs beside the kernels in other threads."""
    for e in range(a.shape[0]):
        ok[e] = _lu_inplace(a[e], piv[e])


@numba.njit(cache=True, nogil=True)
def _lu_solve(lu, piv, b):  # pragma: no cover
    """x with (P L U) x = b for a block factored by :func:`_lu_inplace`."""
    m = b.shape[0]
    x = b.copy()
    for i in range(m):
        p = piv[i]
        if p != i:
            x[i], x[p] = x[p], x[i]
    for i in range(m):
        acc = x[i]
        for j in range(i):
            acc -= lu[i, j] * x[j]
        x[i] = acc
    for i in range(m - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, m):
            acc -= lu[i, j] * x[j]
        x[i] = acc / lu[i, i]
    return x


@numba.njit(cache=True, nogil=True)
def _sweep(
    lu, piv, a_first, b, c, rhs, e_own, e_prev, first, s_own, s_last, interval, state, last_node, s_values
):  # pragma: no cover
    """Block forward substitution over one chunk (compiled; arrays as in :class:`BlockSweep`).

    ``lu``/``piv``: the factored diagonal blocks; ``a_first`` the unfactored blocks of the
    elements that open a sliding interval (their block gains E S first; zeros elsewhere).
    ``state`` (m,) is U_{lo-1} on entry and U_{hi-1} on exit; ``last_node`` (15,) the last
    node of U_{lo-2} likewise; ``s_values`` (P + 1, 2) the expansion-point increments of the
    intervals, filled as their first elements are solved. Returns the solution (n, m), or
    raises ZeroDivisionError for a singular block.
    """
    n, m = rhs.shape
    out = np.empty((n, m))
    work_piv = np.empty(m, dtype=piv.dtype)
    for e in range(n):
        j = interval[e]
        rhs_e = rhs[e] - b[e] @ state
        rhs_e[:NODE_SIZE] -= c[e] @ last_node
        if first[e]:  # first element of interval j >= 1: s_j depends on U_e itself
            a_e = a_first[e] + e_own[e] @ s_own[j]
            if not _lu_inplace(a_e, work_piv):
                raise ZeroDivisionError("singular diagonal block")
            rhs_e -= e_own[e] @ (s_last[j] @ state[m - NODE_SIZE :])
            rhs_e[:NODE_SIZE] -= e_prev[e] @ s_values[j - 1]  # the pulse node's row: interval j - 1
            x = _lu_solve(a_e, work_piv, rhs_e)
            s_values[j] = s_own[j] @ x + s_last[j] @ state[m - NODE_SIZE :]
        else:
            rhs_e -= e_own[e] @ s_values[j]
            rhs_e[:NODE_SIZE] -= e_prev[e] @ s_values[j]
            x = _lu_solve(lu[e], piv[e], rhs_e)
        last_node[:] = state[m - NODE_SIZE :]
        state[:] = x
        out[e] = x
    return out


@numba.njit(cache=True, nogil=True)
def _lu_solve_columns(lu, piv, b):  # pragma: no cover
    """X with (P L U) X = B for many columns, B (m, R)."""
    m, r = b.shape
    x = b.copy()
    for i in range(m):
        p = piv[i]
        if p != i:
            for col in range(r):
                x[i, col], x[p, col] = x[p, col], x[i, col]
    for i in range(m):
        for j in range(i):
            f = lu[i, j]
            if f != 0.0:
                for col in range(r):
                    x[i, col] -= f * x[j, col]
    for i in range(m - 1, -1, -1):
        for j in range(i + 1, m):
            f = lu[i, j]
            if f != 0.0:
                for col in range(r):
                    x[i, col] -= f * x[j, col]
        inv = 1.0 / lu[i, i]
        for col in range(r):
            x[i, col] *= inv
    return x


@numba.njit(cache=True, nogil=True)
def _sweep_columns(
    lu, piv, a_first, b, c, rhs, e_own, e_prev, first, s_own, s_last, interval, state, last_node, s_values
):  # pragma: no cover
    """The recurrence of :func:`_sweep` carried for R columns at once, without keeping the
    solution: ``state`` (m, R), ``last_node`` (15, R) and ``s_values`` (P + 1, 2, R) are
    updated in place; ``rhs`` (n, m) enters column 0 only (the other columns carry the
    response to unit interface values: the propagator of a time slab)."""
    n, m = rhs.shape
    r = state.shape[1]
    work_piv = np.empty(m, dtype=piv.dtype)
    for e in range(n):
        j = interval[e]
        rhs_e = -(b[e] @ state)
        rhs_e[:, 0] += rhs[e]
        rhs_e[:NODE_SIZE] -= c[e] @ last_node
        tail = np.ascontiguousarray(state[m - NODE_SIZE :])
        if first[e]:
            a_e = a_first[e] + e_own[e] @ s_own[j]
            if not _lu_inplace(a_e, work_piv):
                raise ZeroDivisionError("singular diagonal block")
            rhs_e -= e_own[e] @ (s_last[j] @ tail)
            rhs_e[:NODE_SIZE] -= e_prev[e] @ np.ascontiguousarray(s_values[j - 1])
            x = _lu_solve_columns(a_e, work_piv, rhs_e)
            s_values[j] = s_own[j] @ x + s_last[j] @ tail
        else:
            sj = np.ascontiguousarray(s_values[j])
            rhs_e -= e_own[e] @ sj
            rhs_e[:NODE_SIZE] -= e_prev[e] @ sj
            x = _lu_solve_columns(lu[e], piv[e], rhs_e)
        last_node[:] = tail
        state[:] = x
    return r


class BlockSweep:
    """Receives element Jacobians chunk by chunk (in time order) and sweeps each chunk.

    Parameters
    ----------
    order : int - k.
    n_elements : int.
    element_interval : ndarray of int (n_e,) - inter-pulse interval of each element.
    interval_first_element : ndarray of int (P + 1,).
    s_rows : tuple (s_own (P+1, 2, m), s_last (P+1, 2, 15)) or None - the sliding model's
        S_j split into its action on U_{e0} and on the last node of U_{e0-1}.
    """

    def __init__(self, order: int, n_elements: int, element_interval: NDArray, interval_first_element: NDArray,
                 s_rows=None) -> None:  # fmt: skip
        self.k, self.n_elements = order, n_elements
        self.m = NODE_SIZE * order
        self.interval = np.ascontiguousarray(element_interval, dtype=np.int64)
        is_first = np.zeros(n_elements, dtype=np.bool_)
        is_first[interval_first_element[1:]] = True
        self.first = is_first if s_rows is not None else np.zeros(n_elements, dtype=np.bool_)
        p1 = len(interval_first_element)
        if s_rows is None:
            s_rows = (np.zeros((p1, 2, self.m)), np.zeros((p1, 2, NODE_SIZE)))
        self.s_own, self.s_last = (np.ascontiguousarray(s) for s in s_rows)
        self.state = np.zeros(self.m)  # U_{-1}: node 0 is prescribed, its increment is zero
        self.last_node = np.zeros(NODE_SIZE)
        self.s_values = np.zeros((p1, 2))
        self.carry = None  # element lo-1's slot-k rows: (je (15, k+1, 15), je_ext (15, 2) or None)
        self.pending: list[tuple[NDArray, NDArray, NDArray]] = []  # single entries (impulse terms)

    def add_entries(self, rows: NDArray, cols: NDArray, values: NDArray) -> None:
        """Single entries in global (row, column) indices; added when their chunk is prepared.
        Call before preparing any chunk."""
        self.pending.append((np.ravel(rows), np.ravel(cols), np.ravel(values)))

    def prepare(self, lo: int, je: NDArray, je_ext: NDArray | None) -> dict:
        """Blocks of groups lo .. lo + n - 1 from their element Jacobians ``je``
        (n, k+1, 15, k+1, 15) and expansion columns ``je_ext`` (n, k+1, 15, 2) or None, with
        the diagonal blocks factored. Independent of the other chunks (the rows that the
        previous chunk's last element adds are joined in :meth:`sweep`), so chunks can be
        prepared in parallel threads."""
        k, m = self.k, self.m
        n = je.shape[0]
        hi = lo + n
        a = np.ascontiguousarray(je[:, :k, :, 1:, :].reshape(n, m, m))
        b = np.zeros((n, k, NODE_SIZE, k, NODE_SIZE))
        b[:, :, :, k - 1, :] = je[:, :k, :, 0, :]
        c = np.zeros((n, NODE_SIZE, NODE_SIZE))
        b[1:, 0] += je[:-1, k, :, 1:, :]
        c[1:] = je[:-1, k, :, 0, :]
        e_own = np.zeros((n, m, 2))
        e_prev = np.zeros((n, NODE_SIZE, 2))
        if je_ext is not None:
            e_own[:] = je_ext[:, :k].reshape(n, m, 2)
            e_prev[1:] = je_ext[:-1, k]
            e_own[self.interval[lo:hi] == 0] = 0.0  # interval 0 expands about the fixed initial state
            e_prev[1:][self.interval[lo : hi - 1] == 0] = 0.0
        first = self.first[lo:hi]
        self._add_pending(lo, hi, a, b.reshape(n, m, m))
        a_first = np.zeros((n, m, m))
        a_first[first] = a[first]
        piv = np.empty((n, m), dtype=np.int64)
        ok = np.empty(n, dtype=np.bool_)
        factor_blocks(a, piv, ok)
        if not np.all(ok | first):
            raise ZeroDivisionError("singular diagonal block")
        tail = (je[-1, k].copy(), None if je_ext is None else je_ext[-1, k].copy())
        return {"lo": lo, "lu": a, "piv": piv, "a_first": a_first, "b": b.reshape(n, m, m), "c": c,
                "e_own": e_own, "e_prev": e_prev, "tail": tail}  # fmt: skip

    def join(self, chunk: dict) -> dict:
        """Add to a prepared chunk's first group the rows that the previous chunk's last
        element contributes (chunks strictly in time order; once per chunk)."""
        if chunk.get("joined"):
            return chunk
        lo, b, c, e_prev = chunk["lo"], chunk["b"], chunk["c"], chunk["e_prev"]
        if self.carry is not None:  # rows of group lo that the previous chunk's last element adds
            carry_je, carry_ext = self.carry
            b[0, :NODE_SIZE] += carry_je[:, 1:, :].reshape(NODE_SIZE, self.m)
            c[0] = carry_je[:, 0, :]
            if carry_ext is not None and self.interval[lo - 1] > 0:
                e_prev[0] = carry_ext
        self.carry = chunk["tail"]
        chunk["joined"] = True
        return chunk

    def sweep(self, chunk: dict, rhs: NDArray) -> NDArray:
        """Solve a prepared chunk (chunks strictly in time order) for its right-hand side
        ``rhs`` (n, 15k); returns its solution (n, 15k). The recurrence state (``state``,
        ``last_node``, ``s_values``) carries over from the previous chunk."""
        lo = chunk["lo"]
        hi = lo + len(rhs)
        self.join(chunk)
        return _sweep(chunk["lu"], chunk["piv"], chunk["a_first"], chunk["b"], chunk["c"], np.ascontiguousarray(rhs),
                      chunk["e_own"], chunk["e_prev"], self.first[lo:hi], self.s_own, self.s_last,
                      self.interval[lo:hi], self.state, self.last_node, self.s_values)  # fmt: skip

    def sweep_columns(self, chunk: dict, rhs: NDArray, state: NDArray, last_node: NDArray, s_values: NDArray) -> None:
        """The recurrence over a prepared chunk for many columns (:func:`_sweep_columns`):
        ``state`` (m, R), ``last_node`` (15, R), ``s_values`` (P + 1, 2, R) in place."""
        lo = chunk["lo"]
        hi = lo + len(rhs)
        self.join(chunk)
        _sweep_columns(chunk["lu"], chunk["piv"], chunk["a_first"], chunk["b"], chunk["c"], np.ascontiguousarray(rhs),
                       chunk["e_own"], chunk["e_prev"], self.first[lo:hi], self.s_own, self.s_last,
                       self.interval[lo:hi], state, last_node, s_values)  # fmt: skip

    def _add_pending(self, lo: int, hi: int, a: NDArray, b: NDArray) -> None:
        """Add the single entries whose rows fall in groups lo .. hi - 1 into A or B (reads
        the entries only: chunks may be prepared in parallel)."""
        m = self.m
        for rows, cols, values in self.pending:
            group, col_group = rows // m, cols // m
            here = (group >= lo) & (group < hi)
            own, prev = here & (col_group == group), here & (col_group == group - 1)
            if np.any(here & ~(own | prev)):
                raise ValueError("an entry outside the diagonal and first sub-diagonal blocks")
            np.add.at(a, (group[own] - lo, rows[own] % m, cols[own] % m), values[own])
            np.add.at(b, (group[prev] - lo, rows[prev] % m, cols[prev] % m), values[prev])
