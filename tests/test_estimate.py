"""Goal-oriented a-posteriori error estimates and the tolerance-driven mesh (issue 29): the estimate of
a goal's error against the true error measured with a tight SciPy reference, the adapted mesh that
reaches a tolerance, and the run that says when it cannot.

Every true error here is 1e-4 .. 1e-7 m, some 1e3 times the reference's own error (SciPy at rtol
1e-12 against 1e-13: below 1e-11 m on these flights), so an effectivity between 0.3 and 3 does not
hang on round-off; the estimates measure within 1 % of the true errors."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import build, document, scenario

import statetime
from statetime.fem.adapt import adapted
from statetime.fem.basis import lagrange, nodal_basis
from statetime.fem.mesh import TemporalMesh
from statetime.fem.rigid_body.estimate import goal_error, reported_error
from statetime.fem.rigid_body.problem import Problem
from statetime.fem.solver import solve_nodal
from statetime.models.rigid_body.aero import model_for
from statetime.models.rigid_body.dynamics import DespunRHS, despun_linearization
from statetime.scenario.model import TOLERANCE_GOALS

EFFECTIVITY = (0.3, 3.0)  # the band


@pytest.fixture(scope="module")
def flight():
    return scenario("type200-reduced-spin")


@pytest.fixture(scope="module")
def reference(flight):
    return statetime.solve(flight, "scipy", rtol=1e-12, throw=True)


def lofted():
    """type200-reduced-spin with its first five pulses only: it climbs, tops out near 0.3 s and falls."""
    doc = document("type200-reduced-spin")
    doc["pulses"] = {key: values[:5] for key, values in doc["pulses"].items()}
    return build(doc)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_the_nodal_basis_is_the_elements_lagrange_basis(order):
    """nodal_basis (any nodes, any derivative: the estimate's) against lagrange (the element tables')
    on the equally spaced nodes, and its second derivative against differences of its first."""
    xi = np.linspace(-0.1, 1.1, 13)
    values, derivs = lagrange(order, xi)
    nodes = np.linspace(0.0, 1.0, order + 1)
    np.testing.assert_allclose(nodal_basis(nodes, xi), values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(nodal_basis(nodes, xi, 1), derivs, rtol=0, atol=1e-11)
    d = 1e-4
    second = (nodal_basis(nodes, xi + d, 1) - nodal_basis(nodes, xi - d, 1)) / (2 * d)
    np.testing.assert_allclose(nodal_basis(nodes, xi, 2), second, rtol=0, atol=1e-6)


def test_every_goal_of_the_schema_is_one_the_estimate_weighs():
    """[statetime] tolerance_goal's choices (GOALS) each give the estimate its weights; another is refused."""
    from statetime.fem.rigid_body.estimate import _goal

    sc = scenario("type200-reduced-spin")
    problem = Problem.from_scenario(sc)
    nodal = problem.formulation.guess_nodes(sc, problem, slice(0, problem.mesh.n_nodes))
    for goal in TOLERANCE_GOALS:
        weights, t_goal, _, _ = _goal(problem, nodal, goal)
        assert weights.shape[0] == 18 and 0.0 < t_goal <= sc.duration and np.any(weights)
    with pytest.raises(ValueError, match="unknown goal"):
        _goal(problem, nodal, "final_speed")


@pytest.mark.parametrize("name", ["type200-3s", "type200-3s-sliding", "tumbling-brick"])
def test_the_linearisation_is_the_laws_derivative(name):
    """despun_linearization's Jacobian against central differences of the marching right-hand side."""
    sc = scenario(name)
    rhs = DespunRHS(sc, model_for(sc))
    law = rhs.aero
    states = np.random.default_rng(3).standard_normal((4, 18)) * np.r_[np.ones(3), 30 * np.ones(3), np.ones(12)]
    f, jac = np.empty((4, 18)), np.empty((4, 18, 18))
    despun_linearization(states, rhs.craft, law.law, np.atleast_2d(law.point).copy(), np.zeros(4, dtype=np.int64),
                         law.k, law.active, law.sliding, f, jac)  # fmt: skip
    for y, f_n, jac_n in zip(states, f, jac, strict=True):
        np.testing.assert_array_equal(f_n, rhs(0.0, y))
        steps = 1e-6 * np.maximum(1.0, np.abs(y))
        columns = [(rhs(0.0, y + d) - rhs(0.0, y - d)) / (2 * d.max()) for d in np.diag(steps)]
        assert np.max(np.abs(np.array(columns).T - jac_n)) < 1e-6 * max(1.0, np.max(np.abs(jac_n)))


@pytest.mark.parametrize(("formulation", "order", "elements"), [("cg", 2, 4), ("cg", 3, 4), ("dg", 1, 8), ("dg", 2, 4)])
def test_the_estimate_of_the_final_height_is_honest(flight, reference, formulation, order, elements):
    sc = flight.with_statetime(formulation=formulation, order=order, elements_per_interval=elements)
    solution = solve_nodal(sc)
    estimate = goal_error(solution.problem, solution.nodal, "final_height")
    true = reference.x[-1, 0] - estimate.value
    assert abs(true) > 1e-7  # far above the reference's own error
    assert EFFECTIVITY[0] < estimate.signed[0] / true < EFFECTIVITY[1]
    assert estimate.indicators.shape == (solution.problem.mesh.n_elements,)


@pytest.mark.parametrize("name", ["ballistic-pulses", "torque-free-top"])
def test_an_exact_height_is_estimated_exact_and_a_piecewise_constant_one_is_not(name):
    """The closed-form checks: quadratic elements hold their parabolas exactly, so the estimate must be
    round-off too (no false alarm); dG(0)'s steps miss them by centimetres, which it must see."""
    sc = scenario(name)
    height = statetime.solve(sc, "scipy", rtol=1e-12, throw=True).x[-1, 0]
    exact = solve_nodal(sc)
    assert abs(goal_error(exact.problem, exact.nodal, "final_height").estimate) < 1e-11
    steps = solve_nodal(sc.with_statetime(formulation="dg", order=0))
    estimate = goal_error(steps.problem, steps.nodal, "final_height")
    true = height - estimate.value
    assert abs(true) > 1e-3
    assert EFFECTIVITY[0] < estimate.signed[0] / true < EFFECTIVITY[1]


def test_the_final_position_and_the_apogee(reference):
    sc = lofted()
    tight = statetime.solve(sc, "scipy", rtol=1e-12, dense_output=True, events=["apogee"], throw=True)
    solution = solve_nodal(sc.with_statetime(elements_per_interval=4))
    apogee = goal_error(solution.problem, solution.nodal, "apogee")
    tops = tight.t_events[0]  # every local top; the apogee is the highest
    t_top = tops[np.argmax(tight.at(tops).x[:, 0])]
    assert abs(apogee.time - t_top) < 1e-3 and apogee.time < sc.duration - 0.1
    true = tight.at(np.array([t_top])).x[0, 0] - apogee.value
    assert abs(true) > 1e-8 and EFFECTIVITY[0] < apogee.signed[0] / true < EFFECTIVITY[1]
    position = goal_error(solution.problem, solution.nodal, "final_position")
    errors = (
        tight.x[-1]
        - solution.problem.formulation.motion(solution.problem, solution.nodal, slice(-1, None), np.ones((1, 1)))[0][
            0, 0, :3
        ]
    )
    assert EFFECTIVITY[0] < position.estimate / np.linalg.norm(errors) < EFFECTIVITY[1]


def test_an_adapted_mesh_keeps_the_pulses_and_equidistributes(flight):
    from statetime.sampling import breakpoints

    mesh = TemporalMesh.from_scenario(flight)
    same = TemporalMesh.from_scenario(flight, mesh.boundaries)
    for field in ("pulse_nodes", "element_interval", "interval_first_element", "node_times"):
        np.testing.assert_array_equal(getattr(mesh, field), getattr(same, field))
    longest = np.diff(breakpoints(flight)) / flight.statetime.elements_per_interval  # per interval
    shares = np.full(mesh.n_elements, 1e-12)
    shares[mesh.interval_first_element[3] + 5] = 1e-6  # one interval carries the error
    finer = TemporalMesh.from_scenario(flight, adapted(mesh, shares, 1e-6, 1e-8, longest))
    grown = np.bincount(finer.element_interval) // np.bincount(mesh.element_interval)
    assert grown[3] > 1 and np.all(np.delete(grown, 3) == 1)  # the others keep the starting mesh
    assert np.all(np.diff(finer.boundaries) > 0) and np.max(finer.lengths) <= np.max(longest) * (1 + 1e-9)
    # uniform shares: every interval by the uniform factor (estimate / (tolerance / 2))^(1/p)
    uniform = TemporalMesh.from_scenario(flight, adapted(mesh, np.full(mesh.n_elements, 1e-9), 1e-6, 1e-8, longest))
    factor = (1e-6 / 0.5e-8) ** (1 / 4)  # cG(2): p = 4
    assert np.all(np.bincount(uniform.element_interval) == np.ceil(38 * factor - 1e-9))
    # a mesh finer than its shares need is coarsened back, never beyond the starting mesh
    coarse = adapted(uniform, np.full(uniform.n_elements, 1e-20), 1e-20, 1e-6, longest)
    np.testing.assert_allclose(coarse, mesh.boundaries, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="pulse time"):
        TemporalMesh.from_scenario(flight, np.linspace(0.0, flight.duration, 11))


@pytest.mark.parametrize(("formulation", "strategy"), [("cg", "newton"), ("dg", "newton"), ("cg", "sweep")])
def test_a_tolerance_is_reached_and_recorded(flight, reference, formulation, strategy):
    tolerance = 1e-7
    run = statetime.solve(flight, formulation=formulation, strategy=strategy, elements_per_interval=4,
                          tolerance=tolerance, throw=True)  # fmt: skip
    record = run.info["adaptivity"]
    assert record["reached"] and len(record["cycles"]) >= 2
    assert record["cycles"][-1]["estimate"] <= tolerance < record["cycles"][0]["estimate"]
    assert [c["unknowns"] for c in record["cycles"]] == sorted(c["unknowns"] for c in record["cycles"])
    assert run.info["error_estimate"]["estimate"] <= tolerance
    # each inter-pulse interval's (the march's window's) share, summing to the estimate
    shares = run.info["error_estimate"]["interval_shares"]
    assert len(shares) == flight.pulses.count + 1
    assert abs(sum(shares) - run.info["error_estimate"]["signed"][0]) <= 1e-6 * sum(abs(v) for v in shares)
    true = abs(reference.x[-1, 0] - run.x[-1, 0])
    assert true <= 3 * tolerance
    assert run.info["mesh"]["elements"] == record["cycles"][-1]["elements"]
    # the starting mesh's sample rows are still the run's: nodes of the first mesh are nodes of the last
    assert len(run.t) == len(statetime.solve(flight, elements_per_interval=4, throw=True).t)


def test_a_tolerance_not_reached_fails_the_run(flight):
    run = statetime.solve(flight, elements_per_interval=4, tolerance=1e-12, max_adapt_cycles=1)
    assert not run.ok and "statetime.tolerance" in run.message and "1 cycles" in run.message
    assert run.info["adaptivity"]["reached"] is False


def test_a_tolerance_needs_pulses_on_boundaries():
    from statetime.errors import ScenarioError

    doc = document("type200-reduced-spin", statetime__formulation="dg", statetime__pulse_offset=0.5,
                   statetime__tolerance=1e-6)  # fmt: skip
    with pytest.raises(ScenarioError, match=r"statetime.tolerance.*pulse_offset = 0"):
        build(doc)


def test_the_problem_of_an_adapted_mesh_solves_like_any(flight):
    """A mesh given by boundaries equal to the scenario's solves to the same nodal values."""
    plain = solve_nodal(flight)
    again = Problem.from_scenario(flight, TemporalMesh.from_scenario(flight).boundaries)
    assert again.mesh.n_unknowns == plain.problem.mesh.n_unknowns


def test_the_suite_runs_a_scenario_by_tolerance_and_its_page_shows_the_mesh(tmp_path):
    from conftest import SCENARIOS

    from statetime.reports.runner.suite import run_suite

    out = tmp_path / "suite"
    settings = {"statetime.tolerance": 1e-7, "statetime.elements_per_interval": 4}
    code = run_suite([SCENARIOS / "type200-reduced-spin.toml"], out=out, solvers=["statetime", "scipy"],
                     settings=settings, allow_incomplete=True)  # fmt: skip
    folder = out / "type200-reduced-spin"
    page = (folder / "report.html").read_text()
    assert "Adapted mesh (statetime)" in page and "reached in" in page
    assert (folder / "figures" / "mesh.svg").is_file()
    assert code in (0, 1)  # the gates judge the run; the tolerance run itself converged (the page says so)


def test_check_predicts_the_cost_of_a_tolerance(capsys):
    from statetime.reports.cli import main

    assert main(["check", "type200-reduced-spin", "--set", "statetime.tolerance=1e-8"]) == 0
    out = capsys.readouterr().out
    assert "# tolerance 1e-08 m on the final height: the probe (9 elements per interval" in out
    assert "# predicted: about " in out and " cycles, about " in out


@pytest.mark.parametrize("goal", ["final_rates", "final_attitude"])
@pytest.mark.parametrize(("form", "order", "m"), [("cg", 2, 16), ("cg", 3, 8), ("dg", 2, 16), ("dg", 3, 8)])
def test_the_rates_and_attitude_goals_estimate_the_reported_error(flight, reference, goal, form, order, m):
    """Measured 1.000 for each (and on type200-3s, scripts/effectivity_study.py --goals); cG's rate goal
    without the flux recovery's term estimated its polynomial's q'(T) instead: 9.8x (cG(2)) and 359x
    (cG(3)) the reported error. True errors 5e-8 .. 4e-3, far above the reference's."""
    case = flight.with_statetime(formulation=form, order=order, elements_per_interval=m)
    solution = solve_nodal(case)
    estimate = goal_error(solution.problem, solution.nodal, goal)
    true = reported_error(goal, statetime.solve(case, throw=True), reference)
    assert true > 1e-8
    assert EFFECTIVITY[0] < estimate.estimate / true < EFFECTIVITY[1], (estimate.estimate, true)


@pytest.mark.parametrize(("goal", "tolerance"), [("final_rates", 1e-6), ("final_attitude", 1e-8)])
def test_a_tolerance_on_the_rates_or_the_attitude_is_met(flight, reference, goal, tolerance):
    run = statetime.solve(flight, elements_per_interval=4, tolerance=tolerance, tolerance_goal=goal, throw=True)
    assert run.info["adaptivity"]["reached"] and run.info["error_estimate"]["goal"] == goal
    assert reported_error(goal, run, reference) < 2 * tolerance  # measured 0.74 and 0.48 of it
