"""A model's equations written with ``sympy.physics.mechanics`` (Kane's or Lagrange's method), turned
into the compiled first-order law y' = f(t, y; p) and its exact Jacobian df/dy (the optional extra
``statetime[symbolic]``).

The seed paper's reference code was written in Autolev, whose successor is sympy's mechanics
package: a multibody system is stated as bodies, frames, points, forces and kinematic differential
equations, and Kane's method forms M(q) u' = F(q, u, t). :func:`first_order_law` takes such a
system, once formed, and the order of the model's state (its fields' symbols, e.g. the rigid body's
(x, v, C, w)), and returns a :class:`SymbolicLaw`: ``f(t, y, p)`` and ``jacobian(t, y, p)``, generated
by ``sympy.lambdify`` (common subexpressions eliminated) and compiled by numba, so that a user's
multibody system needs no hand-written derivatives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray


def sympy_modules():
    """``sympy`` and ``sympy.physics.mechanics``, or a clear error naming the extra to install."""
    try:
        import sympy
        import sympy.physics.mechanics as mechanics
    except ImportError as exc:  # pragma: no cover - the extra is installed by scripts/setup.sh
        raise ImportError("a symbolic model needs sympy: pip install 'statetime[symbolic]'") from exc
    return sympy, mechanics


@dataclass(frozen=True)
class SymbolicLaw:
    """A first-order law from its symbolic statement.

    states : the state's symbols, in the model's order (n,); parameters : the parameters' symbols (m,);
    expressions : y' as sympy expressions (n,); f(t, y, p) -> y' (n,) and jacobian(t, y, p) -> df/dy
    (n, n): compiled (numba, no Python objects), y (n,) and p (m,) float arrays.
    """

    states: tuple
    parameters: tuple
    expressions: tuple
    f: object
    jacobian: object

    def __call__(self, t: float, y: NDArray, p: NDArray) -> NDArray:
        return self.f(float(t), np.asarray(y, dtype=float), np.asarray(p, dtype=float))


def first_order_law(method, states, parameters, *, time=None) -> SymbolicLaw:
    """The compiled law of a formed ``method`` (a ``KanesMethod`` after ``kanes_equations``, or a
    ``LagrangesMethod`` after ``form_lagranges_equations``) in the state order ``states`` (the
    coordinates and speeds as dynamic symbols, each exactly once, in any order), with the
    ``parameters`` (symbols) read from the vector p in that order."""
    sympy, mechanics = sympy_modules()
    t = mechanics.dynamicsymbols._t if time is None else time
    rhs = method.rhs()  # [q'; u'] of the coordinates and speeds in the method's own order
    own = list(method.q) + list(method.u)
    if sorted(map(str, own)) != sorted(map(str, states)) or len(set(map(str, states))) != len(states):
        raise ValueError(f"the state {list(map(str, states))} must name each of {list(map(str, own))} once")
    derivative = dict(zip(map(str, own), rhs, strict=True))
    y = sympy.symbols(f"y0:{len(states)}")
    to_plain = dict(zip(states, y, strict=True))  # dynamic symbols -> plain ones lambdify can take
    expressions = tuple(sympy.sympify(derivative[str(s)]).subs(to_plain) for s in states)
    jac = sympy.Matrix(expressions).jacobian(sympy.Matrix(y))
    return SymbolicLaw(
        states=tuple(states), parameters=tuple(parameters), expressions=expressions,
        f=_compiled(sympy, t, y, parameters, list(expressions), shape=(len(y),)),
        jacobian=_compiled(sympy, t, y, parameters, list(jac), shape=(len(y), len(y))),
    )  # fmt: skip


def _compiled(sympy, t, y, parameters, expressions, shape):
    """``out = g(t, y, p)`` compiled: the expressions lambdified on scalars (math module, common
    subexpressions eliminated), wrapped in a numba function that unpacks y and p and packs the result."""
    scalar = sympy.lambdify((t, *y, *parameters), expressions, modules="math", cse=True)
    inner = numba.njit(scalar)
    n, m = len(y), len(parameters)
    args = ", ".join([f"y[{i}]" for i in range(n)] + [f"p[{j}]" for j in range(m)])
    size = len(expressions)
    source = (f"def packed(t, y, p):\n    values = inner(t, {args})\n    out = np.empty({size})\n    for i in "
              f"range({size}):\n        out[i] = values[i]\n    return out.reshape({shape})\n")  # fmt: skip
    scope = {"inner": inner, "np": np}
    exec(compile(source, "<statetime.models.symbolic>", "exec"), scope)  # noqa: S102 - generated from the law
    return numba.njit(scope["packed"])
