"""The rigid body's own state-time discretisation (docs/formulation.md, sections 2-6): its cG and dG
formulations (:mod:`.cg`, :mod:`.dg`), their element kernels at the Gauss points (:mod:`.element`,
:mod:`.gauss`: the despun frame, cG's second-order kinematics and the Galerkin kinematics of C, the
sliding loads), its discretisation record (:mod:`.problem`), its first guesses and reading of a nodal
solution (:mod:`.formulation`) and its goal-oriented error estimate (:mod:`.estimate`).

It is the model's own, as :mod:`statetime.models.rigid_body` is: the registry names its classes
(:data:`statetime.scenario.model.FORMULATIONS`), and the generic discretisation of
:mod:`statetime.fem` reaches it only through the :class:`statetime.fem.formulation.Formulation`
interface, never by an import (pyproject.toml's contract "the generic discretisation imports no model").
"""
