"""The rigid body's march windows in compiled code: the march's state, a window's closed-form guess and the
pulse at its end, the parts of :func:`statetime.fem.chord.window_run` that the cG and dG formulations share
(each adds its kernel's arguments for a window, its natural terms and its reading of the window's end).

The march's state is one array (21,): x (m, N), v (m/s, N), q (rad), omega (rad/s, D) and C row-major
(:data:`statetime.models.rigid_body.state.WINDOW_START`), so that the compiled run and the Python path carry
the same values. The Python path takes these same compiled functions
(:meth:`statetime.fem.rigid_body.formulation.RigidFormulation.window_guess`, ``window_end``): both give a
window the same guess and the same start state, to the last bit.
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np
from numpy.typing import NDArray

from statetime.models.rigid_body.analytic import axisymmetric_motion
from statetime.models.rigid_body.pulses import impulse_in_n
from statetime.models.rigid_body.state import S_C, S_Q, S_V, S_W, S_X

# the first slot of each field of the march's state, for the compiled functions
SX, SV, SQ, SW, SC = S_X.start, S_V.start, S_Q.start, S_W.start, S_C.start

# What the compiled guess and pulse read of the body: gravity (3,) m/s^2 in N, the principal inertia (3,)
# kg m^2, the spin rate (rad/s), the mass (kg), and the pulses' impulses G, H (P, 3) in D components
Motion = namedtuple("Motion", "gravity inertia spin_rate mass linear_impulse angular_impulse")
# Where a nodal layout holds x, v, q, omega and C (their first slots; -1: not in it)
Slots = namedtuple("Slots", "x v q w c")


def march_state(x: NDArray, v: NDArray, q: NDArray, w: NDArray, dcm: NDArray) -> NDArray:
    """The march's state (21,) from x, v, q, omega (3,) and C (3, 3)."""
    return np.concatenate((x, v, q, w, np.ravel(dcm))).astype(float)


def unpack(state: NDArray) -> tuple[NDArray, ...]:
    """x, v, q, omega (3,) and C (3, 3) of a march state (21,) (views)."""
    return state[S_X], state[S_V], state[S_Q], state[S_W], state[S_C].reshape(3, 3)


def motion_of(problem) -> Motion:
    """The :data:`Motion` of a rigid-body problem."""

    def array(a):
        return np.ascontiguousarray(a, dtype=float)

    impulses = (array(problem.linear_impulse).reshape(-1, 3), array(problem.angular_impulse).reshape(-1, 3))
    return Motion(array(problem.gravity), array(problem.inertia), float(problem.spin_rate), float(problem.mass),
                  *impulses)  # fmt: skip


def axisymmetric(problem) -> bool:
    """Whether the compiled closed form applies (I2 = I3; a triaxial body's closed form is elliptic)."""
    return bool(problem.inertia[1] == problem.inertia[2])


@numba.njit(cache=True, nogil=True)
def free_motion_nodes(motion, slots, state, tau, out):  # pragma: no cover - compiled
    """A window's closed-form guess (gravity and pulses, no aerodynamics) from the march ``state`` (21,) at
    its start: the axisymmetric body's motion
    (:func:`statetime.models.rigid_body.analytic.axisymmetric_motion`, :func:`free_motion`'s) at the node times
    ``tau`` (n,) s after the start, written into ``out`` (n, n_s) at the layout's ``slots``."""
    c_s = np.ascontiguousarray(state[SC : SC + 9]).reshape((3, 3))
    x, v, q, omega, dcm = axisymmetric_motion(tau, state[SX : SX + 3], state[SV : SV + 3], state[SQ : SQ + 3],
                                              state[SW : SW + 3], c_s, motion.gravity, motion.inertia,
                                              motion.spin_rate)  # fmt: skip
    for i in range(tau.shape[0]):
        for c in range(3):
            out[i, slots.x + c] = x[i, c]
            if slots.v >= 0:
                out[i, slots.v + c] = v[i, c]
            if slots.q >= 0:
                out[i, slots.q + c] = q[i, c]
            if slots.w >= 0:
                out[i, slots.w + c] = omega[i, c]
        for a in range(3):
            for b in range(3):
                out[i, slots.c + 3 * a + b] = dcm[i, a, b]


@numba.njit(cache=True, nogil=True)
def end_attitude(data, y, pulse, state):  # pragma: no cover - compiled
    """The last part of a window's end state, in place: C from its last node's values ``y`` (n_s,), at the
    layout's slots, then the jumps of pulse ``pulse`` (-1: none)."""
    for c in range(9):
        state[SC + c] = y[data.slots.c + c]
    if pulse >= 0:
        add_pulse(data.motion, pulse, state)


@numba.njit(cache=True, nogil=True)
def add_pulse(motion, pulse, state):  # pragma: no cover - compiled
    """The jumps of pulse ``pulse`` added to the march ``state`` (21,) in place: v += C G / m, omega += H / I
    (:func:`statetime.models.rigid_body.pulses.velocity_jump` and ``rate_jump``, the same arithmetic)."""
    jump = np.empty(3)
    impulse_in_n(np.ascontiguousarray(state[SC : SC + 9]).reshape((3, 3)), motion.linear_impulse[pulse], jump)
    for c in range(3):
        state[SV + c] += jump[c] / motion.mass
        state[SW + c] += motion.angular_impulse[pulse, c] / motion.inertia[c]


# What the rigid formulations' compiled window hooks read (:meth:`RigidFormulation.window_kernel`): the element
# kernel's arguments for every element (each hook slices a window's), the :data:`Motion`, the layout's
# :data:`Slots`, the stride s, the pulse nodes (P,) (cG's impulse rows), and v0, omega0 (3,) (cG's node-0 rows)
RigidData = namedtuple("RigidData", "args motion slots stride pulse_nodes v0 w0")


@numba.njit(cache=True, nogil=True)
def window_guess(data, state, tau, out):  # pragma: no cover - compiled
    """:func:`statetime.fem.chord.window_run`'s ``guess``: :func:`free_motion_nodes`."""
    free_motion_nodes(data.motion, data.slots, state, tau, out)


@numba.njit(cache=True, nogil=True)
def no_natural_terms(data, nodal, lo, hi, first, out):  # pragma: no cover - compiled
    """``natural`` of a formulation without natural terms (its pulses and initial state are in its kernel):
    the chord module's -0.0 (the negated zeros of its rows)."""
    out[:] = -0.0
