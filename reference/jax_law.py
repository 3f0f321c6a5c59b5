"""The despun equations in JAX: a second statement of the law, for the diffrax peer.

The same equations as :func:`statetime.models.rigid_body.dynamics.despun_derivative` (docs/formulation.md,
section 2) and the same loads as :func:`statetime.models.rigid_body.aero.loads_at`, exact or sliding, read from
the same packed coefficient law and expansion point, written in ``jax.numpy`` so that diffrax can
integrate (and ``jax.vmap`` batch) them. Being a second statement, it is tested against the compiled
one on random states of every law (tests/test_diffrax.py), derivatives (``jax.jacfwd`` against
:func:`statetime.models.rigid_body.dynamics.despun_linearization`) and loads included. Requires the optional
extra ``accel`` (JAX), imported only when a JAX solve is asked for.
"""

from __future__ import annotations

import numpy as np

from statetime.models.rigid_body.aero import (
    FORCE_MAP,
    LAW_POWERS,
    MOMENT_MAP,
    POINT_C,
    POINT_Q,
    POINT_QC,
    POINT_QV,
    POINT_V,
)
from statetime.models.rigid_body.dynamics import DespunRHS


def jax_modules():
    """(jax, jax.numpy) with float64 enabled, or UsageError saying how to install them."""
    from statetime.errors import UsageError

    try:
        import jax
    except ImportError:
        raise UsageError("the JAX solvers need the accel extra: pip install 'statetime[accel]'") from None
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    return jax, jnp


def law_parameters(rhs: DespunRHS) -> dict:
    """The law's constants as arrays (a pytree of float64): the craft (mass, inertia, spin, g_N), the
    packed coefficient law split into its knots, origins and polynomial pieces, K, whether loads act
    and slide, and the expansion point (set per interval)."""
    craft, aero = rhs.craft, rhs.aero
    law = np.asarray(aero.law, dtype=float)
    m = int(law[0])
    return {
        "mass": np.float64(craft.mass), "inertia": np.asarray(craft.inertia, float), "spin": np.float64(craft.spin),
        "gravity": np.asarray(craft.gravity, float), "knots": law[1:m], "origins": law[m : 2 * m],
        "poly": law[2 * m : 2 * m + 3 * LAW_POWERS * m].reshape(m, 3, LAW_POWERS), "k": np.asarray(aero.k, float),
        "active": np.float64(bool(aero.active)), "sliding": bool(aero.sliding), "point": np.asarray(aero.point, float),
    }  # fmt: skip


def aero_q(v, c, p):
    """Q = (L, D, M) at velocity ``v`` (3,) and C11 ``c``, exact (K V^2 f(c)) or sliding (its Taylor
    expansion about ``p["point"]``), as :func:`statetime.models.rigid_body.aero.loads_at` computes it."""
    _, jnp = jax_modules()
    speed2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    if p["sliding"]:
        point = p["point"]
        dv, dc = jnp.sqrt(speed2) - point[POINT_V], c - point[POINT_C]
        return point[POINT_Q : POINT_Q + 3] + point[POINT_QV : POINT_QV + 3] * dv + point[POINT_QC : POINT_QC + 3] * dc
    piece = jnp.searchsorted(p["knots"], c, side="right")
    x = c - jnp.asarray(p["origins"])[piece]
    a = jnp.asarray(p["poly"])[piece]  # (3, 4): the powers 0..3 of x, for lift, drag and moment
    f = a[:, 0] + a[:, 1] * x + a[:, 2] * x * x + a[:, 3] * x * x * x
    return p["k"] * f * speed2


def loads(v, c, p):
    """F_D (3,) and M_D (3,), N and N m, D components."""
    _, jnp = jax_modules()
    q = aero_q(v, c, p) * p["active"]
    return jnp.asarray(FORCE_MAP) @ q, jnp.asarray(MOMENT_MAP) @ q


def derivative(y, p):
    """d/dt of the marching state y = (x, v, C row-major, w) (18,): v' = (m g_N + C F_D) / m,
    w' = -(w x h - M_D) / I with h = I w + I1 s d1, C' = C [w x]."""
    _, jnp = jax_modules()
    v, dcm, w = y[3:6], y[6:15].reshape(3, 3), y[15:18]
    force, moment = loads(v, dcm[0, 0], p)
    inertia = p["inertia"]
    h = inertia * w + jnp.array([inertia[0] * p["spin"], 0.0, 0.0])
    gyro = jnp.cross(w, h) - moment
    skew = jnp.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    v_dot = (p["mass"] * p["gravity"] + dcm @ force) / p["mass"]
    return jnp.concatenate((v, v_dot, (dcm @ skew).ravel(), -gyro / inertia))
