"""Continuous Galerkin in time (``[statetime] formulation = "cg"``): what every cG discretisation
shares, the node layout's stride (k nodes per element, one shared with the next), the orders, the
rotation error per element and the verification levels. The rigid body's cG
(:mod:`statetime.fem.rigid_body.cg`, the paper's formulation) and the generic first-order cG
(:mod:`statetime.fem.first_order`) add their kernels and their reading of a nodal solution.
"""

from __future__ import annotations

import math

from statetime.fem.formulation import Formulation

# cG(k) in time is Gauss collocation: per element it advances a rotation by the diagonal Pade
# approximant R_kk of exp, with error (k!)^2 / ((2k)! (2k+1)!) z^(2k+1) (z = i Omega h). Summed over
# the elements this estimates the accumulated phase error of the rates: type200-3s 0.085 rad on
# its mesh (rates measured within 4 %), 1.35 rad at 96 elements per interval (60 % off), 22 rad at
# 48 (100 %); above statetime.models.rigid_body.checks.MAX_PHASE_ERROR the rates, and with them the attitude,
# are not resolved.
ORDERS = (1, 2, 3, 4)
PADE_ERROR = {k: math.factorial(k) ** 2 / (math.factorial(2 * k) * math.factorial(2 * k + 1)) for k in ORDERS}


class CGFamily(Formulation):
    """cG(k), k = 1-4: nodal orders 2k; the capabilities every cG discretisation shares."""

    name = "cg"
    label = "cG"
    title = "continuous Galerkin"
    orders = ORDERS
    error_constants = PADE_ERROR
    error_kind = "phase error"
    # levels chosen so that the finest errors stay well above the reference's error floor
    verify_levels = {1: [8, 16, 32, 64], 2: [2, 4, 8, 16], 3: [1, 2, 4, 8], 4: [1, 2, 4]}
    verify_quick_levels = {1: [16, 32, 64], 2: [4, 8, 16], 3: [2, 4, 8], 4: [1, 2, 3]}
    verify_where = ("nodes",)  # between the nodes the interpolant has no order of its own to test

    @classmethod
    def stride(cls, order: int) -> int:
        return order

    @classmethod
    def error_power(cls, order: int) -> int:
        return 2 * order + 1
