"""Constants of one state-time discretisation: mesh, quadrature tables and physics."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from statetime import aero as aero_model
from statetime.dynamics import gravity_vector
from statetime.fem.basis import ElementTables, default_points, element_tables
from statetime.fem.mesh import TemporalMesh


@dataclass(frozen=True)
class Problem:
    """Everything the residual needs besides the unknowns.

    inertia (3,) kg m^2; spin_rate rad/s; gravity (3,) m/s^2 in N; x0, v0 (3,) in N;
    w0 (3,) rad/s in D; c0 (3, 3); impulses G, H (P, 3) in D components.
    """

    scenario: object
    mesh: TemporalMesh
    tables: ElementTables
    mass: float
    inertia: NDArray
    spin_rate: float
    gravity: NDArray
    x0: NDArray
    v0: NDArray
    w0: NDArray
    c0: NDArray
    linear_impulse: NDArray
    angular_impulse: NDArray
    sliding: bool

    @classmethod
    def from_scenario(cls, scenario, *, order=None, elements_per_interval=None, kinematics=None,
                      quadrature_points=None) -> Problem:  # fmt: skip
        st = scenario.statetime
        mesh = TemporalMesh.from_scenario(scenario, order=order, elements_per_interval=elements_per_interval)
        points = quadrature_points or st.quadrature_points or default_points(mesh.order)
        init, craft = scenario.initial, scenario.craft
        _, g_imp, h_imp = scenario.pulses.arrays()
        return cls(
            scenario=scenario,
            mesh=mesh,
            tables=element_tables(mesh.order, points, kinematics or st.kinematics),
            mass=craft.mass,
            inertia=np.asarray(craft.inertia, dtype=float),
            spin_rate=craft.spin_rate,
            gravity=gravity_vector(scenario),
            x0=np.asarray(init.position, dtype=float),
            v0=np.asarray(init.velocity, dtype=float),
            w0=np.asarray(init.angular_velocity, dtype=float),
            c0=np.asarray(init.dcm, dtype=float),
            linear_impulse=g_imp,
            angular_impulse=h_imp,
            sliding=scenario.aero.active and scenario.aero.linearization == "sliding",
        )

    def aero(self, scale: float) -> aero_model.AeroConstants:
        """Aerodynamic constants with every coefficient scaled by ``scale`` (continuation)."""
        return aero_model.AeroConstants.from_scenario(self.scenario, scale)

    def prescribed_node(self) -> NDArray:
        """Node 0's values (x0, q0 = 0, C0), shape (15,)."""
        return np.concatenate((self.x0, np.zeros(3), self.c0.ravel()))
