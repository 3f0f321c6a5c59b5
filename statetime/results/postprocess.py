"""Build a :class:`Trajectory` from sampled states: the model's derived columns at every row."""

from __future__ import annotations

import numpy as np

from statetime.models import model_of
from statetime.results.trajectory import Trajectory


def trajectory_from_states(scenario, solver, t, side, y, *, expansions=None, info=None) -> Trajectory:
    """Assemble a converged Trajectory of the model's states ``y`` (n, n_y) at rows (t, side) (n,) with
    its derived columns (the rigid body's speed and aerodynamic loads); ``expansions`` (P + 1, 4): each
    interval's sliding expansion point (the model's interval records), read only when the scenario's
    aerodynamic model slides."""
    body = model_of(scenario)
    t, side = np.asarray(t, dtype=float), np.asarray(side, dtype=int)
    y = np.asarray(y, dtype=float).reshape(len(t), body.state.size)
    derived = np.asarray(body.derived(t, side, y, expansions), dtype=float).reshape(len(t), len(body.derived_columns))
    return Trajectory(t=t, side=side, y=y, derived=derived, solver=solver, info=dict(info or {}),
                      spin_rate=body.spin_rate(), model=scenario.model)  # fmt: skip
