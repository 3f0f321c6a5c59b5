"""Exudyn reference: the real spinning rigid body, independent of the despun trick.

A free rigid body (``NodeRigidBodyRotVecLG`` + ``ObjectRigidBody``) spins at its full
absolute rate; gravity is a ``LoadMassProportional``; aerodynamics are body-fixed
``LoadForceVector`` / ``LoadTorqueVector`` loads with Python user functions. Pulses are
velocity jumps written into the ODE2 velocity coordinates of the initial configuration
between ``SolveDynamic`` segments (``updateInitialValues=True``). Results are converted to
the despun frame at the boundary of this adapter: ^N C^D = ^N C^B R1(spin_rate t)^T and
omega = R1(spin_rate t) Omega_B - spin_rate d1.
"""

from __future__ import annotations

import math

import numpy as np

from statetime import aero as aero_model
from statetime.errors import SolverError
from statetime.frames import rotation_about_axis1
from statetime.pointwise import PointAero
from statetime.postprocess import initial_expansion, trajectory_from_states
from statetime.pulses import rate_jump
from statetime.runinfo import measured
from statetime.sampling import sample_grid
from statetime.trajectory import Trajectory

SOLVER = "exudyn"
ADAPTIVE = ("DOPRI5", "ODE23")
ATOL_PER_RTOL = 1e-2  # atol = rtol * 1e-2 for the adaptive integrators (never atol == rtol)


def solve(scenario, *, integrator: str | None = None, step: float | None = None, throw: bool = False) -> Trajectory:
    """Simulate ``scenario`` with Exudyn and sample it on the scenario's grid.

    Parameters
    ----------
    scenario : Scenario
    integrator, step : override ``[reference] exudyn_integrator`` / ``exudyn_step`` (s).
    throw : raise :class:`SolverError` instead of returning a failed Trajectory.
    """
    ref = scenario.reference
    integrator = integrator or ref.exudyn_integrator
    step = step or ref.exudyn_step
    info = {"settings": {"integrator": integrator, "step": step}}
    if integrator in ADAPTIVE:
        info["settings"]["rtol"] = ref.exudyn_rtol
    try:
        with measured(info):
            t, side, x, v, omega, dcm, expansions = _simulate(scenario, integrator, step, ref.exudyn_rtol)
    except SolverError as exc:
        if throw:
            raise
        return Trajectory.failed(SOLVER, str(exc), info)
    sliding = scenario.aero.linearization == "sliding"
    return trajectory_from_states(
        scenario, SOLVER, t, side, x, v, omega, dcm, expansions=expansions if sliding else None, info=info
    )


class _Model:
    """The Exudyn system of one scenario and the state the load user functions read."""

    def __init__(self, scenario, integrator: str, step: float, rtol: float) -> None:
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
        self.ac = aero_model.AeroConstants.from_scenario(scenario)
        self.point_aero = PointAero(self.ac)
        self._torque_cache = (None, [0.0, 0.0, 0.0])
        self.step = step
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
        if self.ac.active:
            marker = mbs.AddMarker(MarkerNodeRigid(nodeNumber=self.node))
            mbs.AddLoad(LoadForceVector(markerNumber=marker, loadVector=[0, 0, 0], bodyFixed=True,
                                        loadVectorUserFunction=self._force))  # fmt: skip
            mbs.AddLoad(LoadTorqueVector(markerNumber=marker, loadVector=[0, 0, 0], bodyFixed=True,
                                         loadVectorUserFunction=self._torque))  # fmt: skip
        mbs.Assemble()
        ss = self.settings = exu.SimulationSettings()
        ss.timeIntegration.verboseMode = 0
        ss.solution.file.write = False
        ss.show.computationTime = False
        ss.show.statistics = False
        ss.timeIntegration.solverType = getattr(exu.DynamicSolverType, integrator)
        self.solver_type = ss.timeIntegration.solverType
        if integrator in ADAPTIVE:
            ss.timeIntegration.automaticStepSize = True
            ss.timeIntegration.relativeTolerance = rtol
            ss.timeIntegration.absoluteTolerance = rtol * ATOL_PER_RTOL
            ss.timeIntegration.minimumStepSize = 1e-12

    # -- loads: D-frame aerodynamics turned into body components, B = D turned by spin t.
    # Exudyn evaluates the force, then the torque, at each stage: the force call computes
    # both and leaves the torque for the call that follows at the same time and state.
    def _force(self, mbs, t, load):
        out = self.exu.OutputVariableType
        vx, vy, vz = mbs.GetNodeOutput(self.node, out.Velocity)
        c11 = mbs.GetNodeOutput(self.node, out.RotationMatrix)[0]
        lift, drag, moment = self.point_aero(vx, vy, vz, c11)
        c, s = math.cos(self.spin * t), math.sin(self.spin * t)
        # R1(spin t)^T applied to F_D = (-D, -L, 0) and M_D = (0, 0, M)
        self._torque_cache = (t, [0.0, s * moment, c * moment])
        return [-drag, -c * lift, s * lift]

    def _torque(self, mbs, t, load):
        cached_t, torque = self._torque_cache
        if cached_t != t:
            self._force(mbs, t, load)
            torque = self._torque_cache[1]
        return torque

    # -- time integration
    def advance(self, t0: float, t1: float) -> None:
        ti = self.settings.timeIntegration
        ti.startTime, ti.endTime = t0, t1
        ti.numberOfSteps = max(1, math.ceil((t1 - t0) / self.step * (1 - 1e-12)))
        if ti.automaticStepSize:
            ti.initialStepSize = min(self.step, t1 - t0)
        ok = self.exu.SolveDynamic(self.mbs, self.settings, solverType=self.solver_type, updateInitialValues=True)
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
        qt[0:3] += c_nd @ np.asarray(linear_impulse) / craft.mass
        qt[3:6] += rotation_about_axis1(self.spin * t).T @ rate_jump(angular_impulse, craft.inertia)
        self.mbs.systemData.SetODE2Coordinates_t(qt, configuration=cfg)


def _simulate(scenario, integrator: str, step: float, rtol: float):
    model = _Model(scenario, integrator, step, rtol)
    pulse_times, linear, angular = scenario.pulses.arrays()
    t, side = sample_grid(scenario)
    n = len(t)
    x, v, omega = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    dcm = np.empty((n, 3, 3))
    expansions = np.empty((len(pulse_times) + 1, 4))
    expansions[0] = initial_expansion(scenario)
    if model.ac.sliding and model.ac.active:
        model.point_aero.set_expansion(expansions[0, :3], expansions[0, 3])
    now, pulse = 0.0, 0
    for i in range(n):
        if t[i] > now:
            model.advance(now, t[i])
            now = t[i]
        if side[i] > 0:  # post-pulse row: apply the jump first
            model.apply_pulse(now, linear[pulse], angular[pulse])
            pulse += 1
        x[i], v[i], omega[i], dcm[i] = model.despun_state(now)
        if side[i] > 0:
            expansions[pulse] = [*v[i], dcm[i, 0, 0]]
            if model.ac.sliding and model.ac.active:
                model.point_aero.set_expansion(expansions[pulse, :3], expansions[pulse, 3])
    return t, side, x, v, omega, dcm, expansions
