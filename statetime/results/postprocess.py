"""Build a :class:`Trajectory` from sampled states: aerodynamic columns at every row."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from statetime.physics.aero import model_for
from statetime.results.trajectory import Trajectory
from statetime.sampling import interval_index


def aero_at_samples(scenario, t, side, v, dcm, expansions: NDArray | None) -> NDArray:
    """(L, D, M) at each sample, shape (n, 3).

    ``expansions`` has shape (P + 1, 4): per interval the sliding expansion point (v_h (3),
    c_h); it is read only when the scenario's model is sliding.
    """
    model = model_for(scenario)
    expansion = None
    if model.sliding_active:
        idx = interval_index(t, side, np.asarray(scenario.pulses.times))
        expansion = (expansions[idx, :3], expansions[idx, 3])  # each row's own interval
    return model.quantities(v, dcm[:, 0, 0], expansion)


def trajectory_from_states(scenario, solver, t, side, x, v, omega, dcm, *, expansions=None, info=None) -> Trajectory:
    """Assemble a converged Trajectory (time-first arrays) with its aerodynamic columns."""
    aero = aero_at_samples(scenario, t, side, v, dcm, expansions)
    return Trajectory(
        t=np.asarray(t, dtype=float), side=np.asarray(side, dtype=int), x=np.asarray(x), v=np.asarray(v),
        omega=np.asarray(omega), dcm=np.asarray(dcm), aero=aero, solver=solver, info=dict(info or {}),
        spin_rate=float(scenario.craft.spin_rate),
    )  # fmt: skip
