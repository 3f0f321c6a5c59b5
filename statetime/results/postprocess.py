"""Build a :class:`Trajectory` from sampled states: the model's derived columns at every row."""

from __future__ import annotations

import numpy as np

from statetime.models import model_of
from statetime.results.trajectory import Trajectory


def trajectory_from_states(scenario, solver, t, side, x, v, omega, dcm, *, expansions=None, info=None) -> Trajectory:
    """Assemble a converged Trajectory (time-first arrays) with its aerodynamic columns; ``expansions``
    (P + 1, 4): each interval's sliding expansion point (the model's interval records), read only when
    the scenario's aerodynamic model slides."""
    body = model_of(scenario)
    n = len(t)
    y = np.concatenate((np.asarray(x).reshape(n, 3), np.asarray(v).reshape(n, 3), np.asarray(dcm).reshape(n, 9),
                        np.asarray(omega).reshape(n, 3)), axis=1)  # fmt: skip
    derived = body.derived(np.asarray(t, dtype=float), np.asarray(side, dtype=int), y, expansions)
    aero = derived[:, [body.derived_columns.index(c) for c in ("lift", "drag", "moment")]]
    return Trajectory(
        t=np.asarray(t, dtype=float), side=np.asarray(side, dtype=int), x=np.asarray(x), v=np.asarray(v),
        omega=np.asarray(omega), dcm=np.asarray(dcm), aero=aero, solver=solver, info=dict(info or {}),
        spin_rate=float(scenario.craft.spin_rate),
    )  # fmt: skip
