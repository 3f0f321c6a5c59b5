"""A third formulation for tests/test_architecture.py: one module, registered by one line. It is dG
under another name and label, so that its results can be held against dG's."""

from statetime.fem.rigid_body.dg import DiscontinuousGalerkin


class Upwind(DiscontinuousGalerkin):
    name = "upwind"
    label = "uG"
    title = "upwind Galerkin (dG, renamed)"
