"""The rigid body's state layouts, declared once as fields (:class:`statetime.models.base.StateLayout`).

- The *marching state* y (18,) of the time-marching references and of the despun right-hand side
  (:data:`MARCHING`): position x (N, m), velocity v (N, m/s), C = ^N C^D row-major, despun angular
  velocity w (D, rad/s). It is also the dG formulation's nodal state (formulation.md, section 6):
  the first-order system's unknowns, 18 per node.
- The *nodal state* of cG's state-time discretisation (15 per node, :data:`CG_NODE`): position x,
  the angle unknowns q with q' = w, and C row-major (formulation.md, section 3). Velocities are not
  unknowns there: they are x' and q'.
- The state-time march's state between its windows (21, :data:`WINDOW_START`): x, v, q, w and C, what a
  window's closed-form guess starts from (:mod:`statetime.fem.rigid_body.window`).

Index with the names below, derived from the layouts, never with bare ranges.
"""

from __future__ import annotations

from statetime.models.base import Field, StateLayout

_X = Field("x", 3, "m", "position", "mass-centre position in N")
_C = Field(
    "C", 9, "1", "attitude", "^N C^D, row-major", components=tuple(f"C{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))
)
_V = Field("v", 3, "m/s", "velocity", "mass-centre velocity in N")
_W = Field("w", 3, "rad/s", "rate", "angular velocity of the despun frame D, D components")
MARCHING = StateLayout((_X, _V, _C, _W))
_Q = Field("q", 3, "rad", "angle", "angle unknowns with q' = w")
CG_NODE = StateLayout((_X, _Q, _C))
WINDOW_START = StateLayout((_X, _V, _Q, _W, _C))

# marching state y = (x, v, C, w)
Y_SIZE = MARCHING.size
Y_X, Y_V, Y_C, Y_W = MARCHING["x"], MARCHING["v"], MARCHING["C"], MARCHING["w"]

# nodal state of the cG mesh (x, q, C); the equation rows use the same slots:
# Newton rows at X, Euler rows at Q, Poisson rows at C
NODE_SIZE = CG_NODE.size
X, Q, C = CG_NODE["x"], CG_NODE["q"], CG_NODE["C"]
C11 = C.start  # the entry C11 = n1 . d1 (cosine of the tilt) in the nodal state

# nodal state of the dG formulation: the marching state y; the equation rows use the same slots
# (kinematics at X, Newton at V, Poisson at C, Euler at W); C and C11 sit where they do in (x, q, C)
DG_NODE_SIZE = Y_SIZE
V, W = Y_V, Y_W
assert Y_C == C and Y_X == X  # the slots shared by both nodal layouts

# the march's state at a window's start (x, v, q, w, C)
WINDOW_START_SIZE = WINDOW_START.size
S_X, S_V, S_Q, S_W, S_C = (WINDOW_START[name] for name in ("x", "v", "q", "w", "C"))
