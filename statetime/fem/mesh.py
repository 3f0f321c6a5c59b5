"""Impulse-aware temporal mesh: every pulse time is an element boundary.

Nodes are numbered 0..N (N = k n_e) in time order; element e owns nodes e k .. e k + k.
Node 0 is prescribed, so the unknowns are the 15 values (x, q, C row-major) of nodes
1..N, node-major: unknown index 15 (n - 1) + component.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from statetime.sampling import element_boundaries
from statetime.state import NODE_SIZE


@dataclass(frozen=True)
class TemporalMesh:
    """Mesh of degree ``order`` Lagrange elements.

    Attributes
    ----------
    order : int - k.
    boundaries : ndarray, shape (n_e + 1,) - element boundary times, s.
    lengths : ndarray, shape (n_e,) - element lengths h_e, s.
    node_times : ndarray, shape (N + 1,) - s.
    element_nodes : ndarray of int, shape (n_e, k + 1).
    pulse_nodes : ndarray of int, shape (P,) - node index of each pulse.
    element_interval : ndarray of int, shape (n_e,) - inter-pulse interval of each element.
    interval_first_element : ndarray of int, shape (P + 1,).
    """

    order: int
    boundaries: NDArray
    lengths: NDArray
    node_times: NDArray
    element_nodes: NDArray
    pulse_nodes: NDArray
    element_interval: NDArray
    interval_first_element: NDArray

    @property
    def n_elements(self) -> int:
        return len(self.lengths)

    @property
    def n_nodes(self) -> int:
        return len(self.node_times)

    @property
    def n_unknowns(self) -> int:
        return NODE_SIZE * (self.n_nodes - 1)

    @classmethod
    def from_scenario(cls, scenario) -> TemporalMesh:
        """The mesh of ``[statetime] order`` and ``elements_per_interval``."""
        k = scenario.statetime.order
        m = scenario.statetime.elements_per_interval
        bounds = element_boundaries(scenario)
        lengths = np.diff(bounds)
        n_e = len(lengths)
        frac = np.arange(k) / k
        node_times = np.concatenate(((bounds[:-1, None] + lengths[:, None] * frac).ravel(), [bounds[-1]]))
        element_nodes = k * np.arange(n_e)[:, None] + np.arange(k + 1)[None, :]
        p = scenario.pulses.count
        return cls(
            order=k,
            boundaries=bounds,
            lengths=lengths,
            node_times=node_times,
            element_nodes=element_nodes,
            pulse_nodes=k * m * np.arange(1, p + 1),
            element_interval=np.arange(n_e) // m,
            interval_first_element=m * np.arange(p + 1),
        )
