"""Discontinuous Galerkin in time (``[statetime] formulation = "dg"``): what every dG discretisation
shares, the node layout (node 0, then each element's own k + 1 nodes a / k, the last on its end
boundary), the own nodes' Lagrange basis, the orders, the amplitude error per element and the
verification levels. The rigid body's dG (:mod:`statetime.fem.rigid_body.dg`) and the generic
first-order dG (:mod:`statetime.fem.first_order`) add their kernels and their reading of a nodal solution.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from statetime.fem.basis import lagrange
from statetime.fem.formulation import Formulation

# dG(k) in time advances y' = z y by the subdiagonal Pade approximant R_k,k+1 (at the element ends
# it is Radau IIA), error k! (k+1)! / ((2k+1)! (2k+2)!) z^(2k+2): for a rotation a real factor, so the
# leading error is a loss of amplitude (dG damps an unresolved precession) and the phase follows at
# the next order. The same sum over the elements as cG's phase error estimates it (relative amplitude,
# against the same statetime.models.rigid_body.checks.MAX_PHASE_ERROR).
DG_ORDERS = (0, 1, 2, 3, 4)
DG_PADE_ERROR = {k: math.factorial(k) * math.factorial(k + 1) / (math.factorial(2 * k + 1) * math.factorial(2 * k + 2))
                 for k in DG_ORDERS}  # fmt: skip


def node_positions(order: int) -> NDArray:
    """Where a dG element's own k + 1 nodes sit on [0, 1]: a / k, a = 0..k (k = 0: the end, 1),
    so that the last is the element's end value, the next element's upwind value."""
    return np.linspace(0.0, 1.0, order + 1) if order else np.ones(1)


def basis(order: int, xi: NDArray) -> tuple[NDArray, NDArray]:
    """The own nodes' Lagrange basis of a degree-``order`` dG element at ``xi``: values and d/dxi,
    each (len(xi), k + 1) (:func:`node_positions`; k = 0: 1 and 0)."""
    if order == 0:
        xi = np.atleast_1d(xi)
        return np.ones((len(xi), 1)), np.zeros((len(xi), 1))
    return lagrange(order, xi)


class DGFamily(Formulation):
    """dG(k), k = 0-4, upwind: orders 2k + 1 at the element ends, k + 1 between them; the capabilities
    every dG discretisation shares."""

    name = "dg"
    label = "dG"
    title = "discontinuous Galerkin"
    orders = DG_ORDERS
    error_constants = DG_PADE_ERROR
    error_kind = "amplitude error (dG damping)"
    verify_levels = {0: [64, 128, 256, 512], 1: [4, 8, 16, 32], 2: [2, 4, 8, 16], 3: [1, 2, 4, 8], 4: [1, 2, 3]}
    verify_quick_levels = {0: [128, 256, 512], 1: [8, 16, 32], 2: [2, 4, 8], 3: [1, 2, 4], 4: [1, 2, 3]}
    verify_where = ("nodes", "interior")

    @classmethod
    def stride(cls, order: int) -> int:
        return order + 1

    @classmethod
    def error_power(cls, order: int) -> int:
        return 2 * order + 2

    @classmethod
    def verify_label(cls, sweep) -> str:
        return f"dG k={sweep.order} {sweep.where}"

    @classmethod
    def expected_order(cls, sweep, quantity: str) -> float | None:
        """2k + 1 at the nodes (the element ends), k + 1 between them."""
        return 2.0 * sweep.order + 1.0 if sweep.where == "nodes" else sweep.order + 1.0

    def node_times(self, boundaries: NDArray, lengths: NDArray, order: int) -> NDArray:
        """Node 0, then each element's own k + 1 nodes (:func:`node_positions`), its end node on the boundary."""
        own_times = boundaries[:-1, None] + lengths[:, None] * node_positions(order)
        own_times[:, -1] = boundaries[1:]  # the end nodes on the boundaries exactly (pulse times compare equal)
        return np.concatenate(([boundaries[0]], own_times.ravel()))
