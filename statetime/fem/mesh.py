"""Impulse-aware temporal mesh: every pulse time is an element boundary.

Nodes are numbered 0..N in time order, ``stride`` s per element: element e touches nodes
e s .. e s + s. Node 0 is prescribed, so the unknowns are the values of nodes 1..N,
node-major: unknown index n_s (n - 1) + component, n_s = ``node_size``.

The stride, the values per node and the node times are the formulation's
(:class:`statetime.fem.formulation.Formulation`):

- ``cg`` (continuous Galerkin): s = k; element e shares its first node with element e - 1;
  15 values per node (x, q, C row-major).
- ``dg`` (discontinuous Galerkin): s = k + 1; element e owns the k + 1 nodes e s + 1 .. e s + s
  (equally spaced on the element, both ends included; k = 0: the end only), and reads node e s,
  the last node of element e - 1 (its end value, the upwind value) or node 0 for e = 0; 18 values
  per node (the marching state y). A boundary time therefore carries two nodes, t- and t+.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from statetime.models import DEFAULT as DEFAULT_MODEL
from statetime.sampling import breakpoints, element_boundaries
from statetime.scenario.model import formulation


@dataclass(frozen=True)
class TemporalMesh:
    """Mesh of degree ``order`` Lagrange elements.

    Attributes
    ----------
    order : int - the polynomial degree k.
    formulation : str - its registry name (:data:`statetime.scenario.model.FORMULATIONS`).
    stride : int - nodes per element after its first (k for cg, k + 1 for dg).
    node_size : int - values per node (15 for cg, 18 for dg).
    boundaries : ndarray, shape (n_e + 1,) - element boundary times, s.
    lengths : ndarray, shape (n_e,) - element lengths h_e, s.
    node_times : ndarray, shape (N + 1,) - s.
    element_nodes : ndarray of int, shape (n_e, k + 1).
    pulse_nodes : ndarray of int, shape (P,) - node index of each pulse (dg: the pre-pulse end
        node of the interval before it).
    pulse_xi : ndarray, shape (P,) - where each pulse sits in the first element of the interval it
        opens, as a fraction of that element (0: on its start boundary; dg ``pulse_offset``).
    element_interval : ndarray of int, shape (n_e,) - inter-pulse interval of each element.
    interval_first_element : ndarray of int, shape (P + 1,).
    model : str - the scenario's model, whose discretisation of ``formulation`` this mesh carries.
    """

    order: int
    formulation: str
    stride: int
    node_size: int
    boundaries: NDArray
    lengths: NDArray
    node_times: NDArray
    element_nodes: NDArray
    pulse_nodes: NDArray
    pulse_xi: NDArray
    element_interval: NDArray
    interval_first_element: NDArray
    model: str = DEFAULT_MODEL

    @property
    def n_elements(self) -> int:
        return len(self.lengths)

    @property
    def n_nodes(self) -> int:
        return len(self.node_times)

    @property
    def n_unknowns(self) -> int:
        return self.node_size * (self.n_nodes - 1)

    @property
    def shared_rows(self) -> bool:
        """Whether element e - 1's last test row is also an equation of element e's group (cg: the
        node between them is shared) or every element's equations are its own (dg)."""
        return formulation(self.formulation, self.model).shared_rows

    @property
    def poisson_blocks(self) -> int | None:
        """Where its diagonal blocks' Poisson structure starts (the rigid body's attitude C; the block sweep's
        elimination), or None: no such structure."""
        return formulation(self.formulation, self.model).poisson_blocks

    @property
    def end_nodes(self) -> NDArray:
        """The node at each element boundary, (n_e + 1,): node 0, then each element's last node
        (its end value t-; in cg the node it shares with the next element)."""
        return np.arange(0, self.n_nodes, self.stride)

    @classmethod
    def from_scenario(cls, scenario, boundaries: NDArray | None = None) -> TemporalMesh:
        """The mesh of ``[statetime] formulation``, ``order`` and ``elements_per_interval``; or, with
        ``boundaries`` (n_e + 1,) (s), the mesh of those element boundaries (an adapted mesh: every
        breakpoint among them, any number of elements per interval; pulses on boundaries)."""
        st = scenario.statetime
        k, m, form = st.order, st.elements_per_interval, formulation(st.formulation, scenario.model)
        p = scenario.pulses.count
        if boundaries is None:
            bounds = element_boundaries(scenario)
            first = m * np.arange(p + 1)
            times = np.asarray(scenario.pulses.times, dtype=float)
            pulse_xi = (times - bounds[first[1:]]) / np.diff(bounds)[first[1:]] if st.pulse_offset else np.zeros(p)
        else:
            bounds = np.asarray(boundaries, dtype=float)
            breaks = breakpoints(scenario)
            first = np.searchsorted(bounds, breaks[:-1])
            if not np.array_equal(bounds[first], breaks[:-1]) or bounds[-1] != breaks[-1]:
                raise ValueError("an adapted mesh must keep 0, every pulse time and the final time as boundaries")
            pulse_xi = np.zeros(p)
        lengths = np.diff(bounds)
        n_e = len(lengths)
        stride, node_size = form.stride(k), form.node_size
        node_times = form.node_times(bounds, lengths, k)
        element_nodes = stride * np.arange(n_e)[:, None] + np.arange(stride + 1)[None, :]
        return cls(
            order=k,
            formulation=form.name,
            stride=stride,
            node_size=node_size,
            boundaries=bounds,
            lengths=lengths,
            node_times=node_times,
            element_nodes=element_nodes,
            pulse_nodes=stride * first[1:],
            pulse_xi=pulse_xi,
            element_interval=np.repeat(np.arange(p + 1), np.diff(np.append(first, n_e))),
            interval_first_element=first,
            model=scenario.model,
        )
