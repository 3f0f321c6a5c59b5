"""The rigid body's state-time discretisation record: mesh, quadrature tables and the body's physics."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from statetime.fem.basis import ElementTables
from statetime.fem.mesh import TemporalMesh
from statetime.models.rigid_body.aero import AeroModel, model_for
from statetime.models.rigid_body.dynamics import gravity_vector
from statetime.models.rigid_body.state import MARCHING
from statetime.quadrature import default_points
from statetime.scenario.model import formulation


@dataclass(frozen=True)
class Problem:
    """Everything the residual needs besides the unknowns; built from a resolved scenario.

    duration s; inertia (3,) kg m^2; spin_rate rad/s; gravity (3,) m/s^2 in N; x0, v0 (3,)
    in N; w0 (3,) rad/s in D; c0 (3, 3); impulses G, H (P, 3) in D components; model: the
    aerodynamic model at full scale (:meth:`aero` scales it for continuation).
    """

    mesh: TemporalMesh
    tables: ElementTables  # the formulation's: statetime.fem.rigid_body.dg.DGTables for dG
    duration: float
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
    model: AeroModel

    @classmethod
    def from_scenario(cls, scenario, boundaries: NDArray | None = None) -> Problem:
        """The discretisation that ``scenario``'s ``[statetime]`` settings describe (on the element
        ``boundaries`` of an adapted mesh, if given: :meth:`TemporalMesh.from_scenario`)."""
        st = scenario.statetime
        mesh = TemporalMesh.from_scenario(scenario, boundaries)
        points = st.quadrature_points or default_points(mesh.order)
        init, craft = scenario.initial, scenario.craft
        _, g_imp, h_imp = scenario.pulses.arrays()
        return cls(
            mesh=mesh,
            tables=formulation(mesh.formulation).tables(mesh.order, points, st.kinematics),
            duration=scenario.duration,
            mass=craft.mass,
            inertia=np.asarray(craft.inertia, dtype=float),
            spin_rate=craft.spin_rate,
            gravity=gravity_vector(scenario.environment.gravity),
            x0=np.asarray(init.position, dtype=float),
            v0=np.asarray(init.velocity, dtype=float),
            w0=np.asarray(init.angular_velocity, dtype=float),
            c0=np.asarray(init.dcm, dtype=float),
            linear_impulse=g_imp,
            angular_impulse=h_imp,
            model=model_for(scenario),
        )

    @functools.cached_property
    def prepared(self):
        """What the formulation precomputes once for this discretisation (its own data, read only
        by its own hooks: :meth:`statetime.fem.formulation.Formulation.prepare`)."""
        return self.formulation.prepare(self)

    def aero(self, scale: float) -> AeroModel:
        """The aerodynamic model with every coefficient scaled by ``scale`` (continuation)."""
        return self.model.scaled(scale)

    @property
    def state(self):
        """The model's state layout (:data:`statetime.models.rigid_body.state.MARCHING`), what sampling returns."""
        return MARCHING

    @property
    def formulation(self):
        """The formulation (:class:`statetime.fem.formulation.Formulation`) of the mesh."""
        return formulation(self.mesh.formulation, self.mesh.model)

    def prescribed_node(self) -> NDArray:
        """Node 0's values: the initial state in the formulation's layout, (n_s,)."""
        return self.formulation.prescribed_node(self)
