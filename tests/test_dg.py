"""Discontinuous Galerkin in time (``formulation = "dg"``): the mesh layout, the exact element
Jacobian and the Newton step against finite differences, the observed orders, march = whole
flight, exactness on the ballistic flight, the checks on a coarse mesh."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scenario, solved

from statetime.fem import assembly
from statetime.fem.formulation import formulation
from statetime.fem.linear import BlockSweepSolver
from statetime.fem.mesh import TemporalMesh
from statetime.fem.rigid_body import dg
from statetime.fem.rigid_body.problem import Problem
from statetime.fem.solver import initial_guess
from statetime.fem.system import DiscreteSystem
from statetime.models.rigid_body.analytic import closed_form
from statetime.models.rigid_body.state import DG_NODE_SIZE
from statetime.reports.runner.verify import refinement_sweep
from statetime.results.checks import UNRESOLVED
from statetime.scenario.studies import order_study
from statetime.solvers import get_solver


def dg_problem(linearization="exact", order=2, elements=2, pulse_offset=0.0):
    sc = order_study(linearization, "galerkin", order, elements, "dg").with_statetime(pulse_offset=pulse_offset)
    return sc, Problem.from_scenario(sc)


@pytest.mark.parametrize("order", [0, 1, 2, 3, 4])
def test_mesh_layout(order):
    sc = scenario("type200-reduced-spin").with_statetime(formulation="dg", order=order, elements_per_interval=3)
    mesh = TemporalMesh.from_scenario(sc)
    assert mesh.stride == order + 1 and mesh.node_size == DG_NODE_SIZE == 18
    assert mesh.n_unknowns == 18 * (order + 1) * mesh.n_elements
    ends = mesh.end_nodes
    assert np.array_equal(mesh.node_times[ends], mesh.boundaries)  # every end node exactly on its boundary
    if order:  # each element's first own node at its start: two nodes per inner boundary, t- and t+
        assert np.array_equal(mesh.node_times[ends[:-1] + 1], mesh.boundaries[:-1])
    assert set(mesh.node_times[mesh.pulse_nodes]) == set(sc.pulses.times)
    assert np.all(dg.node_sides(mesh)[mesh.pulse_nodes] == -1)  # the pulse's upwind node is pre-pulse


@pytest.mark.parametrize(("linearization", "pulse_offset"), [("exact", 0.0), ("sliding", 0.0), ("exact", 0.4)])
@pytest.mark.parametrize("order", [0, 1, 2, 3, 4])
def test_element_jacobian_against_finite_differences(linearization, pulse_offset, order):
    """d re / d (every nodal value an element reads), the pulse jump's dependence on the upwind C
    (on a boundary) or on the element's own C (inside, ``pulse_offset``) included, and the sliding
    columns d re / d (V_h, c_h)."""
    sc, problem = dg_problem(linearization, order, pulse_offset=pulse_offset)
    if pulse_offset:
        xi = problem.mesh.pulse_xi  # the last interval is a little longer (its end is T, not shifted)
        assert np.allclose(xi[:-1], pulse_offset) and 0 < xi[-1] < pulse_offset
    mesh = problem.mesh
    rng = np.random.default_rng(5)
    nodal = assembly.nodal_values(problem, initial_guess(sc, problem))
    nodal[1:] += 1e-3 * rng.standard_normal(nodal[1:].shape)
    model = problem.aero(0.7)
    points = assembly.interval_expansions(problem, model, nodal)
    everything = slice(0, mesh.n_elements)
    _, je, je_ext = dg.element_terms(problem, model, nodal, points, everything, jacobian=True)
    assert np.all(je[:, order + 1] == 0.0)  # no equation in the last slot: nothing shared with the next element
    eps = 1e-6
    worst, scale = 0.0, np.abs(je).max()
    for node in range(mesh.n_nodes):
        elements, slots = np.nonzero(mesh.element_nodes == node)
        for j in range(DG_NODE_SIZE):
            plus, minus = nodal.copy(), nodal.copy()
            plus[node, j] += eps
            minus[node, j] -= eps
            up = dg.element_terms(problem, model, plus, points, everything, jacobian=False)[0]
            down = dg.element_terms(problem, model, minus, points, everything, jacobian=False)[0]
            fd = (up - down) / (2 * eps)
            for e, s in zip(elements, slots, strict=True):
                worst = max(worst, np.abs(je[e, :, :, s, j] - fd[e]).max())
    assert worst < 1e-7 * scale
    if linearization == "sliding":
        v_h, c_h, _ = dg.expansion_points(problem, model, nodal)
        for s in range(2):
            shifted = []
            for sign in (1, -1):
                v, c = v_h.copy(), c_h.copy()
                if s == 0:
                    v *= (1 + sign * eps / np.linalg.norm(v, axis=1))[:, None]  # V_h = |v_h| moves by eps
                else:
                    c += sign * eps
                shifted.append(dg.element_terms(problem, model, nodal, model.expansion_values(v, c), everything,
                                                jacobian=False)[0])  # fmt: skip
            fd = (shifted[0] - shifted[1]) / (2 * eps)
            assert np.abs(je_ext[..., s] - fd).max() < 1e-6 * np.abs(fd).max()


@pytest.mark.parametrize("linearization", ["exact", "sliding"])
def test_block_sweep_solves_the_newton_system(linearization):
    """The sweep's step x with J x = r, checked against the residual's own directional derivative:
    kernels, pulse jumps, the block split and the sliding coupling S_j together."""
    sc, problem = dg_problem(linearization, 2, 3)
    rng = np.random.default_rng(3)
    u = initial_guess(sc, problem) + 1e-4 * rng.standard_normal(problem.mesh.n_unknowns)
    nodal = assembly.nodal_values(problem, u)
    system = DiscreteSystem(problem, problem.aero(0.8), nodal)
    r = system.residual(u)
    x = BlockSweepSolver().step(system, u, r)
    eps = 1e-7 / np.abs(x * system.col_scale).max()
    jx = (system.residual(u + eps * x) - system.residual(u - eps * x)) / (2 * eps)
    assert np.abs((jx - r) * system.row_scale).max() < 1e-6 * np.abs(r * system.row_scale).max()


@pytest.mark.parametrize("order", [0, 1, 2, 3, 4])
def test_observed_orders_at_the_nodes(order):
    """dG(k) superconverges at the element ends: 2k + 1 for every quantity, the attitude too
    (measured 1.00, 2.99-3.00, 4.98-5.00, 6.94-6.98 on the full levels; 8.90-8.98 for k = 4 on 1, 2, 3)."""
    sweep = refinement_sweep(order, formulation("dg").verify_quick_levels[order], formulation="dg")
    for quantity, observed in sweep.observed_orders().items():
        assert abs(observed - (2 * order + 1)) < 0.3, (quantity, observed, sweep.errors[quantity])


def test_observed_order_between_the_nodes():
    """Between the nodes the polynomials themselves: k + 1 (measured 3.0-3.05 at k = 2)."""
    sweep = refinement_sweep(2, formulation("dg").verify_quick_levels[2], formulation="dg", where="interior")
    for quantity, observed in sweep.observed_orders().items():
        assert abs(observed - 3.0) < 0.3, (quantity, observed)


def test_ballistic_pulses_exact_to_round_off():
    """No aerodynamics: v is linear between pulses, so dG(k >= 1) is exact, pulses (jumps of the
    upwind value) included."""
    sc = scenario("ballistic-pulses").with_statetime(formulation="dg", order=1)
    traj = get_solver("statetime").solve(sc, throw=True)
    cf = closed_form(sc, traj.t, traj.side, gravity=True)
    assert np.abs(traj.x - cf.x).max() < 1e-12 and np.abs(traj.v - cf.v).max() < 1e-12
    assert np.abs(traj.dcm - cf.dcm).max() < 1e-13


DG_BUNDLED = ("ballistic-pulses", "torque-free-top", "tumbling-brick", "type200-reduced-spin", "type200-3s",
              "type200-3s-sliding", "type200-3s-cubic")  # fmt: skip


@pytest.mark.parametrize("name", DG_BUNDLED)
def test_sweep_gives_the_whole_flight_solution_within_the_scenarios_gates(name):
    """The march solves the same dG equations window by window: the same solution to 1e-10; and
    dG on each bundled scenario's own mesh passes that scenario's gates against SciPy (set from
    cG's measured errors: dG(2) is closer on every one, `statetime suite --set
    statetime.formulation=dg`)."""
    from statetime.reports.compare.metrics import evaluate_gates, scenario_metrics

    sc = scenario(name).with_statetime(formulation="dg")
    newton = get_solver("statetime").solve(sc, throw=True)
    runs = {"statetime": newton, "scipy": solved(name, "scipy")}
    gates = evaluate_gates(sc, scenario_metrics(runs), runs)
    assert len(gates) and gates["passed"].all(), gates[["gate", "value", "limit"]].to_string()
    sweep = get_solver("statetime").solve(sc.with_statetime(strategy="sweep"), throw=True)
    assert newton.info["formulation"] == "dg" and sweep.info["sweep"]["windows"] >= 1
    for field in ("x", "v", "omega", "dcm"):
        a, b = getattr(newton, field), getattr(sweep, field)
        assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max() + 1e-12, field


def test_a_pulse_inside_an_element_is_carried_by_the_weak_form():
    """pulse_offset puts each pulse inside its element: the mesh no longer has a boundary there, the
    ballistic flight's velocity still takes the whole jump (tested with phi = 1, the element's end
    value carries it exactly), and the position is off by the jump smeared over one element."""
    sc = scenario("ballistic-pulses").with_statetime(formulation="dg", order=2, pulse_offset=0.5)
    mesh = TemporalMesh.from_scenario(sc)
    assert not set(mesh.boundaries) & set(sc.pulses.times)
    traj = get_solver("statetime").solve(sc, throw=True)
    cf = closed_form(sc, traj.t, traj.side, gravity=True)
    assert np.abs(traj.v - cf.v).max() < 1e-12  # at the boundaries: v is exact again after its element
    assert 0 < np.abs(traj.x - cf.x).max() < 1e-3


def test_a_coarse_mesh_is_flagged_not_reported():
    """dG(1) on the paper's mesh damps the unresolved precession: the check refuses the result."""
    sc = scenario("type200-3s").with_statetime(formulation="dg", order=1)
    traj = get_solver("statetime").solve(sc)
    assert traj.status == UNRESOLVED and "amplitude error (dG damping)" in traj.message


@pytest.mark.parametrize("order", [0, 1, 2, 3, 4])
def test_the_resolution_check_uses_dgs_own_pade_error(order):
    """dG(k) advances y' = z y by the (k, k + 1) Pade approximant (Radau IIA): the check's constant is
    its error constant, and the power 2k + 2 (cG's: 2k + 1)."""
    from math import factorial

    from statetime.fem.formulation import formulation

    dg = formulation("dg")
    constant = factorial(order) * factorial(order + 1) / (factorial(2 * order + 1) * factorial(2 * order + 2))
    assert dg.error_constants[order] == pytest.approx(constant, rel=1e-15)
    assert dg.error_power(order) == 2 * order + 2
    assert dg.phase_error(0.5, order, 10) == pytest.approx(10 * constant * 0.5 ** (2 * order + 2))


@pytest.mark.parametrize(("order", "elements"), [(1, 200), (2, 100)])
def test_dgs_damping_of_the_precession_is_the_pade_estimate(order, elements):
    """On the torque-free top the exact transverse rate keeps its magnitude; dG(k) loses
    n_e C_k (lambda h)^(2k+2) of it, the amount the resolution check estimates (measured: 2.43e-2
    against 2.48e-2 predicted at k = 1, 7.34e-4 against 7.51e-4 at k = 2)."""
    from statetime.fem.dg import DG_PADE_ERROR
    from statetime.models.rigid_body.analytic import transverse_rate

    sc = scenario("torque-free-top").with_statetime(formulation="dg", order=order, elements_per_interval=elements)
    w = get_solver("statetime").solve(sc, throw=True).omega
    lam = transverse_rate(w[0, 0], np.asarray(sc.craft.inertia), sc.craft.spin_rate)
    predicted = elements * DG_PADE_ERROR[order] * (abs(lam) * sc.duration / elements) ** (2 * order + 2)
    measured = 1 - np.linalg.norm(w[-1, 1:]) / np.linalg.norm(w[0, 1:])
    assert measured == pytest.approx(predicted, rel=0.05)
