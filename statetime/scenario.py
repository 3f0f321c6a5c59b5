"""Scenario files: TOML -> validated, frozen dataclasses.

Every key, default and check follows ``shared/design/contract.md``. Parsing happens once,
here; solvers receive typed objects, never dictionaries. Any problem raises
:class:`~statetime.errors.ScenarioError` naming the file and the key path.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from statetime import pulses as _pulses
from statetime._parse import Table
from statetime.errors import ScenarioError
from statetime.frames import dcm_from_tilt

AERO_MODELS = ("none", "paper")
LINEARIZATIONS = ("exact", "sliding")
KINEMATICS = ("galerkin", "paper")
LINEAR_SOLVERS = ("direct", "gmres", "splu")
NEWTON_VARIANTS = ("full", "modified")
# Exudyn's DynamicSolverType names that the reference accepts (explicit and implicit).
EXUDYN_INTEGRATORS = (
    "RK44",
    "RK33",
    "RK67",
    "DOPRI5",
    "ODE23",
    "ExplicitEuler",
    "ExplicitMidpoint",
    "GeneralizedAlpha",
    "TrapezoidalIndex2",
    "VelocityVerlet",
)
GATE_KEYS = ("height", "velocity", "drag", "angular_rate", "attitude")
ORTHONORMAL_TOL = 1e-9  # bound on |C^T C - I| and |det C - 1| for an explicit dcm
AXISYMMETRY_TOL = 1e-12  # relative bound on |I2 - I3| / I2 for a spinning body


@dataclass(frozen=True)
class Craft:
    """Rigid body: mass in kg, principal inertia [I1, I2, I3] in kg m^2 (I1 about d1),
    spin_rate in rad/s (body relative to the despun frame)."""

    mass: float
    inertia: tuple[float, float, float]
    spin_rate: float = 0.0


@dataclass(frozen=True)
class Environment:
    """Gravity (m/s^2, along -n1), air density (kg/m^3), S (m^2) and l (m)."""

    gravity: float = 9.80665
    air_density: float = 1.225
    reference_area: float = 0.01169
    reference_length: float = 0.122


@dataclass(frozen=True)
class Aero:
    """Aerodynamic model: name, linearisation and quadratic coefficients in C11."""

    model: str = "none"
    linearization: str = "exact"
    lift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drag: tuple[float, float, float] = (0.0, 0.0, 0.0)
    moment: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def active(self) -> bool:
        return self.model != "none"


@dataclass(frozen=True)
class Initial:
    """State at t = 0: position and velocity in N (m, m/s), attitude C0 = ^N C^D,
    angular velocity omega0 of D in D components (rad/s)."""

    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    dcm: tuple[tuple[float, float, float], ...]
    angular_velocity: tuple[float, float, float]


@dataclass(frozen=True)
class Pulses:
    """Pulse train: times (s, strictly increasing, inside (0, duration)), linear impulses
    G_h (N s) and angular impulses H_h (N m s), both in D components, one row per pulse."""

    times: tuple[float, ...] = ()
    linear_impulse: tuple[tuple[float, float, float], ...] = ()
    angular_impulse: tuple[tuple[float, float, float], ...] = ()

    @property
    def count(self) -> int:
        return len(self.times)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return times (P,), G (P, 3) and H (P, 3) as float arrays."""
        p = len(self.times)
        return (
            np.asarray(self.times, dtype=float).reshape(p),
            np.asarray(self.linear_impulse, dtype=float).reshape(p, 3),
            np.asarray(self.angular_impulse, dtype=float).reshape(p, 3),
        )


@dataclass(frozen=True)
class StatetimeSettings:
    """Discretisation and solver settings of the state-time method."""

    order: int = 2
    elements_per_interval: int = 12
    kinematics: str = "galerkin"
    continuation: tuple[float, ...] = (0.0, 0.5, 1.0)
    newton_tol: float = 1e-10
    max_newton: int = 25
    linear_solver: str = "direct"
    quadrature_points: int = 0  # 0: ceil((3k+1)/2) + 1
    gmres_tol: float = 1e-8  # relative; double precision floors near cond(J) * eps (1e-12 .. 1e-9)
    newton: str = "full"  # "modified": keep the factorisation while the residual contracts fast


@dataclass(frozen=True)
class ReferenceSettings:
    """Settings of the time-marching references."""

    exudyn_integrator: str = "RK44"
    exudyn_step: float = 1.0e-5
    scipy_method: str = "DOP853"
    scipy_rtol: float = 1.0e-11
    exudyn_rtol: float = 1.0e-10  # step control of Exudyn's adaptive integrators (DOPRI5, ODE23)


@dataclass(frozen=True)
class OutputSettings:
    """Sampling: ``"nodes"`` (every element boundary) or a spacing in s (float)."""

    sample: str | float = "nodes"


@dataclass(frozen=True)
class Gates:
    """CI gates, state-time against SciPy; None means not gated.

    height (m), velocity (m/s, vector), drag (relative to max |D_ref|),
    angular_rate (rad/s, vector), attitude (rad, angle between symmetry axes).
    """

    height: float | None = None
    velocity: float | None = None
    drag: float | None = None
    angular_rate: float | None = None
    attitude: float | None = None

    def items(self) -> list[tuple[str, float]]:
        return [(k, getattr(self, k)) for k in GATE_KEYS if getattr(self, k) is not None]


@dataclass(frozen=True)
class Scenario:
    """One validated scenario. Build with :func:`load_scenario` or :func:`scenario_from_dict`."""

    name: str
    duration: float
    craft: Craft
    initial: Initial
    description: str = ""
    tags: tuple[str, ...] = ()
    environment: Environment = field(default_factory=Environment)
    aero: Aero = field(default_factory=Aero)
    pulses: Pulses = field(default_factory=Pulses)
    statetime: StatetimeSettings = field(default_factory=StatetimeSettings)
    reference: ReferenceSettings = field(default_factory=ReferenceSettings)
    output: OutputSettings = field(default_factory=OutputSettings)
    gates: Gates = field(default_factory=Gates)
    source: str = field(default="<dict>", compare=False)

    def to_dict(self) -> dict:
        """Normalised content (no source path): what the content hash covers."""
        content = dataclasses.asdict(self)
        content.pop("source")
        return content

    def to_document(self) -> dict:
        """The normalised content as a TOML-like document (lists, no None) that
        :func:`scenario_from_dict` reads back into an equal scenario."""
        content = json.loads(json.dumps(self.to_dict()))
        content["gates"] = {k: v for k, v in content["gates"].items() if v is not None}
        if not content["pulses"]["times"]:
            del content["pulses"]
        return content

    @functools.cached_property
    def content_hash(self) -> str:
        """SHA-256 (first 16 hex digits) of the normalised scenario content."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def replace(self, **sections) -> Scenario:
        """Copy with whole sections or top-level keys replaced (``statetime=...``)."""
        return dataclasses.replace(self, **sections)

    def with_statetime(self, **settings) -> Scenario:
        """Copy with some ``[statetime]`` settings changed (for refinement studies)."""
        return self.replace(statetime=dataclasses.replace(self.statetime, **settings))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate one scenario TOML file.

    Raises
    ------
    ScenarioError
        If the file cannot be read or parsed, or any key is unknown, mistyped, non-finite
        or physically impossible. The message names the file and the key path.
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScenarioError(source, "", f"cannot read file ({exc.strerror})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(source, "", f"not valid TOML ({exc})") from None
    return scenario_from_dict(data, source=source, base_dir=path.parent)


def scenario_from_dict(data: dict, *, source: str = "<dict>", base_dir: Path | None = None) -> Scenario:
    """Validate a parsed TOML document (a dict) into a :class:`Scenario`."""
    top = Table(data, "", source)
    name = top.string("name", required=True)
    if not name or any(ch in name for ch in "/\\ "):
        raise ScenarioError(source, "name", "must be non-empty, without spaces or slashes")
    duration = top.number("duration", required=True, positive=True)
    description = top.string("description", default="")
    tags = tuple(top.string_list("tags", default=[]))

    craft = _craft(top.table("craft", required=True))
    environment = _environment(top.table("environment"))
    aero = _aero(top.table("aero"))
    initial = _initial(top.table("initial", required=True))
    pulses = _pulses.parse_pulses(top.table("pulses"), duration, base_dir or Path("."))
    statetime = _statetime(top.table("statetime"))
    reference = _reference(top.table("reference"))
    output = _output(top.table("output"))
    gates = _gates(top.table("gates"))
    top.finish()
    return Scenario(
        name=name,
        duration=duration,
        craft=craft,
        initial=initial,
        description=description,
        tags=tags,
        environment=environment,
        aero=aero,
        pulses=pulses,
        statetime=statetime,
        reference=reference,
        output=output,
        gates=gates,
        source=source,
    )


def _craft(t: Table) -> Craft:
    mass = t.number("mass", required=True, positive=True)
    inertia = t.vector("inertia", 3, required=True)
    for i, value in enumerate(inertia):
        if value <= 0:
            t.fail(f"inertia[{i}]", f"must be > 0, got {value}")
    for i in range(3):
        others = sum(inertia) - inertia[i]
        if inertia[i] > others * (1 + 1e-12):
            t.fail(f"inertia[{i}]", f"violates the triangle inequality ({inertia[i]} > {others})")
    spin_rate = t.number("spin_rate", default=0.0)
    if spin_rate != 0 and abs(inertia[1] - inertia[2]) > AXISYMMETRY_TOL * inertia[1]:
        t.fail("inertia[2]", "a spinning body (spin_rate != 0) must be axisymmetric: I2 == I3")
    t.finish()
    return Craft(mass=mass, inertia=tuple(inertia), spin_rate=spin_rate)


def _environment(t: Table) -> Environment:
    d = Environment()
    env = Environment(
        gravity=t.number("gravity", default=d.gravity, nonnegative=True),
        air_density=t.number("air_density", default=d.air_density, nonnegative=True),
        reference_area=t.number("reference_area", default=d.reference_area, nonnegative=True),
        reference_length=t.number("reference_length", default=d.reference_length, nonnegative=True),
    )
    t.finish()
    return env


def _aero(t: Table) -> Aero:
    aero = Aero(
        model=t.choice("model", AERO_MODELS, default="none"),
        linearization=t.choice("linearization", LINEARIZATIONS, default="exact"),
        lift=tuple(t.vector("lift", 3, default=[0.0, 0.0, 0.0])),
        drag=tuple(t.vector("drag", 3, default=[0.0, 0.0, 0.0])),
        moment=tuple(t.vector("moment", 3, default=[0.0, 0.0, 0.0])),
    )
    t.finish()
    return aero


def _initial(t: Table) -> Initial:
    position = t.vector("position", 3, default=[0.0, 0.0, 0.0])
    velocity = t.vector("velocity", 3, default=[0.0, 0.0, 0.0])
    omega = t.vector("angular_velocity", 3, default=[0.0, 0.0, 0.0])
    if t.has("dcm") and t.has("tilt_deg"):
        t.fail("dcm", "give either tilt_deg or dcm, not both")
    if t.has("dcm"):
        dcm = t.matrix("dcm", 3, 3)
        c = np.asarray(dcm)
        defect = np.linalg.norm(c.T @ c - np.eye(3))
        if defect > ORTHONORMAL_TOL or abs(np.linalg.det(c) - 1) > ORTHONORMAL_TOL:
            t.fail("dcm", f"must be orthonormal with det +1 (|C^T C - I| = {defect:.3g})")
    else:
        dcm = dcm_from_tilt(t.number("tilt_deg", default=0.0)).tolist()
    t.finish()
    return Initial(
        position=tuple(position),
        velocity=tuple(velocity),
        dcm=tuple(tuple(float(v) for v in row) for row in dcm),
        angular_velocity=tuple(omega),
    )


def _statetime(t: Table) -> StatetimeSettings:
    d = StatetimeSettings()
    order = t.integer("order", default=d.order)
    if order not in (1, 2, 3):
        t.fail("order", f"must be 1, 2 or 3, got {order}")
    continuation = tuple(t.number_list("continuation", default=list(d.continuation)))
    if not continuation or continuation[0] != 0.0 or continuation[-1] != 1.0:
        t.fail("continuation", "must start at 0.0 and end at 1.0")
    if any(b <= a for a, b in zip(continuation, continuation[1:], strict=False)):
        t.fail("continuation", "must be strictly increasing")
    settings = StatetimeSettings(
        order=order,
        elements_per_interval=t.integer("elements_per_interval", default=d.elements_per_interval, minimum=1),
        kinematics=t.choice("kinematics", KINEMATICS, default=d.kinematics),
        continuation=continuation,
        newton_tol=t.number("newton_tol", default=d.newton_tol, positive=True),
        max_newton=t.integer("max_newton", default=d.max_newton, minimum=1),
        linear_solver=t.choice("linear_solver", LINEAR_SOLVERS, default=d.linear_solver),
        quadrature_points=t.integer("quadrature_points", default=d.quadrature_points, minimum=0),
        gmres_tol=t.number("gmres_tol", default=d.gmres_tol, positive=True),
        newton=t.choice("newton", NEWTON_VARIANTS, default=d.newton),
    )
    minimum = -(-(3 * order + 1) // 2)
    if 0 < settings.quadrature_points < minimum:
        t.fail("quadrature_points", f"must be 0 (automatic) or >= {minimum} for order {order}")
    t.finish()
    return settings


def _reference(t: Table) -> ReferenceSettings:
    d = ReferenceSettings()
    settings = ReferenceSettings(
        exudyn_integrator=t.string("exudyn_integrator", default=d.exudyn_integrator),
        exudyn_step=t.number("exudyn_step", default=d.exudyn_step, positive=True),
        scipy_method=t.choice("scipy_method", ("DOP853", "RK45", "Radau", "LSODA", "BDF"), default=d.scipy_method),
        scipy_rtol=t.number("scipy_rtol", default=d.scipy_rtol, positive=True),
        exudyn_rtol=t.number("exudyn_rtol", default=d.exudyn_rtol, positive=True),
    )
    if settings.exudyn_integrator not in EXUDYN_INTEGRATORS:
        t.fail("exudyn_integrator", f"must be one of {', '.join(EXUDYN_INTEGRATORS)}")
    t.finish()
    return settings


def _output(t: Table) -> OutputSettings:
    if not t.has("sample"):
        t.finish()
        return OutputSettings()
    raw = t.raw("sample")
    if raw == "nodes":
        sample: str | float = "nodes"
    elif isinstance(raw, (int, float)) and not isinstance(raw, bool):
        sample = t.number("sample", positive=True)
    else:
        t.fail("sample", f'must be "nodes" or a positive spacing in s, got {raw!r}')
    t.finish()
    return OutputSettings(sample=sample)


def _gates(t: Table) -> Gates:
    gates = Gates(**{k: t.number(k, default=None, positive=True) for k in GATE_KEYS})
    t.finish()
    return gates
