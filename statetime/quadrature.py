"""Gauss-Legendre quadrature on [0, 1] and the point-count rule of the state-time
discretisation (formulation.md, section 3). Shared physics and the discretisation both use
it, so it lives below both."""

from __future__ import annotations

from numpy.polynomial import legendre
from numpy.typing import NDArray


def gauss_legendre(n: int) -> tuple[NDArray, NDArray]:
    """n-point Gauss-Legendre rule on [0, 1]: points (n,), weights (n,) summing to 1.
    Exact for polynomials of degree 2n - 1."""
    x, w = legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def minimum_points(order: int) -> int:
    """ceil((3k + 1) / 2): the fewest Gauss points that integrate the polynomial terms of a
    degree-k element exactly: the highest-degree integrand, C [q' x] against a degree-k test
    (the ``paper`` kinematics), has degree 3k, and n points integrate degree 2n - 1."""
    return -(-(3 * order + 1) // 2)


def default_points(order: int) -> int:
    """minimum_points(k) + 1: the polynomial terms exactly, one more point for the
    (non-polynomial) aerodynamic terms."""
    return minimum_points(order) + 1
