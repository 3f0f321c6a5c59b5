"""Element residuals and exact element Jacobians: one compiled loop over elements.

Per element e and local test slot a (docs/formulation.md, section 3), with tests psi_a for
Newton and Euler and the Poisson tests tau_a (Legendre or psi, see ``basis``):

    Rx[a] = - m INT x' psi_a' - INT (C F_D + m g_N) psi_a
    Rq[a] = - INT I q' psi_a' + INT (q' x (I q' + I1 s d1) - M_D) psi_a
    RC[a] =   INT (C' - C [q' x]) tau_a

The Jacobian is analytic: pointwise derivatives of the integrands with respect to
(x', q', C, C') at the Gauss points, chained to the nodal unknowns by the shape functions.
Arrays are element-first: ``Re[e, a, 15]``, ``Je[e, a, 15, b, 15]``; the 15 slots are the
named fields of :mod:`statetime.models.rigid_body.state` (rows: Newton at X, Euler at Q, Poisson at C).
The kernels do not know how their blocks are stored: that is the assembly's business.

The kernel (numba, ``nogil``) integrates residual and Jacobian element by element, so that no
(n, G, ...) temporaries are built and nothing is scattered into the blocks' sparse structure: the
Gauss-point terms are the one point law's (:mod:`statetime.fem.rigid_body.gauss`, specialised for this layout:
the fields interpolated at each Gauss point, the loads of :func:`statetime.models.rigid_body.aero.loads_at`,
the law and its derivatives), the linear stiffness and C' terms are added here from the element
tables. Per element (k = 2, one thread) about 3.5 us for residual and Jacobian, 0.9 us for the
residual alone.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.fem import chord
from statetime.fem.rigid_body.gauss import (
    GENERATORS,
    KernelTables,
    Layout,
    gauss_point_integrator,
    point_inputs,
)
from statetime.models.rigid_body.aero import AeroModel
from statetime.models.rigid_body.state import NODE_SIZE, C, Q, X

X0, Q0, C0 = (
    X.start,
    Q.start,
    C.start,
)  # the first slot of each field (statetime.models.rigid_body.state), for the compiled loops

# cG's layout: Newton at X, Euler at Q, Poisson at C; v = x', w = q' (and C') at the points; own nodes 0..k
LAYOUT = Layout(newton=X0, euler=Q0, poisson=C0, kinematics=-1, velocity=X0, rate=Q0, own=0,
                rates_are_derivatives=True, clears=True)  # fmt: skip
# the kernel: every term of cG's element equations is the integrator's (its linear ones from the exact
# matrices of the second-order form)
_residual_kernel, _jacobian_kernel = gauss_point_integrator(LAYOUT, False), gauss_point_integrator(LAYOUT, True)


@numba.njit(cache=True, nogil=True)
def residual_kernel(args, ye, re):  # pragma: no cover - compiled
    """The residual re (n, k+1, 15) of n elements from their nodal values ye (n, k+1, 15): the compiled
    form of :func:`element_terms` (its :data:`statetime.fem.formulation.ElementKernel`); ``args`` is
    :func:`kernel_arguments`' (tables, craft, aero, lengths (n,))."""
    tables, craft, aero, lengths = args
    _residual_kernel(tables, craft, aero, ye, lengths, re, np.empty((1, 1, 1, 1, 1)), np.empty((1, 1, 1, 1)))


@numba.njit(cache=True, nogil=True)
def window_residual(rows, u, out):  # pragma: no cover - compiled
    """:func:`statetime.fem.chord.window_residual` on :func:`residual_kernel` (its cached specialisation)."""
    chord.window_residual(residual_kernel, rows, u, out)


@numba.njit(cache=True, nogil=True)
def chord_steps(rows, chunks, kept, scales, start, history, tests):  # pragma: no cover - compiled
    """:func:`statetime.fem.chord.chord_steps` on :func:`residual_kernel` (its cached specialisation)."""
    return chord.chord_steps(residual_kernel, rows, chunks, kept, scales, start, history, tests)


def kernel_arguments(problem, model: AeroModel, lengths: NDArray, points: NDArray | None) -> tuple:
    """What :func:`residual_kernel` takes besides the nodal values, for elements of ``lengths`` (n,) s."""
    tb = problem.tables
    tables = KernelTables(tb.weights, tb.psi, tb.dpsi, tb.tests, tb.stiff, tb.mass_t, GENERATORS)
    craft, aero = point_inputs(problem, model, points)
    return tables, craft, aero, np.ascontiguousarray(lengths, dtype=float)


def element_terms(problem, model: AeroModel, ye: NDArray, lengths: NDArray, points: NDArray | None, *,
                  jacobian: bool):  # fmt: skip
    """Residual (and Jacobian) contributions of a batch of elements.

    Parameters
    ----------
    problem : Problem
    model : AeroModel - at the current continuation scale.
    ye : ndarray, shape (n, k+1, 15) - nodal values of the elements.
    lengths : ndarray, shape (n,) - element lengths, s.
    points : ndarray, shape (n, POINT_SIZE), or None - sliding expansion point per element.
    jacobian : also return the element Jacobian and the expansion-point columns.

    Returns
    -------
    re : (n, k+1, 15); je : (n, k+1, 15, k+1, 15) or None;
    je_ext : (n, k+1, 15, 2) or None - d re / d (V_h, c_h) for the sliding model.
    """
    tb = problem.tables
    sliding = model.sliding_active
    ye = np.ascontiguousarray(ye, dtype=float)
    n, k1 = ye.shape[0], tb.order + 1
    re = np.empty((n, k1, NODE_SIZE))
    je = np.empty((n, k1, NODE_SIZE, k1, NODE_SIZE) if jacobian else (1, 1, 1, 1, 1))
    je_ext = np.empty((n, k1, NODE_SIZE, 2) if jacobian and sliding else (1, 1, 1, 1))
    tables, craft, aero, lengths = kernel_arguments(problem, model, lengths, points)
    kernel = _jacobian_kernel if jacobian else _residual_kernel
    kernel(tables, craft, aero, ye, lengths, re, je, je_ext)
    if not jacobian:
        return re, None, None
    return re, je, je_ext if sliding else None
