"""The state-time formulations (``[statetime] formulation``): what differs between continuous and
discontinuous Galerkin in time, behind one interface, so that the discrete system, Newton with
continuation, the block sweep, the march, the time slabs, sampling and the checks run either.

A formulation is a subclass of :class:`Formulation` in a module of its own (the rigid body's
:mod:`statetime.fem.rigid_body.cg` and :mod:`statetime.fem.rigid_body.dg`, on the capabilities every cG and dG
shares, :mod:`statetime.fem.cg` and :mod:`statetime.fem.dg`; a point law's :mod:`statetime.fem.first_order`)
and one line in :data:`statetime.scenario.model.FORMULATIONS` (name -> ``"module:Class"``) or in its model's
:attr:`statetime.models.Model.formulations`. It meets this contract:

1. Its capabilities are class attributes: the node layout (:attr:`node_size`, :meth:`stride`,
   :meth:`node_times`), the orders it takes, the linear backends that can solve it, whether a pulse
   may sit inside an element, the kinematics options it reads, its error constants and the powers
   of h its errors follow, the words of its checks, its verification levels, its label and style.
   The scenario's validation, the a-posteriori checks, the reports and the verification read these;
   nothing outside the registry asks a formulation its name.
2. Its hooks are methods: the record it solves, the element tables, the element kernel, the prescribed
   node 0, Newton's scales, the sliding expansion points, the first guesses (the whole flight's, a slab's
   nodes', a window's) and a window's end state, its goal estimate, and its reading of a nodal solution
   (the sampled states, interpolant, error indicators, prolongation).
3. It owns its data: what it precomputes for a discretisation (:meth:`prepare`, kept on the
   discretisation record, :func:`statetime.fem.problem.problem_for`, as ``prepared``) and what it derives
   once from a nodal solution (:meth:`derive`, kept on the solution as ``derived``). Shared records carry no member
   of one formulation.
"""

from __future__ import annotations

import abc
from collections import namedtuple
from typing import ClassVar

from numpy.typing import NDArray

from statetime.errors import UsageError
from statetime.scenario.model import FORMULATIONS, formulation

__all__ = ["BOUNDARY_MATCH", "FORMULATIONS", "Formulation", "formulation", "registered"]

# A sample time within this fraction of the final time of an element boundary is that
# boundary (sample grids and meshes are built from the same breakpoints: they differ by ulps)
BOUNDARY_MATCH = 1e-12

# A formulation's compiled element residual (:meth:`Formulation.element_kernel`) as the march's compiled
# chord steps take it: ``residual`` and ``chord``, its specialisations of statetime.fem.chord's
# window_residual and chord_steps (cached numba functions that name its kernel, which writes the residual
# re (n, s + 1, n_s) of n elements from their nodal values ye (n, s + 1, n_s) as
# :meth:`Formulation.element_terms` does), and the kernel's other arguments ``args`` (a tuple).
ElementKernel = namedtuple("ElementKernel", "residual chord args")
# A formulation's march windows in compiled code (:meth:`Formulation.window_kernel`): ``run`` its cached
# specialisation of :func:`statetime.fem.chord.window_run` (a numba function that names its element kernel and
# its window hooks), ``data`` the hooks' arguments (a tuple), ``covered`` (n_windows,) bool: whether each
# window may run there.
WindowKernel = namedtuple("WindowKernel", "run data covered")


class Formulation(abc.ABC):
    """The interface of a state-time formulation (the module docstring's contract)."""

    name: ClassVar[str]  # its registry key, the value of [statetime] formulation
    label: ClassVar[str]  # in legends, tables and pages: "cG", "dG"
    title: ClassVar[str]  # in words, for the scenario page: "continuous Galerkin"
    orders: ClassVar[tuple[int, ...]]  # the polynomial degrees k it takes
    node_size: ClassVar[int]  # values per node
    unknowns_formula: ClassVar[str]  # unknowns per element in words: "15 k"
    shared_rows: ClassVar[bool]  # element e - 1's last test row is also one of element e's equations
    banded: ClassVar[bool]  # its Jacobian has the banded layout of statetime.fem.band
    pulse_inside: ClassVar[bool]  # a pulse may sit inside an element ([statetime] pulse_offset > 0)
    backends: ClassVar[tuple[str, ...]]  # the linear backends (statetime.fem.linear.BACKENDS) that solve it
    kinematics: ClassVar[tuple[str, ...]]  # the [statetime] kinematics it distinguishes
    # per element, the error on a rotation of z rad is error_constants[k] z^error_power(k)
    error_constants: ClassVar[dict[int, float]]
    error_kind: ClassVar[str]  # what that error is: "phase error"
    indicator: ClassVar[str]  # what its error indicators compare, for the coarse-mesh warning
    verify_levels: ClassVar[dict[int, list[int]]]  # elements per interval of statetime verify, per order
    verify_quick_levels: ClassVar[dict[int, list[int]]]
    verify_where: ClassVar[tuple[str, ...]]  # where verify measures: "nodes", "interior" (element midpoints)
    # the first slot of the attitude C whose Poisson rows structure its diagonal blocks (the rigid body's, C at
    # the same slots in both its nodes); None: no such structure (the block sweep factors a block whole)
    poisson_blocks: ClassVar[int | None] = None
    sliding_size: ClassVar[int] = 0  # the unknowns of an interval's sliding expansion point (0: it has none)
    # time slabs over MPI ranks (statetime.fem.distributed) can solve it; it then gives guess_nodes(scenario,
    # problem, nodes, budget), a slab's first guess at its nodes alone (n, n_s)
    distributed: ClassVar[bool] = False
    style: ClassVar[dict[str, str]]  # matplotlib format of its refinement curves, per kinematics (or where)

    # -- capabilities derived from the attributes

    @classmethod
    @abc.abstractmethod
    def stride(cls, order: int) -> int:
        """Nodes per element less the shared one: the mesh's node stride."""

    @classmethod
    @abc.abstractmethod
    def error_power(cls, order: int) -> int:
        """The power of the rotation per element in the per-element error."""

    @classmethod
    def phase_error(cls, phase: float, order: int, elements: int) -> float:
        """Accumulated error (rad, or relative amplitude) that ``elements`` elements of degree ``order``
        make on a rotation of ``phase`` rad per element."""
        return elements * cls.error_constants[order] * phase ** cls.error_power(order)

    @classmethod
    def unknowns_per_element(cls, order: int) -> int:
        return cls.node_size * cls.stride(order)

    @classmethod
    def check_settings(cls, settings, fail) -> None:
        """Reject ``[statetime]`` ``settings`` this formulation cannot carry: ``fail(key, message)``
        raises the parser's ScenarioError naming the key."""
        if settings.order not in cls.orders:
            others = "; ".join(f"{n!r} takes {_span(formulation(n).orders)}" for n in registered() if n != cls.name)
            fail("order", f"must be {_listed(cls.orders)}, got {settings.order} (formulation {cls.name!r}; {others})")
        if settings.pulse_offset and not cls.pulse_inside:
            able = [repr(n) for n in registered() if formulation(n).pulse_inside]
            fail("pulse_offset", f"puts pulses inside elements, which only formulation = {' or '.join(able)} can carry")
        if settings.linear_solver not in cls.backends:
            fail("linear_solver", f"formulation = {cls.name!r} is solved only by {_listed(cls.backends)}")

    @classmethod
    @abc.abstractmethod
    def describe(cls, settings) -> str:
        """The formulation of ``[statetime]`` ``settings`` in words (the scenario page)."""

    @classmethod
    @abc.abstractmethod
    def verify_label(cls, sweep) -> str:
        """A refinement sweep's legend (statetime verify)."""

    @classmethod
    @abc.abstractmethod
    def expected_order(cls, sweep, quantity: str) -> float | None:
        """The order the theory predicts for ``quantity`` in a refinement ``sweep`` (None: none is)."""

    # -- hooks of the discretisation

    @abc.abstractmethod
    def node_times(self, boundaries: NDArray, lengths: NDArray, order: int) -> NDArray:
        """The times of every node (n_nodes,) of a mesh with these element boundaries and lengths."""

    @abc.abstractmethod
    def tables(self, order: int, points: int, kinematics: str):
        """The element tables at ``points`` Gauss points."""

    def prepare(self, problem):
        """What the formulation precomputes once for ``problem`` (None: nothing)."""
        return None

    @abc.abstractmethod
    def prescribed_node(self, problem) -> NDArray:
        """Node 0's values: the initial state in the layout, (n_s,)."""

    @abc.abstractmethod
    def element_terms(self, problem, model, nodal, interval_points, elements: slice, *, jacobian: bool):
        """Residual (and Jacobian) of the elements ``elements``: re, je or None, je_ext or None."""

    def natural_terms(self, problem, nodal: NDArray, rows: NDArray, elements: slice) -> None:
        """Add the terms at nodes (initial rates, pulses) of ``elements`` to their residual ``rows``;
        none for a formulation whose pulses and initial state are inside its element kernel."""
        return None

    def impulse_jacobian(self, problem, sink, elements: slice | None = None) -> None:
        """Add the Jacobian of :meth:`natural_terms` to ``sink``; none when it has none."""
        return None

    def element_kernel(self, problem, model, elements: slice) -> ElementKernel | None:
        """The compiled residual of the range ``elements``' rows with ``model`` (at its scale), for the march's
        compiled chord steps (:mod:`statetime.fem.chord`): an :data:`ElementKernel` whose kernel equals
        :meth:`element_terms`'s on the elements whose tests reach those rows
        (:func:`statetime.fem.chord.reaching`), given only where the range's :meth:`natural_terms` do not
        depend on its unknowns (its nodes lo s + 1 .. hi s). None (the default): the window's steps are the
        Python path's."""
        return None

    def window_kernel(self, problem, model, windows: NDArray) -> WindowKernel | None:
        """The march's windows (first elements ``windows`` (n_windows + 1,), the last entry n_e) with ``model``
        in compiled code, whole runs of them on a kept Jacobian (:func:`statetime.fem.chord.window_run`): a
        :data:`WindowKernel` whose hooks equal, to the last bit, :meth:`element_kernel`'s residual,
        :meth:`window_guess`, :meth:`natural_terms` and :meth:`window_end` on the windows it covers; the march
        state then an array. None (the default): every window is marched from Python."""
        return None

    @abc.abstractmethod
    def scales(self, problem) -> tuple[NDArray, NDArray]:
        """Newton's row and column scalings (n_unknowns,) each."""

    @abc.abstractmethod
    def expansion_points(self, problem, model, nodal: NDArray) -> tuple[NDArray, NDArray, NDArray]:
        """The sliding expansion point of every interval: v_h (P + 1, 3), c_h (P + 1,), the packed points."""

    @abc.abstractmethod
    def sliding_rows(self, problem, model, nodal: NDArray):
        """S_j of :func:`statetime.fem.assembly.sliding_rows`, or None when not sliding."""

    @abc.abstractmethod
    def end_state(self, window) -> tuple[NDArray, ...]:
        """x, v-, q, omega-, C at a window's last node."""

    # -- hooks of the march (statetime.fem.march) and the first guess

    @property
    @abc.abstractmethod
    def problem_type(self):
        """The discretisation record it solves: a class with ``from_scenario(scenario, boundaries)``
        (:func:`statetime.fem.problem.problem_for`)."""

    @abc.abstractmethod
    def first_guess(self, scenario, problem, budget=None) -> NDArray:
        """The whole flight's first guess at the unknowns (n_s N,); ``budget`` is spent while it is built."""

    @abc.abstractmethod
    def march_start(self, problem):
        """The state the march's first window starts from (what :meth:`window_guess` reads)."""

    @abc.abstractmethod
    def window_guess(self, problem, state, tau: NDArray) -> NDArray:
        """A window's first guess at its unknown nodes, (n, n_s), from ``state`` at its start and the node
        times ``tau`` (s after its start)."""

    @abc.abstractmethod
    def window_end(self, window, pulse: int | None):
        """The state the next window starts from: ``window``'s end state, and the jump of pulse ``pulse``
        (None: the window ends the flight) where it ends."""

    def goal_error(self, problem, nodal: NDArray, goal: str):
        """The estimated error of ``goal`` (a key of :data:`statetime.scenario.model.GOALS`) of a nodal
        solution: a :class:`statetime.fem.adapt.GoalEstimate`. The default: it has no estimate."""
        raise UsageError(f"formulation {self.name!r} of model {problem.mesh.model!r} has no error estimate")

    # -- hooks of the nodal solution's reading

    def derive(self, solution):
        """What the formulation derives once from a nodal ``solution`` for its reading (None: nothing)."""
        return None

    @abc.abstractmethod
    def sample(self, solution, t: NDArray, side: NDArray):
        """The states (:class:`statetime.solvers.States`) at sample rows (t, side) of a nodal ``solution``."""

    @abc.abstractmethod
    def mesh_indicators(self, solution, elements: slice | None = None) -> dict:
        """The run record's error indicators of the mesh over ``elements`` (default: the solution's own),
        by name (``info["mesh"]``): what the a-posteriori checks read."""

    def diagnostics(self, states) -> dict:
        """What the run record adds about the sampled ``states`` (by name; the default: nothing)."""
        return {}

    @abc.abstractmethod
    def node_sides(self, mesh) -> NDArray | None:
        """Which one-sided limit each node takes at a boundary (n_nodes,), or None: either alike."""

    @abc.abstractmethod
    def interpolate(self, problem, nodal: NDArray, times: NDArray):
        """x, v, omega, C of the element polynomials at ``times``."""

    @abc.abstractmethod
    def indicators(self, solution, elements: slice | None = None) -> tuple[float, float]:
        """The error indicators (m/s, rad/s) over ``elements``."""

    @abc.abstractmethod
    def prolong(self, coarse, nodal: NDArray, fine) -> NDArray:
        """A coarse mesh's nodal solution at a finer mesh's nodes (mesh sequencing)."""

    @abc.abstractmethod
    def motion(self, problem, nodal: NDArray, elements: slice, xi: NDArray) -> tuple[NDArray, NDArray]:
        """The marching state y of the element polynomials and dy/dt at local positions ``xi`` (n, s) of
        the n elements ``elements``: (n, s, 18) each (the a-posteriori estimate's residual f(y) - y')."""

    def end_rate_test(self, order: int, xi: NDArray) -> NDArray | None:
        """The test function (its values at local positions ``xi``, (s,)) whose weak form gives the
        reported velocity and rates at an element's end, where they are recovered rather than read
        from :meth:`motion`'s polynomials; None where they are the polynomials' own. Reported = the
        polynomial's + INT_e psi r dt (r = f(y) - y'), which the estimate of a rate goal adds."""
        return None


def registered() -> tuple[str, ...]:
    """The registered formulations' names."""
    return tuple(FORMULATIONS)


def _listed(items) -> str:
    """``1, 2 or 3``; strings quoted."""
    items = [repr(i) if isinstance(i, str) else str(i) for i in items]
    return items[0] if len(items) == 1 else f"{', '.join(items[:-1])} or {items[-1]}"


def _span(orders) -> str:
    """``0-3`` for consecutive orders, else the list."""
    consecutive = list(orders) == list(range(min(orders), max(orders) + 1)) and len(orders) > 2
    return f"{min(orders)}-{max(orders)}" if consecutive else _listed(orders)
