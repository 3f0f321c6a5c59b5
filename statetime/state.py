"""Named fields of the two state layouts that the solvers share.

- The *marching state* y (18,) of the time-marching references and of the despun
  right-hand side: position x (N, m), velocity v (N, m/s), C = ^N C^D row-major, despun
  angular velocity w (D, rad/s).
- The *nodal state* of the state-time discretisation (15 per node): position x, the angle
  unknowns q with q' = w, and C row-major (formulation.md, section 3). Velocities are not
  unknowns there: they are x' and q'.
- The *dG nodal state* of the discontinuous Galerkin formulation (formulation.md, section 6):
  the first-order system's unknowns, which are the marching state y itself (18 per node).

Index with these names, never with bare ranges.
"""

from __future__ import annotations

# marching state y = (x, v, C, w)
Y_SIZE = 18
Y_X = slice(0, 3)
Y_V = slice(3, 6)
Y_C = slice(6, 15)
Y_W = slice(15, 18)

# nodal state of the state-time mesh (x, q, C); the equation rows use the same slots:
# Newton rows at X, Euler rows at Q, Poisson rows at C
NODE_SIZE = 15
X = slice(0, 3)
Q = slice(3, 6)
C = slice(6, 15)
C11 = 6  # the entry C11 = n1 . d1 (cosine of the tilt) in the nodal state

# nodal state of the dG formulation: the marching state y; the equation rows use the same slots
# (kinematics at X, Newton at V, Poisson at C, Euler at W); C and C11 sit where they do in (x, q, C)
DG_NODE_SIZE = Y_SIZE
V, W = Y_V, Y_W
assert Y_C == C and Y_X == X  # the slots shared by both nodal layouts
