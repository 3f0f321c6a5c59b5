"""The element recurrence of a Newton step solved by an associative scan: depth log2 N in the
elements, the seed paper's O(log2 N_elements) turnaround for one process with many lanes.

The block forward substitution (:mod:`statetime.fem.blocks`) is a recurrence over the elements:
element e's step maps the interface z_e = (U_{e-1}, the last node of U_{e-2}, the sliding
increment) to z_{e+1} affinely, z_{e+1} = A_e z_e + b_e, and its solution is the first part of
z_{e+1}. With every element's map built at once (its diagonal block factored, its n_z + 1
columns solved: no recurrence), the prefix compositions f_e o ... o f_0, applied to z_0 = 0,
are an associative scan of the maps under composition, (A2, b2) o (A1, b1) = (A2 A1, A2 b1 + b2):
here the algorithm of ``jax.lax.associative_scan`` (pairwise reduction, a scan of half the
length, then the even positions: 2 log2 N levels, about 2 N compositions of n_z x n_z
matrices), each level one batched matrix product in NumPy (``scan_engine = "numpy"``), or
``jax.lax.associative_scan`` itself, compiled by XLA in float64 (``"jax"``, the optional extra
``.[accel]``: the same code on a GPU). On one CPU that is far more work
than the sweep (the maps carry n_z + 1 columns where the sweep carries one, and each
composition is an n_z^3 product where the sweep does n_z^2): it is the form that a device
with thousands of lanes runs in depth log2 N.

The maps are composed in Newton's column scales, where the unknowns are O(1); a composition
X o Y rounds to about eps ||X|| ||Y|| (Frobenius norms here, a bound of the 2-norms), and the
largest such product of a step decides whether the scan's answer can be trusted
(:data:`MAX_AMPLIFICATION`); otherwise the step is the block sweep's.
"""

from __future__ import annotations

import functools
import importlib.util

import numpy as np
from numpy.typing import NDArray

# Above this, a composition's rounding (eps x amplification, about 2e-8) would no longer be
# removed by Newton's next iteration alone: the step is swept instead (cG's long products). The
# time slabs' parallel prefix (statetime.fem.distributed) composes and judges its maps the same way.
MAX_AMPLIFICATION = 1e8


def compose(later: tuple[NDArray, NDArray], earlier: tuple[NDArray, NDArray]) -> tuple[NDArray, NDArray]:
    """Batched ``later o earlier`` of affine maps (A (n, d, d), b (n, d))."""
    (a2, b2), (a1, b1) = later, earlier
    return a2 @ a1, np.einsum("nij,nj->ni", a2, b1) + b2


def norm_bound(a: NDArray) -> NDArray:
    """An upper bound of the 2-norm of each matrix of ``a`` (n, d, d) in O(d^2): min(||.||_F,
    sqrt(||.||_1 ||.||_inf)), exact for diagonal matrices; (n,)."""
    absolute = np.abs(a)
    one, inf = absolute.sum(axis=1).max(axis=1, initial=0.0), absolute.sum(axis=2).max(axis=1, initial=0.0)
    return np.minimum(np.sqrt(np.sum(absolute * absolute, axis=(1, 2))), np.sqrt(one * inf))


def amplification(later, earlier, *, tight: bool = False) -> float:
    """The largest ||X|| ||Y|| of the batched compositions ``later o earlier``: Frobenius norms (a
    bound of the 2-norms, cheap for N maps), or with ``tight`` :func:`norm_bound` (about twice the
    cost, never above Frobenius; the time slabs' prefix, which composes one map per round)."""
    if tight:
        return float(np.max(norm_bound(later[0]) * norm_bound(earlier[0]), initial=0.0))
    return float(np.max(np.linalg.norm(later[0], ord="fro", axis=(1, 2))
                        * np.linalg.norm(earlier[0], ord="fro", axis=(1, 2)), initial=0.0))  # fmt: skip


def associative_scan(maps: NDArray, offsets: NDArray) -> tuple[NDArray, NDArray, dict]:
    """Inclusive prefix compositions of the maps f_e = (maps[e], offsets[e]) in time order:
    (P (n, d, d), p (n, d)) with P_e, p_e the map f_e o ... o f_0; and the facts: ``levels``
    (sequential levels, 2 log2 n) and ``amplification`` (the largest ||X|| ||Y|| of a
    composition)."""
    facts = {"levels": 0, "amplification": 0.0}

    def scan(elems):
        n = len(elems[1])
        if n < 2:
            return elems
        facts["levels"] += 1
        earlier = (elems[0][0 : n - 1 : 2], elems[1][0 : n - 1 : 2])
        later = (elems[0][1::2], elems[1][1::2])
        facts["amplification"] = max(facts["amplification"], amplification(later, earlier))
        odd = scan(compose(later, earlier))  # the prefixes ending at 1, 3, 5, ...
        facts["levels"] += 1
        even_later = (elems[0][2::2], elems[1][2::2])
        prior = (odd[0][: len(even_later[1])], odd[1][: len(even_later[1])])
        if len(even_later[1]):
            facts["amplification"] = max(facts["amplification"], amplification(even_later, prior))
        even = compose(even_later, prior)  # the prefixes ending at 2, 4, ...
        out_a, out_b = np.empty_like(elems[0]), np.empty_like(elems[1])
        out_a[0], out_b[0] = elems[0][0], elems[1][0]
        out_a[1::2], out_b[1::2] = odd
        out_a[2::2], out_b[2::2] = even
        return out_a, out_b

    prefix_a, prefix_b = scan((maps, offsets))
    return prefix_a, prefix_b, facts


def interface_scales(col_scale: NDArray, n_elements: int, m: int, ns: int) -> NDArray:
    """Newton's column scales of the interface z_e at every element boundary e = 0 .. n (n + 1, n_z):
    U_{e-1}'s, the last node of U_{e-2}'s, 1 for the sliding increment (and 1 where there is no
    element before)."""
    groups = col_scale.reshape(n_elements, m)
    scales = np.ones((n_elements + 1, m + ns + 2))
    scales[1:, :m] = groups
    scales[2:, m : m + ns] = groups[:-1, m - ns :]
    return scales


def scan_levels(n: int) -> int:
    """The sequential levels of :func:`associative_scan` (and of ``jax.lax.associative_scan``,
    the same algorithm) over n maps: 2 per halving."""
    return 0 if n < 2 else 2 + scan_levels(n // 2)


def jax_available() -> bool:
    """Whether JAX (the optional extra ``.[accel]``) is installed."""
    return importlib.util.find_spec("jax") is not None


@functools.cache
def _jax_scan():
    """``jax.lax.associative_scan`` of affine maps, jitted, in float64: (maps, offsets) ->
    (prefix offsets, the largest ||X||_F ||Y||_F of its compositions). The amplification rides
    along as a third element combined by max (of the products this scan's own bracketing forms).
    Switches JAX to float64 for the process (``jax_enable_x64``): the maps need double precision."""
    import jax

    jax.config.update("jax_enable_x64", True)
    jnp = jax.numpy

    def frobenius(a):
        return jnp.sqrt(jnp.sum(a * a, axis=(-2, -1)))

    def combine(earlier, later):  # later o earlier
        (a1, b1, g1), (a2, b2, g2) = earlier, later
        grown = jnp.maximum(jnp.maximum(g1, g2), frobenius(a2) * frobenius(a1))
        return a2 @ a1, jnp.einsum("...ij,...j->...i", a2, b1) + b2, grown

    @jax.jit
    def scan(maps, offsets):
        _, prefix_b, grown = jax.lax.associative_scan(combine, (maps, offsets, jnp.zeros(maps.shape[0])))
        return prefix_b, jnp.max(grown)

    return scan


def scan_solution(maps: NDArray, offsets: NDArray, scales: NDArray, m: int, *, engine: str = "numpy"
                  ) -> tuple[NDArray, dict]:  # fmt: skip
    """The elements' solution U_e (n, m) of z_{e+1} = maps[e] z_e + offsets[e] from z_0 = 0, by
    :func:`associative_scan` (``engine`` "numpy") or ``jax.lax.associative_scan`` ("jax") in the
    scaled units ``scales`` (n + 1, n_z); and the scan's facts."""
    scaled_maps = scales[1:, :, None] * maps / scales[:-1, None, :]
    scaled_offsets = scales[1:] * offsets
    if engine == "jax":
        prefix_b, grown = _jax_scan()(scaled_maps, scaled_offsets)
        prefix_b = np.asarray(prefix_b)
        facts = {"levels": scan_levels(len(offsets)), "amplification": float(grown)}
    else:
        _, prefix_b, facts = associative_scan(scaled_maps, scaled_offsets)
    z = prefix_b / scales[1:]  # z_{e+1} = (f_e o ... o f_0)(0)
    return z[:, :m], facts
