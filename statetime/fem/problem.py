"""One state-time discretisation of a scenario: the record its formulation solves.

Each formulation names its record (:attr:`statetime.fem.formulation.Formulation.problem_type`): the
rigid body's :class:`statetime.fem.rigid_body.problem.Problem`, a point law's
:class:`statetime.fem.first_order.FirstOrderProblem`. Either holds the mesh (``mesh``), the element tables
(``tables``), the flight's duration and what the formulation's kernels read, and answers ``formulation``,
``prepared``, ``state`` (the model's state layout), ``aero(scale)`` (the law at a continuation scale) and
``prescribed_node()``; the generic discretisation reads a record only through these.
"""

from __future__ import annotations

from numpy.typing import NDArray

from statetime.scenario.model import formulation


def problem_for(scenario, boundaries: NDArray | None = None):
    """The discretisation that ``scenario``'s ``[statetime]`` settings describe, as its formulation's
    record (on the element ``boundaries`` of an adapted mesh, if given:
    :meth:`statetime.fem.mesh.TemporalMesh.from_scenario`)."""
    form = formulation(scenario.statetime.formulation, scenario.model)
    return form.problem_type.from_scenario(scenario, boundaries)
