"""Nodal velocities and rates by flux recovery (formulation.md, section 3).

An element's own weak form tested with the shape function of its end node gives

    m v(t_b-) = m INT_e x' psi_b' + INT_e (C F_D + m g_N) psi_b = -Rx_e[k]
    I w(t_b-) = INT_e I q' psi_b' - INT_e (q' x h - M_D) psi_b = -Rq_e[k]

and with the start node m v(t_a+) = Rx_e[0], I w(t_a+) = Rq_e[0]: the element residual
contributions at its end slots, without the natural and impulse terms. These converge as
O(h^2k), like the nodal positions; x' of the interpolant is a whole order k worse.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime.fem import assembly
from statetime.fem.basis import lagrange
from statetime.state import C, Q, X


def boundary_rates(problem, nodal: NDArray, scale: float = 1.0,
                   elements: slice | None = None) -> tuple[NDArray, NDArray, NDArray, NDArray]:  # fmt: skip
    """Recovered one-sided limits at element boundaries.

    ``elements``: recover only these (a time slab's, under MPI); the other rows are NaN.

    Returns
    -------
    v_start, w_start : ndarray, shape (n_e, 3) - v(t_e+) (m/s, N) and omega(t_e+) (rad/s, D)
        at the start of each element.
    v_end, w_end : ndarray, shape (n_e, 3) - v(t_e+1 -) and omega(t_e+1 -) at its end.
    """
    mesh = problem.mesh
    elements = elements or slice(0, mesh.n_elements)
    re = assembly.element_residuals(problem, problem.aero(scale), nodal, elements)
    k = mesh.order
    m, inertia = problem.mass, problem.inertia
    out = np.full((4, mesh.n_elements, 3), np.nan)
    out[:, elements] = re[:, 0, X] / m, re[:, 0, Q] / inertia, -re[:, k, X] / m, -re[:, k, Q] / inertia
    return out[0], out[1], out[2], out[3]


def interpolate(problem, nodal: NDArray, times: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """x, v = x', omega = q' and C of the interpolant at ``times`` (inside elements)."""
    mesh = problem.mesh
    e = np.clip(np.searchsorted(mesh.boundaries, times, side="right") - 1, 0, mesh.n_elements - 1)
    xi = (times - mesh.boundaries[e]) / mesh.lengths[e]
    psi, dpsi = lagrange(mesh.order, xi)
    ye = nodal[mesh.element_nodes[e]]
    vals = np.einsum("nb,nbc->nc", psi, ye)
    ders = np.einsum("nb,nbc->nc", dpsi, ye) / mesh.lengths[e][:, None]
    return vals[:, X], ders[:, X], ders[:, Q], vals[:, C].reshape(-1, 3, 3)
