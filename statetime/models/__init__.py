"""The systems the solvers fly, each a unit behind one interface (:class:`statetime.models.base.Model`):
its state's fields, its marching equations and pulse map, its range of validity, its output columns
and compared quantities. The lightcraft's rigid body (:mod:`statetime.models.rigid_body`) is the first."""

from statetime.models.base import (
    DEFAULT,
    GENERIC_FORMULATIONS,
    MODELS,
    ROLES,
    Field,
    Model,
    Parameter,
    PointLaw,
    StateLayout,
    model_class,
    model_of,
    registered,
)

__all__ = [
    "DEFAULT",
    "GENERIC_FORMULATIONS",
    "MODELS",
    "ROLES",
    "Field",
    "Model",
    "Parameter",
    "PointLaw",
    "StateLayout",
    "model_class",
    "model_of",
    "registered",
]
