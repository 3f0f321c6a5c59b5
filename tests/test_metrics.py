"""The error metrics: one definition each (statetime.reports.compare.metrics.QUANTITIES), read
by the pages, the gates, verify, bench and the robustness study."""

from __future__ import annotations

import numpy as np
import pytest

from statetime.models.frames import rotation_exp
from statetime.reports.compare.metrics import NODAL_QUANTITIES, PAGE_QUANTITIES, QUANTITIES, error_statistics
from statetime.reports.runner.verify import nodal_errors
from statetime.results.trajectory import Trajectory


def trajectory(name, x, v, omega, dcm):
    n = len(x)
    return Trajectory.of_rigid_body(t=np.linspace(0.0, 1.0, n), side=np.zeros(n, dtype=int), x=x, v=v, omega=omega,
                                    dcm=dcm, aero=np.zeros((n, 3)), solver=name, info={})  # fmt: skip


@pytest.fixture
def pair():
    rng = np.random.default_rng(3)
    n = 7
    x, v, omega = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    dcm = rotation_exp(rng.normal(size=(n, 3)))
    phi = np.array([[0.0, 0.0, 0.0], [1e-9, 0.0, 0.0], [0.0, 2e-12, 0.0], [0.3, 0.0, 0.4]] + [[0.0, 0.0, 1e-5]] * 3)
    target = trajectory("a", x + 1e-3, v + np.array([3e-4, 4e-4, 0.0]), omega, dcm @ rotation_exp(phi))
    return target, trajectory("b", x, v, omega, dcm), np.linalg.norm(phi, axis=1)


def test_every_quantity_is_defined_once_with_a_unit(pair):
    target, reference, _ = pair
    assert set(PAGE_QUANTITIES) | set(NODAL_QUANTITIES) <= set(QUANTITIES)
    stats = error_statistics(target, reference, tuple(QUANTITIES))
    assert set(stats) == set(QUANTITIES) and all(QUANTITIES[q].unit for q in QUANTITIES)
    assert stats["height"]["max_abs"] == pytest.approx(1e-3) and stats["position"]["max_abs"] == pytest.approx(
        np.sqrt(3) * 1e-3
    )
    assert stats["velocity"]["max_abs"] == pytest.approx(5e-4) and stats["angular_rate"]["max_abs"] == 0.0


def test_rotation_is_the_relative_rotation_angle_to_round_off(pair):
    target, reference, angles = pair
    err, _ = QUANTITIES["rotation"].error(target, reference)
    assert np.allclose(err, angles, rtol=1e-7, atol=1e-15)  # 1e-9 and 2e-12 rad resolved, not lost to arccos
    axis, _ = QUANTITIES["attitude"].error(target, reference)  # the symmetry axis d1 alone: a roll is invisible
    assert axis[1] < 1e-15 and axis[3] > 0.3


def test_verify_reads_the_same_definitions(pair):
    target, reference, _ = pair
    stats = error_statistics(target, reference, NODAL_QUANTITIES)
    assert nodal_errors(target, reference) == {q: stats[q]["max_abs"] for q in NODAL_QUANTITIES}
