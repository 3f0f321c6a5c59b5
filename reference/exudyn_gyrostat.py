"""Exudyn's multibody model of the gyrostat (statetime.models.gyrostat): two rigid bodies, the platform
and the rotor, joined by Exudyn's revolute joint, in minimal coordinates (``ObjectKinematicTree``).

The platform turns freely about its mass centre through three revolute joints of massless links (angles
q0 about n3, q1 about the next x, q2 about the next y: C = Rz(q0) Rx(q1) Ry(q2), the platform's inertia on
the last), and the rotor on a fourth revolute joint about its axis a (angle q3 = phi, its rate s). Exudyn
forms the tree's mass matrix and gyroscopic terms itself (Featherstone's algorithms): nothing of the
gyrostat's equations is written here. A thruster firing is a jump of the joint rates by Exudyn's own mass
matrix, dq' = M(q)^-1 Q, Q = (E(q)^T dH, 0) the impulse's generalized impulse (E(q): the platform's
angular velocity in B per joint rate, w = E q'), between ``SolveDynamic`` segments
(``updateInitialValues=True``) as the rigid body's reference jumps its velocities. The rotor's
transverse moment is half its axial one (a disc; the motion does not depend on it: it is part of the
whole's inertia, the platform's is the rest). The joint angles stay far from gimbal lock while the
platform's axis b3 stays within 60 degrees of n3 (checked: a flight that leaves that cone fails).
"""

from __future__ import annotations

import math

import numpy as np

from statetime.errors import SolverError
from statetime.models.gyrostat.model import C_, PHI, SIZE, W_, Gyrostat, S
from statetime.reference.exudyn_common import deferred_signals, simulation_settings, solve_segment

MAX_TILT = math.radians(60.0)  # the joint angle q1 or q2 beyond which the Euler angles are refused


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def attitude(q: np.ndarray) -> np.ndarray:
    """C = ^N C^B of joint angles q (the first three), (3, 3)."""
    return _rz(q[0]) @ _rx(q[1]) @ _ry(q[2])


def rate_map(q: np.ndarray) -> np.ndarray:
    """E(q) (3, 3): the platform's angular velocity in B per joint rate of the first three joints."""
    rx_t, ry_t = _rx(q[1]).T, _ry(q[2]).T
    return np.column_stack((ry_t @ rx_t @ np.array([0.0, 0.0, 1.0]), ry_t @ np.array([1.0, 0.0, 0.0]),
                            np.array([0.0, 1.0, 0.0])))  # fmt: skip


def axis_frame(axis: np.ndarray) -> np.ndarray:
    """A rotation whose third column is the unit vector ``axis``: the rotor joint's frame in B."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


class GyrostatTree:
    """The Exudyn system of one gyrostat scenario, its joint coordinates and the budget's pre-step watch."""

    def __init__(self, scenario, integrator: str, step: float, rtol: float, budget) -> None:
        import exudyn as exu
        from exudyn.itemInterface import NodeGenericODE2, ObjectKinematicTree

        self.exu, self.budget, self.step = exu, budget, step
        self.stopped: str | None = None
        self.interrupt: int | None = None  # set by exudyn_common.deferred_signals
        body = Gyrostat(scenario)
        p = body.law_parameters()
        inertia, rotor, axis = p[0:3], float(p[3]), p[4:7]
        frame = axis_frame(axis)
        rotor_inertia = np.diag([0.5 * rotor, 0.5 * rotor, rotor])  # in the rotor joint's frame
        platform = np.diag(inertia) - frame @ rotor_inertia @ frame.T
        y0 = body.initial_state()
        if not np.allclose(y0[C_], np.eye(3).ravel()):
            raise SolverError("Exudyn's gyrostat tree starts from C = I")
        rates = np.concatenate((np.linalg.solve(rate_map(np.zeros(3)), y0[W_]), [y0[S]]))
        self.sc = exu.SystemContainer()
        mbs = self.mbs = self.sc.AddSystem()
        joints = NodeGenericODE2(referenceCoordinates=[0.0] * 4, initialCoordinates=[0.0] * 4,
                                 initialCoordinates_t=list(rates), numberOfODE2Coordinates=4)  # fmt: skip
        self.node = mbs.AddNode(joints)
        rotor_joint = exu.HT()
        rotor_joint.rotation = frame  # the rotor turns about the joint frame's z: the axis a
        zero = np.zeros((3, 3))
        types = exu.JointType
        mbs.AddObject(ObjectKinematicTree(
            nodeNumber=self.node, jointTypes=[types.RevoluteZ, types.RevoluteX, types.RevoluteY, types.RevoluteZ],
            linkParents=[-1, 0, 1, 2], jointHTs=[exu.HT(), exu.HT(), exu.HT(), rotor_joint],
            linkInertiasCOM=exu.Matrix3DList([zero, zero, platform, rotor_inertia]),
            linkCOMs=exu.Vector3DList([[0.0, 0.0, 0.0]] * 4), linkMasses=[0.0, 0.0, 1.0, 1.0], gravity=[0.0, 0.0, 0.0],
        ))  # fmt: skip
        mbs.SetPreStepUserFunction(self._prestep)
        mbs.Assemble()
        self.settings = simulation_settings(exu, integrator, rtol)
        self.solver_type = self.settings.timeIntegration.solverType

    def _prestep(self, mbs, t) -> bool:
        self.stopped = self.budget.tick(t=t)
        return self.stopped is None and self.interrupt is None  # False stops SolveDynamic

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """The joint angles and rates (4,), (4,) of the current (initial) configuration."""
        cfg, data = self.exu.ConfigurationType.Initial, self.mbs.systemData
        return (np.array(data.GetODE2Coordinates(configuration=cfg)),
                np.array(data.GetODE2Coordinates_t(configuration=cfg)))  # fmt: skip

    def state(self, t: float) -> np.ndarray:
        """The model's state y (14,) of the current configuration: C, w, phi, s."""
        q, qt = self.coordinates()
        tilt = max(abs(q[1]), abs(q[2]))
        if tilt > MAX_TILT:
            raise SolverError(f"Exudyn's gyrostat tree: the platform's joint angles reach {tilt:.3g} rad at "
                              f"t = {t:.6g} s, near the Euler angles' gimbal lock")  # fmt: skip
        y = np.empty(SIZE)
        y[C_], y[W_] = attitude(q).ravel(), rate_map(q) @ qt[:3]
        y[PHI], y[S] = q[3], qt[3]
        return y

    def advance(self, t0: float, t1: float) -> None:
        ok = solve_segment(self, t0, t1)
        if ok is None:
            return  # deferred_signals raises the interrupt on the way out
        if not ok:
            raise SolverError(f"Exudyn SolveDynamic failed on [{t0}, {t1}] s")

    def fire(self, impulse: np.ndarray) -> None:
        """A torque impulse (3,) on the platform, B components (N m s): the joint rates jump by Exudyn's
        mass matrix at the current configuration, dq' = M^-1 (E^T dH, 0)."""
        q, qt = self.coordinates()
        mass = np.asarray(self.exu.solver.ComputeLinearizedSystem(self.mbs, self.settings)[0], dtype=float)
        generalized = np.concatenate((rate_map(q).T @ np.asarray(impulse, dtype=float), [0.0]))
        cfg = self.exu.ConfigurationType.Initial
        self.mbs.systemData.SetODE2Coordinates_t(list(qt + np.linalg.solve(mass, generalized)), configuration=cfg)


def simulate(run) -> np.ndarray:
    """The gyrostat of ``run`` by Exudyn: the states (n, 14) at its sample rows (both limits at a firing)."""
    scenario, ref = run.scenario, run.scenario.reference
    tree = GyrostatTree(scenario, ref.exudyn_integrator, ref.exudyn_step, ref.exudyn_rtol, run.budget)
    _, _, angular = scenario.pulses.arrays()
    out = np.empty((len(run.t), SIZE))
    now, pulse = 0.0, 0
    with deferred_signals(tree):
        for i, (t, side) in enumerate(zip(run.t, run.side, strict=True)):
            if t > now:
                tree.advance(now, float(t))
                if tree.interrupt is not None:
                    break
                now = float(t)
            if side > 0:  # the post-pulse row: the firing first
                tree.fire(angular[pulse])
                pulse += 1
            out[i] = tree.state(now)
    return out
