"""Exudyn reference: the real spinning rigid body, independent of the despun trick.

A free rigid body (``NodeRigidBodyRotVecLG`` + ``ObjectRigidBody``) spins at its full
absolute rate; gravity is a ``LoadMassProportional``; aerodynamics are body-fixed
``LoadForceVector`` / ``LoadTorqueVector`` loads with Python user functions. Pulses are
velocity jumps written into the ODE2 velocity coordinates of the initial configuration
between ``SolveDynamic`` segments (``updateInitialValues=True``). Results are converted to
the despun frame at the boundary of this adapter: ^N C^D = ^N C^B R1(spin_rate t)^T and
omega = R1(spin_rate t) Omega_B - spin_rate d1. A pre-step user function spends the run's
budget once per step and stops the integration when it is spent (Exudyn user functions
return a flag; they cannot raise).
"""

from __future__ import annotations

import math

import numpy as np

import statetime.running.resources as resources
from statetime.errors import ResultError, SolverError
from statetime.models import Field, StateLayout
from statetime.models.frames import rotation_about_axis1
from statetime.models.rigid_body.aero import expansion_point, model_for
from statetime.models.rigid_body.model import out_of_model_message
from statetime.models.rigid_body.pulses import rate_jump, velocity_jump
from statetime.reference.exudyn_common import ADAPTIVE, deferred_signals, simulation_settings, solve_segment
from statetime.results.checks import OUT_OF_MODEL
from statetime.scenario.studies import order_study
from statetime.solvers import Run, Solver, States

# ODE2 velocity coordinates of Exudyn's NodeRigidBodyRotVecLG: translation (N) and angular velocity (B)
NODE_VELOCITY = StateLayout((Field("v", 3, "m/s", "velocity", "mass-centre velocity in N"),
                             Field("omega", 3, "rad/s", "rate", "body angular velocity, B components")))  # fmt: skip
NODE_TRANSLATION, NODE_ROTATION = NODE_VELOCITY["v"], NODE_VELOCITY["omega"]


class ExudynSolver(Solver):
    """Exudyn multibody simulation of the really spinning body (RK44 by default)."""

    name = "exudyn"
    label = "Exudyn"
    style = {"color": "C3", "lw": 1.0, "ls": ":"}
    role = "reference"
    options = {"integrator": "reference.exudyn_integrator", "step": "reference.exudyn_step",
               "rtol": "reference.exudyn_rtol"}  # fmt: skip
    # the rigid body as one free body; the gyrostat as two bodies and a revolute joint
    # (statetime.reference.exudyn_gyrostat)
    models = ("rigid_body", "gyrostat")

    def warm_up(self) -> None:
        """The compiled point loads of the load functions, once, on the study problem."""
        model = model_for(order_study(elements_per_interval=1))
        model.point_loads()(10.0, 0.1, 0.0, 0.99)

    def settings(self, run: Run) -> dict:
        ref = run.scenario.reference
        out = {"integrator": ref.exudyn_integrator, "step": ref.exudyn_step}
        if ref.exudyn_integrator in ADAPTIVE:
            out["rtol"] = ref.exudyn_rtol
        return out

    def demands(self, scenario) -> list[resources.Demand]:
        ref = scenario.reference
        out = super().demands(scenario)
        if ref.exudyn_integrator not in ADAPTIVE:  # fixed steps: known before the run
            steps = scenario.duration / ref.exudyn_step + scenario.pulses.count + 1
            what = f"{ref.exudyn_integrator} steps of {ref.exudyn_step:g} s over {scenario.duration:g} s"
            out.append(resources.Demand("reference.exudyn_step", what, steps=steps))
        return out

    def _solve(self, run: Run, info: dict) -> States:
        if run.scenario.model == "gyrostat":
            from statetime.reference.exudyn_gyrostat import simulate  # Exudyn's two bodies

            return States(y=simulate(run))
        x, v, omega, dcm, expansions = _simulate(run)
        sliding = model_for(run.scenario).sliding_active
        return States(x=x, v=v, omega=omega, dcm=dcm, expansions=expansions if sliding else None)


class _Model:
    """The Exudyn system of one scenario and the state the load user functions read."""

    def __init__(self, scenario, integrator: str, step: float, rtol: float, budget) -> None:
        import exudyn as exu
        from exudyn.rigidBodyUtilities import RotationMatrix2RotationVector
        from exudyn.utilities import (
            LoadForceVector,
            LoadMassProportional,
            LoadTorqueVector,
            MarkerBodyMass,
            MarkerNodeRigid,
            NodeRigidBodyRotVecLG,
            ObjectRigidBody,
        )  # fmt: skip

        self.exu = exu
        self.scenario = scenario
        craft, init = scenario.craft, scenario.initial
        self.spin = craft.spin_rate
        self.model = model_for(scenario)
        self.point_aero = self.model.point_loads()
        self._torque_cache = (None, [0.0, 0.0, 0.0])
        self.step = step
        self.budget = budget
        self.stopped: str | None = None  # the message of a spent budget
        # SIGINT / SIGTERM received while Exudyn integrates (deferred_signals): an exception raised
        # inside an Exudyn user function would come back as Exudyn's own error with a long trace
        self.interrupt: int | None = None
        self.left_model: str | None = None  # the message of a flight that left the model's range
        self.sc = exu.SystemContainer()
        mbs = self.mbs = self.sc.AddSystem()
        c0 = np.asarray(init.dcm)
        omega_body = np.asarray(init.angular_velocity) + np.array([self.spin, 0.0, 0.0])
        self.node = mbs.AddNode(
            NodeRigidBodyRotVecLG(
                referenceCoordinates=[*init.position, *RotationMatrix2RotationVector(c0)],
                initialVelocities=[*init.velocity, *omega_body],
            )
        )
        body = mbs.AddObject(ObjectRigidBody(mass=craft.mass, inertia=[*craft.inertia, 0, 0, 0], nodeNumber=self.node))
        mass_marker = mbs.AddMarker(MarkerBodyMass(bodyNumber=body))
        mbs.AddLoad(LoadMassProportional(markerNumber=mass_marker, loadVector=[-scenario.environment.gravity, 0, 0]))
        if self.model.active:
            marker = mbs.AddMarker(MarkerNodeRigid(nodeNumber=self.node))
            mbs.AddLoad(LoadForceVector(markerNumber=marker, loadVector=[0, 0, 0], bodyFixed=True,
                                        loadVectorUserFunction=self._force))  # fmt: skip
            mbs.AddLoad(LoadTorqueVector(markerNumber=marker, loadVector=[0, 0, 0], bodyFixed=True,
                                         loadVectorUserFunction=self._torque))  # fmt: skip
        mbs.SetPreStepUserFunction(self._prestep)
        mbs.Assemble()
        self.settings = simulation_settings(exu, integrator, rtol)
        self.solver_type = self.settings.timeIntegration.solverType

    # -- loads: D-frame aerodynamics turned into body components, B = D turned by spin t.
    # Exudyn evaluates the force, then the torque, at each stage: the force call computes
    # both and leaves the torque for the call that follows at the same time and state.
    def _force(self, mbs, t, load):
        if self.interrupt is not None:  # stopping: Exudyn may still evaluate loads on a state it resets
            return [0.0, 0.0, 0.0]
        out = self.exu.OutputVariableType
        vx, vy, vz = mbs.GetNodeOutput(self.node, out.Velocity)
        c11 = mbs.GetNodeOutput(self.node, out.RotationMatrix)[0]  # (^N C^B R1^T)_11 = (^N C^B)_11
        if not self.model.in_range(math.hypot(vx, vy, vz), c11):
            self.left_model = self.left_model or out_of_model_message(t, c11, math.hypot(vx, vy, vz))
        f1, f2, f3, m1, m2, m3 = self.point_aero(vx, vy, vz, c11)
        c, s = math.cos(self.spin * t), math.sin(self.spin * t)
        # body components: R1(spin t)^T applied to F_D and M_D
        self._torque_cache = (t, [m1, c * m2 + s * m3, c * m3 - s * m2])
        return [f1, c * f2 + s * f3, c * f3 - s * f2]

    def _torque(self, mbs, t, load):
        cached_t, torque = self._torque_cache
        if cached_t != t:
            self._force(mbs, t, load)
            torque = self._torque_cache[1]
        return torque if self.interrupt is None else [0.0, 0.0, 0.0]

    def _prestep(self, mbs, t) -> bool:
        """Once per step: spend the budget, and stop where the force function found the flight
        outside the model's range (SolveDynamic stops on False; the adapter raises after it
        returns)."""
        self.stopped = self.budget.tick(t=t)
        # False stops SolveDynamic
        return self.stopped is None and self.left_model is None and self.interrupt is None

    # -- time integration
    def advance(self, t0: float, t1: float) -> None:
        ok = solve_segment(self, t0, t1)
        if ok is None:
            return  # deferred_signals raises the interrupt on the way out
        if self.left_model:
            raise ResultError(OUT_OF_MODEL, self.left_model)
        if not ok:
            raise SolverError(f"Exudyn SolveDynamic failed on [{t0}, {t1}] s")

    def despun_state(self, t: float) -> tuple[np.ndarray, ...]:
        """x, v, omega (D), C = ^N C^D of the current (initial) configuration."""
        out, cfg = self.exu.OutputVariableType, self.exu.ConfigurationType.Initial
        get = self.mbs.GetNodeOutput
        x = np.asarray(get(self.node, out.Position, configuration=cfg))
        v = np.asarray(get(self.node, out.Velocity, configuration=cfg))
        c_nb = np.asarray(get(self.node, out.RotationMatrix, configuration=cfg)).reshape(3, 3)
        omega_body = np.asarray(get(self.node, out.AngularVelocityLocal, configuration=cfg))
        r1 = rotation_about_axis1(self.spin * t)
        omega = r1 @ omega_body - np.array([self.spin, 0.0, 0.0])
        return x, v, omega, c_nb @ r1.T

    def apply_pulse(self, t: float, linear_impulse, angular_impulse) -> None:
        """Jump the ODE2 velocities of the initial configuration: v += C G / m,
        Omega_B += R1(spin t)^T I^-1 H."""
        cfg = self.exu.ConfigurationType.Initial
        craft = self.scenario.craft
        _, _, _, c_nd = self.despun_state(t)
        qt = np.array(self.mbs.systemData.GetODE2Coordinates_t(configuration=cfg))
        qt[NODE_TRANSLATION] += velocity_jump(c_nd, linear_impulse, craft.mass)
        qt[NODE_ROTATION] += rotation_about_axis1(self.spin * t).T @ rate_jump(angular_impulse, craft.inertia)
        self.mbs.systemData.SetODE2Coordinates_t(qt, configuration=cfg)


def _simulate(run: Run):
    scenario = run.scenario
    ref = scenario.reference
    model = _Model(scenario, ref.exudyn_integrator, ref.exudyn_step, ref.exudyn_rtol, run.budget)
    pulse_times, linear, angular = scenario.pulses.arrays()
    t, side = run.t, run.side
    n = len(t)
    x, v, omega = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    dcm = np.empty((n, 3, 3))
    expansions = np.empty((len(pulse_times) + 1, 4))
    init = scenario.initial
    speed0, c11_0 = math.hypot(*init.velocity), init.dcm[0][0]
    if model.model.out_of_range(speed0, c11_0):  # the pre-step watcher sees the first step's end only
        raise ResultError(OUT_OF_MODEL, out_of_model_message(0.0, c11_0, speed0))
    expansions[0] = expansion_point(init.velocity, init.dcm)
    if model.model.sliding_active:
        model.point_aero.set_expansion(expansions[0, :3], expansions[0, 3])
    with deferred_signals(model):
        _march(model, t, side, linear, angular, x, v, omega, dcm, expansions)
    return x, v, omega, dcm, expansions


def _march(model, t, side, linear, angular, x, v, omega, dcm, expansions) -> None:
    """The pulse-to-pulse integration of :func:`_simulate`, filling its sample arrays."""
    now, pulse = 0.0, 0
    for i in range(len(t)):
        if t[i] > now:
            model.advance(now, t[i])
            if model.interrupt is not None:
                return
            now = t[i]
        if side[i] > 0:  # post-pulse row: apply the jump first
            model.apply_pulse(now, linear[pulse], angular[pulse])
            pulse += 1
        x[i], v[i], omega[i], dcm[i] = model.despun_state(now)
        if side[i] > 0:
            expansions[pulse] = expansion_point(v[i], dcm[i])
            if model.model.sliding_active:
                model.point_aero.set_expansion(expansions[pulse, :3], expansions[pulse, 3])
