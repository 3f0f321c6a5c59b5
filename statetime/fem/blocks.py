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
# Python loop of NumPy calls costs ~5 us per element in call overhead alone, the compiled loop
# ~0.3 us plus the 30 x 30 LAPACK solve. NumPy has no batched LU whose solves can be chained.


@numba.njit(cache=True)
def _sweep(a, b, c, rhs, e_own, e_prev, first, s_own, s_last, interval, state, last_node, s_values):  # pragma: no cover
    """Block forward substitution over one chunk (compiled; arrays as in :class:`BlockSweep`).

    ``state`` (m,) is U_{lo-1} on entry and U_{hi-1} on exit; ``last_node`` (15,) the last
    node of U_{lo-2} likewise; ``s_values`` (P + 1, 2) the expansion-point increments of the
    intervals, filled as their first elements are solved.
    """
    n, m = rhs.shape
    out = np.empty((n, m))
    for e in range(n):
        j = interval[e]
        rhs_e = rhs[e] - b[e] @ state
        rhs_e[:NODE_SIZE] -= c[e] @ last_node
        a_e = a[e]
        if first[e]:  # first element of interval j >= 1: s_j depends on U_e itself
            a_e = a_e + e_own[e] @ s_own[j]
            rhs_e -= e_own[e] @ (s_last[j] @ state[m - NODE_SIZE :])
            rhs_e[:NODE_SIZE] -= e_prev[e] @ s_values[j - 1]  # the pulse node's row: interval j - 1
        else:
            rhs_e -= e_own[e] @ s_values[j]
            rhs_e[:NODE_SIZE] -= e_prev[e] @ s_values[j]
        x = np.linalg.solve(a_e, rhs_e)
        if first[e]:
            s_values[j] = s_own[j] @ x + s_last[j] @ state[m - NODE_SIZE :]
        last_node[:] = state[m - NODE_SIZE :]
        state[:] = x
        out[e] = x
    return out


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
        self.pending: list[tuple[NDArray, NDArray, NDArray]] = []

    def add_entries(self, rows: NDArray, cols: NDArray, values: NDArray) -> None:
        """Single entries in global (row, column) indices; kept until their chunk is swept."""
        self.pending.append((np.ravel(rows), np.ravel(cols), np.ravel(values)))

    def sweep_chunk(self, lo: int, je: NDArray, je_ext: NDArray | None, rhs: NDArray) -> NDArray:
        """Solve the groups lo .. lo + n - 1 given their element Jacobians ``je``
        (n, k+1, 15, k+1, 15), expansion columns ``je_ext`` (n, k+1, 15, 2) or None, and
        their right-hand side ``rhs`` (n, 15k). Returns their solution, (n, 15k)."""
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
        if self.carry is not None:
            carry_je, carry_ext = self.carry
            b[0, 0] += carry_je[:, 1:, :]
            c[0] = carry_je[:, 0, :]
            if carry_ext is not None and self.interval[lo - 1] > 0:
                e_prev[0] = carry_ext
        b = b.reshape(n, m, m)
        self._add_pending(lo, hi, a, b)
        self.carry = (je[-1, k].copy(), None if je_ext is None else je_ext[-1, k].copy())
        return _sweep(a, b, c, np.ascontiguousarray(rhs), e_own, e_prev, self.first[lo:hi], self.s_own,
                      self.s_last, self.interval[lo:hi], self.state, self.last_node, self.s_values)  # fmt: skip

    def _add_pending(self, lo: int, hi: int, a: NDArray, b: NDArray) -> None:
        """Add the single entries whose rows fall in groups lo .. hi - 1 into A or B."""
        m = self.m
        keep = []
        for rows, cols, values in self.pending:
            group, col_group = rows // m, cols // m
            here = (group >= lo) & (group < hi)
            own, prev = here & (col_group == group), here & (col_group == group - 1)
            if np.any(here & ~(own | prev)):
                raise ValueError("an entry outside the diagonal and first sub-diagonal blocks")
            np.add.at(a, (group[own] - lo, rows[own] % m, cols[own] % m), values[own])
            np.add.at(b, (group[prev] - lo, rows[prev] % m, cols[prev] % m), values[prev])
            if np.any(~here):
                keep.append((rows[~here], cols[~here], values[~here]))
        self.pending = keep
