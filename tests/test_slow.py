"""Slow studies (``pytest -m slow``, ``make slow``): the full refinement sweeps and a
refinement of the paper's 3 s case. Not part of CI's default run."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scenario, solved

from statetime.fem.formulation import formulation
from statetime.reports.runner.verify import refinement_sweep
from statetime.solvers import get_solver

DEFAULT_LEVELS = formulation("cg").verify_levels

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("order", [1, 2, 3])
def test_full_sweeps_galerkin(order):
    sweep = refinement_sweep(order, DEFAULT_LEVELS[order])
    for quantity, observed in sweep.observed_orders().items():
        assert abs(observed - 2 * order) < 0.3, (quantity, observed)


def test_full_sweeps_paper_kinematics():
    measured = {1: 2.0, 2: 2.0, 3: 4.0}  # nodal position/attitude orders measured with the paper's tests
    for order, expected in measured.items():
        last = refinement_sweep(order, DEFAULT_LEVELS[order], kinematics="paper").last_orders()
        for quantity in ("position", "velocity", "rotation"):
            assert abs(last[quantity] - expected) < 0.3, (order, quantity, last[quantity])


def test_sliding_converges_to_its_own_model_not_to_the_exact_one():
    own = refinement_sweep(2, DEFAULT_LEVELS[2], linearization="sliding")
    against_exact = refinement_sweep(2, DEFAULT_LEVELS[2], linearization="sliding", reference="exact")
    assert own.errors["position"][-1] < 1e-7
    plateau = against_exact.errors["position"]
    assert plateau[-1] > 0.5 * plateau[-2] and plateau[-1] > 100 * own.errors["position"][-1]


def test_type200_3s_refinement_is_fourth_order():
    sc = scenario("type200-3s")
    ref = solved("type200-3s", "scipy")  # sampled on the bundled (fine) mesh
    # 128 per interval: the coarsest mesh whose rates the checks accept (96 is unresolved, statetime.results.checks)
    coarse = get_solver("statetime").solve(sc, elements_per_interval=128, throw=True)
    fine = solved("type200-3s", "statetime")  # 192 elements per interval
    from statetime.reports.compare.metrics import error_series

    ref_coarse = get_solver("scipy").solve(sc.with_statetime(elements_per_interval=128), throw=True)
    e1 = np.abs(error_series(coarse, ref_coarse)["height"][0]).max()
    e2 = np.abs(error_series(fine, ref)["height"][0]).max()
    assert abs(np.log(e1 / e2) / np.log(192 / 128) - 4.0) < 0.5, (e1, e2)


def test_the_paper_robustness_claim_on_500_random_flights():
    """500 random flights within reports.runner.robustness.RANGES. Every flight
    that stays inside the model converges and passes the a-posteriori checks; the paper's
    "never more than 5" iterations per stage holds for most of them, not all (measured)."""
    from statetime.reports.runner.robustness import robustness, summarise

    summary = summarise(robustness(scenario("type200-3s"), count=500))
    # measured: 125 of 500 leave the model (SciPy); of the 375 others Newton converges on all, 372
    # pass the checks and 3 are flagged "unresolved" by the mesh check (the study's mesh rule
    # counts the precession only); 356 of 372 keep every stage within 5 iterations
    assert summary["cases"] == 500 and summary["counted"] >= 350
    assert set(summary["statuses"]) <= {"converged", "unresolved"}  # Newton itself never failed
    assert summary["converged"] >= 0.98 * summary["counted"]
    assert summary["within_paper_bound"] >= 0.9 * summary["converged"]
