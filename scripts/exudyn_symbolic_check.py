"""Can Exudyn's symbolic (compiled) user functions express the aerodynamic loads?

The loads depend on the node's velocity and attitude. A symbolic load user function is
recorded from the Python one with ``exudyn.advancedUtilities.ConvertFunctionToSymbolic``;
this records a velocity-dependent force F = (v1^2, 0, 0) and prints what was recorded.
With Exudyn 1.13.6 the recording is the constant [1, 0, 0] (v1 = 1 at recording time):
``mbs.GetNodeOutput`` is evaluated once, not recorded, and exudyn.symbolic has no
expression for a node's state (symbolic.pyi: Real, Vector, Matrix, VariableSet, math
functions). So the references keep Python user functions: Exudyn's honest configuration.
Run: .venv/bin/python scripts/exudyn_symbolic_check.py
"""

import exudyn as exu
from exudyn.advancedUtilities import ConvertFunctionToSymbolic
from exudyn.utilities import LoadForceVector, MarkerNodeRigid, NodeRigidBodyRotVecLG, ObjectRigidBody

mbs = exu.SystemContainer().AddSystem()
node = mbs.AddNode(NodeRigidBodyRotVecLG(referenceCoordinates=[0.0] * 6, initialVelocities=[1, 2, 3, 0, 0, 0]))
mbs.AddObject(ObjectRigidBody(mass=1.0, inertia=[1, 1, 1, 0, 0, 0], nodeNumber=node))
load = mbs.AddLoad(LoadForceVector(markerNumber=mbs.AddMarker(MarkerNodeRigid(nodeNumber=node)), loadVector=[0, 0, 0]))
mbs.Assemble()


def force(mbs, t, loadVector):
    v = mbs.GetNodeOutput(node, exu.OutputVariableType.Velocity)
    return [v[0] * v[0], 0, 0]


recorded = ConvertFunctionToSymbolic(mbs, force, "loadVectorUserFunction", itemIndex=load)
print(f"Exudyn {exu.config.Version()}: recorded {recorded['returnValue']} for F = (v1^2, 0, 0)")
print("state-dependent:", "v" in str(recorded["returnValue"]))
