"""The interface of a model: the system a scenario describes, as every solver reads it.

A model is a unit (docs/architecture.md, "Models"): a subclass of :class:`Model` in a folder of its
own, ``statetime/models/<name>/``, and one line in :data:`MODELS` (name -> ``"module:Class"``). It
meets this contract:

1. Its state is declared once, as fields (:class:`Field`: name, size, unit, role, column names) in a
   :class:`StateLayout`; the slices every solver indexes with, the output columns and their units are
   derived from it, never written again.
2. Bound to a scenario (``Model(scenario)``, as pySDC's ``Problem`` is built from its parameters) it
   gives the marching form of its equations: the initial state, the right-hand side f(t, y), the pulse
   times and each pulse's map y- -> y+, what it sets at the start of each inter-pulse interval, and its
   range of validity on a state (a flight outside it is reported ``out_of_model``, never as a result);
   a scenario it cannot state is refused when it is loaded (:meth:`Model.validate`).
3. It names what its results add to the state (:attr:`Model.derived_columns`, :meth:`Model.derived`)
   and the error quantities its reports and gates compare (:attr:`Model.quantities`, keys of
   ``statetime.reports.compare.metrics.QUANTITIES``);
   the events its runs take by name (:attr:`Model.events`); and what its results must show before they
   are read, beyond finite states (:meth:`Model.first_outside`, its range on every row;
   :meth:`Model.resolution`, a state-time mesh that resolves it: the rigid body's rotation).

4. For the state-time solver it gives its compiled point law (:meth:`Model.point_law`, a
   :class:`PointLaw`: f(t, y; p), df/dy, the pulse map's increment and its derivative, numba-compiled),
   which the generic first-order cG and dG kernels (:mod:`statetime.fem.first_order`) close over;
   :attr:`Model.formulations` names the discretisation of each formulation (the generic ones; None for
   the rigid body, whose kernels are the registry's formulations, closed over
   :mod:`statetime.models.rigid_body.dynamics`).
   A model that gives a point law needs no ``rhs`` or ``jump`` of its own: both are derived from it.
"""

from __future__ import annotations

import abc
import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from statetime.errors import UsageError
from statetime.running.plugins import PluginError, plugins

# What the a-posteriori checks of every model share (statetime.results.checks and a model's own checks).
# Rates (rad/s) and speeds (m/s) below these are round-off, not motion to resolve or to judge.
NEGLIGIBLE_RATE = 1e-6
NEGLIGIBLE_SPEED = 1e-6
# An error indicator of the mesh (the run record's "mesh") above this fraction of the largest value of what it
# measures is warned of. Calibrated on the bundled flights: at most 9.2e-3 on their meshes (type200-3s, whose
# rates are within 4 %); type200-3s at 96 elements per interval gives 3.7e-2 with rates 60 % off (the
# indicator underestimates: it is a warning, not an error bound).
WARN_JUMP = 2e-2
# the first-order discretisations of the state-time formulations, generic over a model's point law
GENERIC_FORMULATIONS = {"cg": "statetime.fem.first_order:FirstOrderCG", "dg": "statetime.fem.first_order:FirstOrderDG"}
ROLES = ("position", "velocity", "attitude", "rate", "angle", "other")  # what a field is to the reports


@dataclass(frozen=True)
class Field:
    """One field of a model's state.

    name : its symbol ("x"); size : its number of values; unit : SI unit of each value ("m", "1");
    role : one of :data:`ROLES`; meaning : in words; components : the column names of its values
    (default ``name1 .. nameN``, or ``name`` for one value).
    """

    name: str
    size: int
    unit: str
    role: str
    meaning: str
    components: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"field {self.name!r}: role {self.role!r} is not one of {ROLES}")
        if not self.components:
            names = (self.name,) if self.size == 1 else tuple(f"{self.name}{i + 1}" for i in range(self.size))
            object.__setattr__(self, "components", names)
        if len(self.components) != self.size:
            raise ValueError(f"field {self.name!r}: {len(self.components)} component names for {self.size} values")


@dataclass(frozen=True)
class StateLayout:
    """A state vector as consecutive fields: the one place its slots are defined.

    ``layout["v"]`` is field v's slice of the state; :attr:`size` the state's length;
    :attr:`columns` the component names in state order; :attr:`units` the unit of each column.
    """

    fields: tuple[Field, ...]
    size: int = field(init=False)
    columns: tuple[str, ...] = field(init=False)
    units: tuple[str, ...] = field(init=False)
    _slices: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        slices, start = {}, 0
        for f in self.fields:
            if f.name in slices:
                raise ValueError(f"field {f.name!r} is declared twice")
            slices[f.name], start = slice(start, start + f.size), start + f.size
        object.__setattr__(self, "_slices", slices)
        object.__setattr__(self, "size", start)
        object.__setattr__(self, "columns", tuple(c for f in self.fields for c in f.components))
        object.__setattr__(self, "units", tuple(f.unit for f in self.fields for _ in range(f.size)))

    def __getitem__(self, name: str) -> slice:
        return self._slices[name]

    def of_role(self, role: str) -> tuple[Field, ...]:
        """The fields of ``role``, in state order."""
        return tuple(f for f in self.fields if f.role == role)


@dataclass(frozen=True)
class Parameter:
    """One parameter of a model, read from the scenario's ``[parameters]`` table.

    default : a number, or a tuple of numbers (then the file gives a list of as many); unit : SI unit;
    meaning : in words.
    """

    default: float | tuple[float, ...]
    unit: str
    meaning: str


@dataclass(frozen=True)
class PointLaw:
    """A model's equations as the state-time kernels call them, compiled (numba ``njit`` functions of
    float arrays, no Python objects), one definition each.

    f(t, y, p) -> y' (n_y,); jacobian(t, y, p) -> df/dy (n_y, n_y); jump(y, g, p) -> y+ - y- (n_y,), the
    increment of the pulse whose row of ``impulses`` is g, from the state just before it;
    jump_jacobian(y, g, p) -> d(y+ - y-)/dy- (n_y, n_y). parameters p (m,); impulses (H, q): one row per
    pulse of :meth:`Model.pulse_times`. ``continued``: the indices of p that continuation scales from 0
    to 1 (the rigid body's aerodynamic coefficients; empty: the law has no continuation parameter).
    """

    f: object
    jacobian: object
    jump: object
    jump_jacobian: object
    parameters: NDArray
    impulses: NDArray
    continued: tuple[int, ...] = ()

    def at_scale(self, scale: float) -> NDArray:
        """The parameters with the continued ones scaled by ``scale``, (m,)."""
        p = np.array(self.parameters, dtype=float)
        p[list(self.continued)] *= scale
        return p


class Model(abc.ABC):
    """The interface of a model (the module docstring's contract), bound to one scenario."""

    name: ClassVar[str]  # its registry key
    title: ClassVar[str]  # in words, for pages and messages
    state: ClassVar[StateLayout]  # the marching state y
    derived_columns: ClassVar[tuple[str, ...]] = ()  # what a result adds to y, per row
    record_size: ClassVar[int] = 0  # the length of what :meth:`begin_interval` returns (0: it returns None)
    # the scenario sections it reads besides the flight's (duration, pulses, solvers, output, gates,
    # limits); a file that gives another is refused, one that lacks a required one too
    sections: ClassVar[tuple[str, ...]] = ()
    # name -> its declaration: the scenario's [parameters] (Model.parameter reads one, the default where
    # the file does not give it)
    parameters: ClassVar[dict[str, Parameter]] = {}
    # the error quantities (statetime.reports.compare.metrics.QUANTITIES) its reports and gates compare; none:
    # one per field of its state, |y_f - y_f_ref|
    quantities: ClassVar[tuple[str, ...]] = ()
    # the field whose final error matches runs of different solvers in the work-precision study (what a
    # run's cost is read off the marchers' curves at); None: the first field of the state
    matched_field: ClassVar[str | None] = None
    # the events its runs take by name (statetime.results.events): name -> g(t, y)
    events: ClassVar[dict[str, Callable]] = {}
    # formulation name -> its discretisation for this model; None: the registry's own (the rigid body's)
    formulations: ClassVar[dict[str, str] | None] = GENERIC_FORMULATIONS

    def __init__(self, scenario) -> None:
        self.scenario = scenario

    def parameter(self, name: str):
        """The scenario's value of the parameter ``name`` (:attr:`parameters`): a float, or a tuple."""
        return dict(self.scenario.parameters)[name]

    @classmethod
    def validate(cls, scenario) -> None:
        """Refuse a scenario this model cannot state (a ScenarioError naming the key); called when the
        scenario is loaded. The default: every scenario whose sections validate."""
        return None

    @abc.abstractmethod
    def initial_state(self) -> NDArray:
        """y(0-), before a pulse at t = 0, shape (n_y,)."""

    def point_law(self) -> PointLaw:
        """The compiled point law (the module docstring, item 4); a model without one is flown by the
        marchers only (through :meth:`rhs` and :meth:`jump`)."""
        raise UsageError(f"model {self.name!r} gives no compiled point law: the state-time solver cannot solve it")

    def rhs(self) -> Callable[[float, NDArray], NDArray]:
        """The right-hand side f(t, y) -> y' (n_y,) between pulses (a new object per call: it may hold
        what :meth:`begin_interval` sets). The default: the point law's f."""
        law = self.point_law()
        f, p = law.f, law.at_scale(1.0)

        def rhs(t, y):
            return f(float(t), np.asarray(y, dtype=float), p)

        return rhs

    @abc.abstractmethod
    def pulse_times(self) -> NDArray:
        """The pulse times t_h (H,), s, sorted."""

    def jump(self, y: NDArray, pulses: NDArray) -> NDArray:
        """The states just after pulses ``pulses`` (n,) (indices into :meth:`pulse_times`) from the
        states just before, ``y`` (n, n_y): a new array. The default: the point law's increments."""
        law = self.point_law()
        p, y = law.at_scale(1.0), np.asarray(y, dtype=float)
        return np.array([row + law.jump(row, law.impulses[h], p) for row, h in zip(y, np.asarray(pulses), strict=True)])

    def first_guess(self, t: NDArray, y_start: NDArray) -> NDArray | None:
        """The motion from state ``y_start`` (n_y,) at t[0] to the times ``t`` (n,) of one inter-pulse
        interval, (n, n_y), in closed form where the model has one; None: the state-time solver marches
        the point law itself for a first guess."""
        return None

    def begin_interval(self, rhs, y: NDArray) -> NDArray | None:
        """Set what ``rhs`` holds fixed over the inter-pulse interval that starts at state ``y`` (n_y,)
        and return it as a record (or None: nothing)."""
        return None

    def outside(self, t: float, y: NDArray) -> str | None:
        """Why the state ``y`` (n_y,) at ``t`` (s) lies outside the model's range of validity, or None
        (the default: a model valid everywhere)."""
        return None

    def first_outside(self, t: NDArray, y: NDArray) -> str | None:
        """Why the first of the rows (t (n,), y (n, n_y)) outside the model's range of validity lies
        outside it, or None. The default asks :meth:`outside` row by row (none where it is not overridden)."""
        if type(self).outside is Model.outside:  # valid everywhere: nothing to ask row by row
            return None
        for t_row, y_row in zip(t, y, strict=True):  # a model's own check of one state at a time
            reason = self.outside(float(t_row), y_row)
            if reason is not None:
                return reason
        return None

    def initial_outside(self) -> str | None:
        """Why the initial state is outside the model's range of validity (``statetime check``), or None."""
        reason = self.outside(0.0, self.initial_state())
        return None if reason is None else f"the initial state is outside the model's range of validity: {reason}"

    def resolution(self, trajectory, mesh: dict, form) -> tuple[str | None, list[str]]:
        """Why a state-time ``mesh`` (the run record's: order, formulation, elements, element length,
        its indicators) of formulation ``form`` does not resolve this model's ``trajectory``, or None, and
        the warnings of its indicators. The default: nothing beyond the checks every model shares."""
        return None, []

    def predicted_resolution(self, form) -> str | None:
        """:meth:`resolution` before any solve (``statetime check``) on the scenario's own mesh of ``form``;
        None where nothing is predicted (the default)."""
        return None

    def spin_rate(self) -> float | None:
        """A spinning body's spin relative to the frame its state is written in (rad/s), which a run
        records for its body rates; None (the default): none."""
        return None

    def derived(self, t: NDArray, side: NDArray, y: NDArray, records: NDArray | None = None) -> NDArray:
        """The :attr:`derived_columns` at sample rows (t, side) (n,) of states ``y`` (n, n_y): (n, d);
        ``records`` (P + 1, ...): what :meth:`begin_interval` returned for each interval, or None. The
        default: none."""
        return np.empty((len(y), 0))


# name -> "module:Class"; a model is imported when asked for, so naming one costs nothing. A distribution
# of one's own adds a model by an entry point in the group "statetime.models"
# (``pendulum = mypackage.pendulum:KickedPendulum``), which scenarios can then name.
PLUGIN_GROUP = "statetime.models"
MODELS: dict[str, str] = {
    "rigid_body": "statetime.models.rigid_body.model:RigidBody",
    # the same body, its equations derived by Kane's method (sympy; the extra statetime[symbolic])
    "rigid_body_sympy": "statetime.models.rigid_body.symbolic:SymbolicRigidBody",
    # a dual-spin spacecraft: a platform and a rotor, thruster impulses (issue "A second body")
    "gyrostat": "statetime.models.gyrostat.model:Gyrostat",
}
DEFAULT = "rigid_body"  # a scenario's model unless it names one (``model = ...``)


def model_class(name: str = DEFAULT) -> type[Model]:
    """The registered model class ``name``: a built-in, or an installed distribution's entry point in
    :data:`PLUGIN_GROUP` (checked when first loaded: a subclass of :class:`Model` of that name whose state
    is a :class:`StateLayout`; PluginError naming the distribution if not)."""
    if name in MODELS:
        module, _, cls = MODELS[name].partition(":")
        return getattr(importlib.import_module(module), cls)
    plugin = plugin_models().get(name)
    if plugin is None:
        raise UsageError(f"no model named {name!r}; known: {', '.join(sorted(registered()))}")
    found = plugin.load()
    problem = contract_problem(found, name)
    if problem:
        raise PluginError(f"{plugin.describe()}: {problem}")
    return found


def plugin_models() -> dict:
    """The installed model plugins whose names may be used (:mod:`statetime.running.plugins`), not yet
    imported: name -> Plugin."""
    return plugins(PLUGIN_GROUP, tuple(MODELS))


def contract_problem(cls, name: str) -> str | None:
    """Why ``cls`` cannot be the model registered as ``name``, or None."""
    if not (isinstance(cls, type) and issubclass(cls, Model)):
        return f"names {cls!r}, which is not a subclass of statetime.models.Model"
    if getattr(cls, "name", None) != name:
        return f"its class {cls.__name__} is named {getattr(cls, 'name', None)!r}, not its entry point's {name!r}"
    if not isinstance(getattr(cls, "state", None), StateLayout):
        return f"its class {cls.__name__} declares no state (a StateLayout of Fields)"
    if getattr(cls, "__abstractmethods__", None):
        return f"its class {cls.__name__} leaves {', '.join(sorted(cls.__abstractmethods__))} abstract"
    return None


def model_of(scenario) -> Model:
    """The model of ``scenario`` (its key ``model``), bound to it."""
    return model_class(scenario.model)(scenario)


def registered() -> tuple[str, ...]:
    """The registered models' names (the choices of the scenario key ``model``): the built-ins, then
    the plugins'."""
    return (*MODELS, *plugin_models())
