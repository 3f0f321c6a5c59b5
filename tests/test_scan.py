"""The element scan backend (issue 27, item 4): the block recurrence of a Newton step solved by an
associative scan in depth log2 N equals the block sweep, and gives way to it where composing the
element maps would lose the step."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scenario

from statetime.errors import ScenarioError
from statetime.fem import scan
from statetime.solvers import get_solver


def test_the_associative_scan_is_the_prefix_of_compositions():
    rng = np.random.default_rng(7)
    n, d = 37, 5  # an odd count: every branch of the pairwise reduction
    maps = np.eye(d) + 0.3 * rng.standard_normal((n, d, d)) / np.sqrt(d)
    offsets = rng.standard_normal((n, d))
    prefix_a, prefix_b, facts = scan.associative_scan(maps, offsets)
    a, b = np.eye(d), np.zeros(d)
    for e in range(n):  # the serial recurrence: f_e o ... o f_0
        a, b = maps[e] @ a, maps[e] @ b + offsets[e]
        np.testing.assert_allclose(prefix_a[e], a, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(prefix_b[e], b, rtol=1e-12, atol=1e-12)
    assert facts["levels"] <= 2 * int(np.ceil(np.log2(n))) and facts["amplification"] > 0


def test_the_slab_prefix_bounds_each_factor_above_its_2_norm_in_o_n2():
    """The time slabs' prefix judges a composition by cheap bounds of its factors' 2-norms (their SVDs
    would cost more than the composition): never below the 2-norm, and exact where that is easy."""
    rng = np.random.default_rng(3)
    for a in (rng.standard_normal((62, 62)), np.outer(rng.standard_normal(92), rng.standard_normal(92)),
              np.diag(rng.standard_normal(20)) @ np.diag(np.logspace(0, 9, 20))):  # fmt: skip
        bound = float(scan.norm_bound(a[None])[0])
        assert np.linalg.norm(a, 2) <= bound <= np.linalg.norm(a, "fro") * (1 + 1e-12)
    assert scan.norm_bound(np.eye(62)[None])[0] == 1.0 and scan.norm_bound(np.zeros((1, 4, 4)))[0] == 0.0


def same(a, b, tol=1e-10) -> float:
    return max(float(np.max(np.abs(getattr(a, f) - getattr(b, f)))) / float(np.max(np.abs(getattr(a, f))))
               for f in ("x", "v", "omega", "dcm"))  # fmt: skip


@pytest.mark.parametrize("formulation", ["dg", "cg"])
def test_the_scan_backend_equals_the_block_sweep(formulation):
    flight = scenario("type200-reduced-spin").with_statetime(formulation=formulation)
    block = get_solver("statetime").solve(flight, throw=True)
    scanned = get_solver("statetime").solve(flight, throw=True, linear_solver="scan")
    assert same(block, scanned) < 1e-10
    linear = scanned.info["linear"]
    elements = scanned.info["elements"]
    assert linear["swept_steps"] == 0 and 0 < linear["scan_amplification"] < scan.MAX_AMPLIFICATION
    assert linear["scan_levels"] <= 2 * int(np.ceil(np.log2(elements)))  # depth log2 N, not N


def test_a_scan_that_would_lose_the_step_is_swept_instead(monkeypatch):
    monkeypatch.setattr(scan, "MAX_AMPLIFICATION", 1.0)
    flight = scenario("type200-reduced-spin")
    block = get_solver("statetime").solve(flight, throw=True)
    scanned = get_solver("statetime").solve(flight, throw=True, linear_solver="scan")
    assert same(block, scanned) < 1e-12 and scanned.info["linear"]["swept_steps"] > 0
    assert any("steps swept instead" in w for w in scanned.info["warnings"])


def test_the_scan_takes_either_formulation_and_no_time_slabs():
    scenario("type200-reduced-spin").with_statetime(formulation="dg", linear_solver="scan")  # was 'block' only
    with pytest.raises(ScenarioError, match="formulation = 'dg' is solved only by 'block' or 'scan'"):
        scenario("type200-reduced-spin").with_statetime(formulation="dg", linear_solver="direct")


def _jax_checks() -> dict:
    """The JAX engine's checks, run in a spawned process: JAX starts threads when it loads, and the
    pytest process forks later (suite and sweep workers), which a multithreaded parent must not do."""
    rng = np.random.default_rng(7)
    n, d, m = 37, 5, 3
    maps = np.eye(d) + 0.3 * rng.standard_normal((n, d, d)) / np.sqrt(d)
    offsets, scales = rng.standard_normal((n, d)), np.exp(rng.standard_normal((n + 1, d)))
    by_numpy, numpy_facts = scan.scan_solution(maps, offsets, scales, m, engine="numpy")
    by_jax, jax_facts = scan.scan_solution(maps, offsets, scales, m, engine="jax")
    flight = scenario("type200-reduced-spin").with_statetime(formulation="dg")
    block = get_solver("statetime").solve(flight, throw=True)
    scanned = get_solver("statetime").solve(flight, throw=True, linear_solver="scan", scan_engine="jax")
    import sys

    return {"jax_loaded": "jax" in sys.modules, "dtype": str(by_jax.dtype),
            "prefix_error": float(np.max(np.abs(by_jax - by_numpy))),
            "levels": (jax_facts["levels"], numpy_facts["levels"], scan.scan_levels(n)),
            "amplification": (jax_facts["amplification"], numpy_facts["amplification"]),
            "agreement": same(block, scanned), "linear": scanned.info["linear"]}  # fmt: skip


@pytest.mark.skipif(not scan.jax_available(), reason="JAX (the extra .[accel]) is not installed")
def test_the_jax_engine_gives_the_numpy_scan_and_the_block_sweep():
    """scan_engine = "jax" runs jax.lax.associative_scan (float64, XLA) on the same maps: the same
    prefixes, levels and amplification as the NumPy scan (which mirrors its bracketing) on random
    maps, and the block sweep's solution on a dG flight (the engine does not see the formulation)."""
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(1) as pool:
        facts = pool.apply(_jax_checks)
    assert facts["jax_loaded"] and facts["dtype"] == "float64" and facts["prefix_error"] < 1e-12
    assert facts["levels"][0] == facts["levels"][1] == facts["levels"][2]
    assert facts["amplification"][0] == pytest.approx(facts["amplification"][1], rel=1e-12)
    linear = facts["linear"]
    assert facts["agreement"] < 1e-10 and linear["scan_engine"] == "jax" and linear["swept_steps"] == 0
    assert 0 < linear["scan_amplification"] < scan.MAX_AMPLIFICATION


def test_the_jax_engine_without_jax_is_a_scenario_error(monkeypatch):
    monkeypatch.setattr(scan, "jax_available", lambda: False)
    flight = scenario("type200-reduced-spin").with_statetime(linear_solver="scan", scan_engine="jax")
    with pytest.raises(ScenarioError, match=r"statetime\.scan_engine.*needs JAX"):
        get_solver("statetime").check_resources(flight)
