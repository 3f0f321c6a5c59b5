"""Reference-element tables on [0, 1]: Lagrange shape functions on equally spaced nodes and
Legendre test polynomials (the ``galerkin`` kinematics tests), at the Gauss points of
:mod:`statetime.quadrature`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre
from numpy.typing import NDArray

from statetime.quadrature import gauss_legendre


def lagrange(order: int, xi: NDArray) -> tuple[NDArray, NDArray]:
    """Lagrange shape functions of degree ``order`` on nodes a / order, a = 0..order.

    Returns values and d/dxi at ``xi``, each of shape (len(xi), order + 1).
    """
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    nodes = np.linspace(0.0, 1.0, order + 1)
    values = np.ones((len(xi), order + 1))
    derivs = np.zeros((len(xi), order + 1))
    for a in range(order + 1):
        others = [b for b in range(order + 1) if b != a]
        denom = np.prod([nodes[a] - nodes[b] for b in others])
        factors = np.stack([xi - nodes[b] for b in others], axis=1)
        values[:, a] = np.prod(factors, axis=1) / denom
        for skip in range(len(others)):
            derivs[:, a] += np.prod(np.delete(factors, skip, axis=1), axis=1) / denom
    return values, derivs


def nodal_basis(nodes: NDArray, xi: NDArray, derivative: int = 0) -> NDArray:
    """The Lagrange basis on ``nodes`` (on [0, 1]) or its ``derivative``-th d/dxi at ``xi`` (any shape):
    shape (*xi.shape, len(nodes)). From the monomial coefficients (the degrees here are at most 3)."""
    nodes, xi = np.asarray(nodes, dtype=float), np.asarray(xi, dtype=float)
    n = len(nodes)
    coefficients = np.linalg.inv(np.vander(nodes, n, increasing=True))  # row p: the xi^p coefficient of each
    powers = np.arange(n)
    factor = np.ones(n)
    for d in range(derivative):
        factor = factor * np.maximum(powers - d, 0)
    exponent = np.maximum(powers - derivative, 0)
    monomials = factor * xi[..., None] ** exponent  # (..., n)
    return monomials @ coefficients


def legendre_tests(order: int, xi: NDArray) -> NDArray:
    """P_j(2 xi - 1), j = 0..order-1, shape (len(xi), order): the discontinuous degree
    k - 1 test space of the ``galerkin`` Poisson equation."""
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    return np.stack([legendre.legval(2 * xi - 1, np.eye(order)[j]) for j in range(order)], axis=1)


@dataclass(frozen=True)
class ElementTables:
    """Tables at the quadrature points of one element of degree ``order``.

    weights (G,); psi, dpsi (G, k+1) - shape functions and d/dxi; tests (G, k+1) - the
    Poisson test functions in the same slots as psi (``galerkin``: Legendre P_0..P_k-1 in
    slots 0..k-1, slot k zero; ``paper``: psi itself); dpsi_start (k+1,) - d psi / dxi at
    xi = 0; stiff (k+1, k+1) = INT psi_a' psi_b' and mass_t (k+1, k+1) = INT tau_a psi_b' on
    the reference element (the h-independent parts of the Newton, Euler and Poisson blocks).
    """

    order: int
    weights: NDArray
    psi: NDArray
    dpsi: NDArray
    tests: NDArray
    dpsi_start: NDArray
    stiff: NDArray
    mass_t: NDArray


def element_tables(order: int, points: int, kinematics: str) -> ElementTables:
    xi, w = gauss_legendre(points)
    psi, dpsi = lagrange(order, xi)
    if kinematics == "galerkin":
        tests = np.zeros_like(psi)
        tests[:, :order] = legendre_tests(order, xi)
    else:
        tests = psi.copy()
    _, d0 = lagrange(order, np.array([0.0]))
    stiff, mass_t = (w[:, None] * dpsi).T @ dpsi, (w[:, None] * tests).T @ dpsi
    return ElementTables(order=order, weights=w, psi=psi, dpsi=dpsi, tests=tests, dpsi_start=d0[0], stiff=stiff,
                         mass_t=mass_t)  # fmt: skip
