"""State-time solver: basis and quadrature, exact Jacobian, unknown counts, closed forms,
observed orders from refinement sweeps, the paper's case."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import scenario, solved

from statetime.fem import assembly, band
from statetime.fem.basis import lagrange, legendre_tests
from statetime.fem.mesh import TemporalMesh
from statetime.fem.rigid_body.problem import Problem
from statetime.fem.solver import initial_guess
from statetime.models.rigid_body.analytic import closed_form
from statetime.quadrature import default_points, gauss_legendre
from statetime.reports.runner.verify import refinement_sweep
from statetime.scenario.studies import order_study
from statetime.solvers import get_solver


def solve(scenario, **options):
    return get_solver("statetime").solve(scenario, **options)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_gauss_legendre_exactness(n):
    x, w = gauss_legendre(n)
    for degree in range(2 * n):
        assert np.isclose(np.sum(w * x**degree), 1.0 / (degree + 1), rtol=1e-13)
    assert not np.isclose(np.sum(w * x ** (2 * n)), 1.0 / (2 * n + 1), rtol=1e-13)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_lagrange_basis(k):
    nodes = np.linspace(0, 1, k + 1)
    psi, dpsi = lagrange(k, nodes)
    assert np.allclose(psi, np.eye(k + 1))
    xi = np.linspace(0, 1, 17)
    psi, dpsi = lagrange(k, xi)
    assert np.allclose(psi.sum(axis=1), 1.0) and np.allclose(dpsi.sum(axis=1), 0.0, atol=1e-12)
    for degree in range(k + 1):  # reproduces polynomials up to degree k, and their derivatives
        assert np.allclose(psi @ nodes**degree, xi**degree)
        assert np.allclose(dpsi @ nodes**degree, degree * xi ** max(degree - 1, 0) if degree else 0.0)
    x, w = gauss_legendre(default_points(k))
    tests = legendre_tests(k, x)
    assert np.allclose((w[:, None] * tests).T @ tests, np.diag(1.0 / (2 * np.arange(k) + 1)))


def small_problem(linearization="exact", kinematics="galerkin", order=2):
    sc = order_study(linearization, kinematics, order, 2)
    return sc, Problem.from_scenario(sc)


@pytest.mark.parametrize("linearization", ["exact", "sliding"])
@pytest.mark.parametrize("kinematics", ["galerkin", "paper"])
@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_jacobian_against_finite_differences(linearization, kinematics, order):
    sc, problem = small_problem(linearization, kinematics, order)
    rng = np.random.default_rng(11)
    u = initial_guess(sc, problem) + 1e-3 * rng.standard_normal(problem.mesh.n_unknowns)
    r, jac = assembly.evaluate(problem, u, 0.7)
    dense = jac.csr().toarray()
    eps = 1e-6
    fd = np.empty_like(dense)
    for j in range(len(u)):
        du = np.zeros(len(u))
        du[j] = eps
        fd[:, j] = (assembly.evaluate(problem, u + du, 0.7, jacobian=False)[0]
                    - assembly.evaluate(problem, u - du, 0.7, jacobian=False)[0]) / (2 * eps)  # fmt: skip
    assert np.abs(dense - fd).max() < 1e-7 * np.abs(fd).max()
    if linearization == "sliding":
        assert jac.low_rank is not None and abs(jac.low_rank[0]).max() > 0
    x = np.random.default_rng(1).standard_normal(len(u))
    assert np.allclose(jac.matvec(x), dense @ x, rtol=1e-12, atol=1e-12)


def test_unknown_counts():
    sc = scenario("type200-reduced-spin")
    mesh = TemporalMesh.from_scenario(sc)
    assert mesh.n_elements == 13 * 38 == 494
    assert mesh.n_unknowns == 15 * 2 * mesh.n_elements == 14820  # "15,000 equations" in the paper
    for k in (1, 2, 3, 4):
        m = TemporalMesh.from_scenario(sc.with_statetime(order=k, elements_per_interval=5))
        assert m.n_unknowns == 15 * k * m.n_elements
        assert set(m.boundaries[m.pulse_nodes // k]) == set(sc.pulses.times)  # pulses on boundaries


def test_ballistic_pulses_exact_to_round_off():
    sc = scenario("ballistic-pulses")
    traj = solved("ballistic-pulses", "statetime")
    cf = closed_form(sc, traj.t, traj.side, gravity=True)
    assert np.abs(traj.x - cf.x).max() < 1e-12
    assert np.abs(traj.v - cf.v).max() < 1e-11
    assert np.abs(traj.dcm - cf.dcm).max() < 1e-13


def test_torque_free_top_closed_form():
    sc = scenario("torque-free-top")
    traj = solved("torque-free-top", "statetime")
    cf = closed_form(sc, traj.t, traj.side, gravity=True)
    assert np.abs(traj.omega - cf.omega).max() < 1e-3  # measured 6.3e-4 rad/s with h = 0.01 s
    assert np.abs(traj.dcm - cf.dcm).max() < 5e-5  # measured 2.0e-5
    assert np.abs(traj.x - cf.x).max() < 1e-12  # a parabola: exact


def test_tumbling_brick_against_scipy():
    a, b = solved("tumbling-brick", "statetime"), solved("tumbling-brick", "scipy")
    assert np.abs(a.omega - b.omega).max() < 1e-7  # measured 1.1e-8 rad/s
    assert np.abs(a.dcm - b.dcm).max() < 5e-6  # measured 5.9e-7
    assert a.info["newton_iterations"][0] <= 2  # the elliptic closed form is an excellent guess


EXPECTED = {("galerkin", 1): 2, ("galerkin", 2): 4, ("galerkin", 3): 6, ("galerkin", 4): 8}
LEVELS = {1: [8, 16, 32], 2: [2, 4, 8], 3: [1, 2, 4], 4: [1, 2]}


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_observed_orders_galerkin(order):
    sweep = refinement_sweep(order, LEVELS[order], kinematics="galerkin")
    for quantity, observed in sweep.observed_orders().items():  # nodal errors, least-squares slope
        assert abs(observed - 2 * order) < 0.3, (quantity, observed, sweep.errors[quantity])


def test_paper_kinematics_lower_order_for_quadratics():
    sweep = refinement_sweep(2, [4, 8, 16], kinematics="paper")
    orders = sweep.last_orders()
    for quantity in ("position", "velocity", "rotation"):
        assert abs(orders[quantity] - 2.0) < 0.3, (quantity, orders[quantity])  # measured 2.0, against 4
    assert abs(orders["angular_rate"] - 4.0) < 0.3  # Euler's equation does not see the Poisson test space


def test_type200_3s_paper_settings_within_gates():
    sc = scenario("type200-3s")
    st, ref = solved("type200-3s", "statetime"), solved("type200-3s", "scipy")
    assert sc.statetime.order == 2 and sc.statetime.continuation == (0.0, 0.5, 1.0)
    assert np.abs(st.x[:, 0] - ref.x[:, 0]).max() < sc.gates.height
    assert np.abs(st.v - ref.v).max() < sc.gates.velocity
    assert np.abs(st.drag - ref.drag).max() / np.abs(ref.drag).max() < sc.gates.drag
    assert np.abs(st.omega - ref.omega).max() < sc.gates.angular_rate
    iterations = st.info["newton_iterations"]
    assert len(iterations) == 3 and max(iterations) <= 5  # the paper: 2-3, never more than 5
    assert st.info["unknowns"] == 15 * 2 * st.info["elements"]
    assert st.info["max_orth_defect"] < 1e-9


@pytest.mark.parametrize("linear_solver", ["direct", "gmres", "splu"])
def test_linear_solvers_agree(linear_solver):
    sc = scenario("type200-reduced-spin").with_statetime(elements_per_interval=8)
    a = solve(sc, throw=True)
    b = solve(sc, linear_solver=linear_solver, throw=True)
    assert np.abs(a.x - b.x).max() < 1e-10 and np.abs(a.omega - b.omega).max() < 1e-8
    assert b.info["linear"]["factorizations"] == sum(b.info["newton_iterations"])


def test_sliding_solver_matches_sliding_reference():
    sc = scenario("type200-reduced-spin")
    sc = sc.replace(aero=dataclasses.replace(sc.aero, linearization="sliding"))
    a, b = solve(sc, throw=True), get_solver("scipy").solve(sc, throw=True)
    assert np.abs(a.x[:, 0] - b.x[:, 0]).max() < 1e-5 and np.abs(a.v - b.v).max() < 1e-4
    assert max(a.info["newton_iterations"]) <= 5


def test_failed_solve_is_reported_not_returned():
    sc = scenario("type200-reduced-spin").with_statetime(max_newton=1, newton_tol=1e-30)
    traj = solve(sc)
    assert traj.status == "failed" and "did not converge" in traj.message and len(traj.t) == 0
    stages = traj.info["stages"]  # a failed run keeps its history
    assert stages[0]["iterations"] == 1 and len(stages[0]["residuals"]) == 2 and not stages[0]["converged"]
    from statetime.errors import ConvergenceError

    with pytest.raises(ConvergenceError):
        solve(sc, throw=True)


def test_modified_newton_reuses_factorisations():
    sc = scenario("type200-reduced-spin")
    full = solved("type200-reduced-spin", "statetime")
    modified = solve(sc, newton="modified", linear_solver="direct", throw=True)
    assert modified.info["linear"]["factorizations"] < modified.info["linear"]["solves"]
    # both stop at newton_tol = 1e-10 (scaled residual): they agree to that level, not to round-off
    assert np.abs(modified.x - full.x).max() < 1e-8 and np.abs(modified.omega - full.omega).max() < 1e-6
    assert max(modified.info["newton_iterations"]) <= sc.statetime.max_newton


def test_a_kept_factorisation_that_no_longer_fits_is_rebuilt_not_backtracked():
    """Modified Newton on r(u) = u^3 - 8 starting on a kept 'Jacobian' of the wrong sign (another
    solve's, as a march window's may be): its step raises the residual, so it is not taken (no
    halvings on it) and the next step rebuilds J; the solve converges to u = 2."""
    from statetime.fem.newton import StageRecord, newton_solve

    kept = {"jacobian": -1.0}
    calls = {"residuals": 0, "factorizations": 0}

    def residual(u):
        calls["residuals"] += 1
        return u**3 - 8.0

    def step(u, r, refactor):
        if refactor:
            kept["jacobian"] = 3.0 * u**2
            calls["factorizations"] += 1
        return r / kept["jacobian"]

    record = StageRecord(scale=1.0)
    one = np.ones(1)
    u = newton_solve(residual, step, np.array([2.5]), row_scale=one, col_scale=one, tol=1e-12, max_iter=20,
                     record=record, reuse=True, refactor_first=False)  # fmt: skip
    assert record.converged and abs(u[0] - 2.0) < 1e-12
    assert record.steps[0] == 0.0 and record.residuals[1] == record.residuals[0]  # the first step not taken
    assert calls["residuals"] == record.iterations + 1  # one residual per step: no backtracking
    assert calls["factorizations"] >= 1


def test_threaded_assembly_in_small_batches_is_identical(monkeypatch):
    """Chunk and sub-batch boundaries (and threads) must not change a single entry."""
    sc, problem = small_problem("sliding", "galerkin", 2)
    u = initial_guess(sc, problem) + 1e-3 * np.random.default_rng(2).standard_normal(problem.mesh.n_unknowns)
    r_ref, j_ref = assembly.evaluate(problem, u, 1.0, threads=1)
    band_ref = j_ref.band.copy()
    monkeypatch.setattr(assembly, "CHUNK_ELEMENTS", 3)
    monkeypatch.setattr(band, "SCATTER_ELEMENTS", 2)
    r, jac = assembly.evaluate(problem, u, 1.0, threads=2, workspace={"band": np.full_like(band_ref, np.nan)})
    assert np.array_equal(r, r_ref)
    assert np.array_equal(jac.band, band_ref)  # a reused, dirty buffer is fully overwritten
    assert (jac.low_rank[0] != j_ref.low_rank[0]).nnz == 0


def test_a_swept_again_chunk_reads_the_rows_that_the_previous_chunk_joined():
    """A kept chunk is swept again over the columns where its blocks can be non-zero (its pattern,
    BlockSweep.sparsify), and those include the rows that the previous chunk's last element joined to
    its first group: two chunks of one element, swept and swept again, solve as one chunk of two, to
    the last bit. The second element's own rows of its first node see only the last node before it, so
    a pattern taken before the join would lose the joined rows."""
    from statetime.fem.blocks import BlockSweep
    from statetime.models.rigid_body.state import NODE_SIZE, C

    rng = np.random.default_rng(7)
    n_e, k, m = 2, 2, 2 * NODE_SIZE
    je = rng.standard_normal((n_e, k + 1, NODE_SIZE, k + 1, NODE_SIZE))
    for slot in range(k):  # well-conditioned diagonal blocks: test slot a on trial slot a + 1
        je[:, slot, :, slot + 1, :] += 10.0 * np.eye(NODE_SIZE)
    rhs = rng.standard_normal((n_e, m))
    sweep = BlockSweep(k, n_e, np.zeros(n_e, dtype=np.int64), np.array([0]), node_size=NODE_SIZE, poisson=C.start)
    whole = sweep.sweep(sweep.prepare(0, je, None), rhs)
    assert np.all(np.isfinite(whole)) and np.abs(whole[1]).max() > 0.0
    sweep = BlockSweep(k, n_e, np.zeros(n_e, dtype=np.int64), np.array([0]), node_size=NODE_SIZE, poisson=C.start)
    chunks = [sweep.prepare(lo, je[lo : lo + 1], None) for lo in range(n_e)]
    first = np.concatenate([sweep.sweep(chunk, rhs[chunk.lo : chunk.lo + 1]) for chunk in chunks])
    assert np.array_equal(first, whole)
    sweep.restart()
    again = np.concatenate([sweep.sweep(sweep.sparsify(chunk), rhs[chunk.lo : chunk.lo + 1]) for chunk in chunks])
    assert np.array_equal(again, whole)


@pytest.mark.parametrize("formulation", ["cg", "dg"])
def test_the_sweep_skips_only_zeros(formulation):
    """A kept Jacobian is swept again over the columns where its blocks can be non-zero (W, F and B
    are mostly zeros by structure): the same solution as over every column, to the last bit, with
    fewer columns."""
    from statetime.fem.linear import BlockSweepSolver
    from statetime.fem.system import DiscreteSystem

    sc = scenario("type200-reduced-spin").with_statetime(formulation=formulation, order=3)
    problem = Problem.from_scenario(sc)
    u = initial_guess(sc, problem)
    system = DiscreteSystem(problem, problem.aero(1.0), assembly.nodal_values(problem, u), threads=1)
    r = system.residual(u)
    solver = BlockSweepSolver(keep=True)
    x = solver.step(system, u, r)  # over every column
    sweep, chunks, _ = solver.kept
    for chunk in chunks:
        pattern = chunk.blocks.pattern
        assert pattern.a_count.sum() < sweep.dense.a_count.sum() and pattern.b_count.sum() < sweep.dense.b_count.sum()
    assert np.array_equal(solver.step(system, u, r, refactor=False), x)


@pytest.mark.parametrize("linearization", ["exact", "sliding"])
@pytest.mark.parametrize("kinematics", ["galerkin", "paper"])
@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_block_sweep_step_matches_banded_lu(monkeypatch, linearization, kinematics, order):
    """The streamed block forward substitution solves the same Newton system as the banded
    LU (with its low-rank sliding correction), chunk boundaries and threads included."""
    from statetime.fem.linear import BandedLU, BlockSweepSolver
    from statetime.fem.system import DiscreteSystem

    sc, problem = small_problem(linearization, kinematics, order)
    u = initial_guess(sc, problem) + 1e-3 * np.random.default_rng(4).standard_normal(problem.mesh.n_unknowns)
    r, _ = assembly.evaluate(problem, u, 0.8, jacobian=False)
    system = DiscreteSystem(problem, problem.aero(0.8), assembly.nodal_values(problem, u), threads=1)
    reference = BandedLU().step(system, u, r)
    monkeypatch.setattr(assembly, "CHUNK_ELEMENTS", 3)  # 8 elements: chunks of 3, 3, 2 across pulses
    for threads in (1, 2):
        system = DiscreteSystem(problem, problem.aero(0.8), assembly.nodal_values(problem, u), threads=threads)
        x = BlockSweepSolver().step(system, u, r)
        assert np.abs(x - reference).max() < 1e-10 * np.abs(reference).max()


def test_a_single_entry_where_the_sweep_does_not_read_is_refused():
    """The sweep reads B's rows past the first node on the last node of U_{e-1} only (the rest is
    zero by structure): an added entry elsewhere in such a row would be silently dropped, so it is
    refused; one in the first node's rows is taken."""
    from statetime.fem.blocks import BlockSweep
    from statetime.models.rigid_body.state import NODE_SIZE, C

    n_e, k = 4, 2
    rigid = {"node_size": NODE_SIZE, "poisson": C.start}  # the rigid body's cG blocks
    m = 15 * k
    je = np.zeros((2, k + 1, 15, k + 1, 15))
    for slot in range(k):  # A_e = I: test slot a on trial slot a + 1
        je[:, slot, :, slot + 1, :] = np.eye(15)
    for row, col in ((3 * m + 2, 2 * m + 1), (3 * m + 20, 2 * m + m - 1)):  # first-node row; a row on the last node
        sweep = BlockSweep(k, n_e, np.zeros(n_e, dtype=np.int64), np.array([0]), **rigid)
        sweep.add_entries(np.array([row]), np.array([col]), np.array([1.5]))
        assert sweep.prepare(2, je, None).blocks.b[1, row % m, col % m] == 1.5
    sweep = BlockSweep(k, n_e, np.zeros(n_e, dtype=np.int64), np.array([0]), **rigid)
    sweep.add_entries(np.array([3 * m + 20]), np.array([2 * m + 1]), np.array([1.5]))
    with pytest.raises(ValueError, match="the sweep reads neither"):
        sweep.prepare(2, je, None)


@pytest.mark.parametrize("linearization", ["exact", "sliding"])
def test_the_discrete_system_of_any_element_range_is_the_global_systems_rows(linearization):
    """The whole-flight Newton, the march's windows and the MPI slabs solve one discrete system:
    the equations of elements lo .. hi - 1 are exactly the global residual's rows there."""
    from statetime.fem.system import DiscreteSystem

    sc, problem = small_problem(linearization, "galerkin", 2)
    u = initial_guess(sc, problem) + 1e-3 * np.random.default_rng(4).standard_normal(problem.mesh.n_unknowns)
    r, _ = assembly.evaluate(problem, u, 0.8, jacobian=False)
    nodal = assembly.nodal_values(problem, u)
    whole = DiscreteSystem(problem, problem.aero(0.8), nodal.copy())
    assert np.array_equal(whole.residual(), r) and np.array_equal(whole.get(), u)
    m, n_e = 15 * problem.mesh.order, problem.mesh.n_elements
    for lo, hi in ((0, 3), (3, 4), (4, n_e), (1, n_e - 1)):
        part = DiscreteSystem(problem, problem.aero(0.8), nodal.copy(), slice(lo, hi))
        assert np.array_equal(part.residual(), r[m * lo : m * hi]), (lo, hi)


def test_adaptive_continuation_halves_a_poorly_contracting_step(monkeypatch):
    from statetime.fem import continuation as solver
    from statetime.fem import newton

    sc = scenario("type200-reduced-spin").with_statetime(elements_per_interval=8, continuation=[0.0, 1.0])
    plain = solve(sc, throw=True)
    monkeypatch.setattr(solver, "ADAPT_AFTER", 1)
    monkeypatch.setattr(newton, "ADAPT_RATIO", 1e-300)  # every step counts as poorly contracting
    monkeypatch.setattr(solver, "MAX_STAGES", 200)  # so many abandoned stages are the point here
    adapted = solve(sc, throw=True)
    used = adapted.info["continuation_used"]
    assert used[0] == 0.0 and used[-1] == 1.0 and len(used) > 2  # steps were inserted
    assert used == sorted(used) and any(s["abandoned"] for s in adapted.info["stages"])
    assert np.abs(adapted.x - plain.x).max() < 1e-9  # the same discrete solution
    assert adapted.info["stages"][-1]["polished"]


def test_final_stage_is_polished_to_round_off():
    traj = solved("type200-reduced-spin", "statetime")
    last = traj.info["stages"][-1]
    assert last["polished"] and last["steps"][-1] < 1e-12  # the extra correction is round-off (measured 2e-15)


BUNDLED = ("ballistic-pulses", "torque-free-top", "tumbling-brick", "type200-reduced-spin", "type200-3s",
           "type200-3s-sliding", "type200-3s-paper-kinematics", "type200-3s-cubic")  # fmt: skip


@pytest.mark.parametrize("name", BUNDLED)
def test_sweep_gives_the_whole_flight_solution(name):
    """strategy = "sweep" marches the same discrete equations: the same solution."""
    newton = solved(name, "statetime")
    sweep = solve(scenario(name), strategy="sweep", throw=True)
    assert sweep.info["settings"]["strategy"] == "sweep" and sweep.info["sweep"]["windows"] >= 1
    for field in ("x", "v", "omega", "dcm"):
        a, b = getattr(newton, field), getattr(sweep, field)
        assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max() + 1e-12, field  # measured 2e-15 .. 1e-13


@pytest.mark.parametrize("name", ["type200-3s", "type200-3s-dg"])
def test_the_march_keeps_its_jacobian_and_predicts_each_window_from_the_last(name):
    """A window starts from its closed form plus the last window's deviation, on the factorisation
    kept from earlier windows: about four sweeps per window and a Jacobian per several windows
    (measured 296 (cG) and 298 (dG) iterations, 5 and 11 Jacobians, for 76 windows). A fresh
    Jacobian per window builds 76; never renewing it takes 358 and 388 iterations; without the
    predictor dG takes 332."""
    sweep = solve(scenario(name), strategy="sweep", throw=True).info["sweep"]
    assert sweep["jacobians"] <= sweep["windows"] / 5, sweep
    assert sweep["newton_iterations_total"] <= 4.25 * sweep["windows"], sweep


def test_the_window_predictor_adds_a_deviation_only_where_the_node_times_match():
    from statetime.fem.march import predictor

    closed, tau, deviation = np.arange(6.0), np.array([0.1, 0.2]), np.full(6, 0.5)
    assert np.array_equal(predictor(closed, tau, None), closed)
    assert np.array_equal(predictor(closed, tau, (tau * (1 + 1e-14), deviation)), closed + deviation)
    assert np.array_equal(predictor(closed, tau, (np.array([0.1, 0.25]), deviation)), closed)
    assert np.array_equal(predictor(closed, tau, (np.array([0.1, 0.2, 0.3]), np.full(9, 0.5))), closed)


@pytest.mark.parametrize(("coarse_order", "fine_order"), [(1, 3), (2, 2), (3, 2), (3, 3)])
def test_prolongation_reproduces_the_coarse_polynomials(coarse_order, fine_order):
    """The prolonged guess is the coarse interpolant itself: a field of degree <= k on every coarse
    element comes out exact at the fine nodes, whatever the fine order and element count."""
    from statetime.fem.sequencing import prolong

    sc = scenario("ballistic-pulses")
    coarse = TemporalMesh.from_scenario(sc.with_statetime(order=coarse_order, elements_per_interval=2))
    fine = TemporalMesh.from_scenario(sc.with_statetime(order=fine_order, elements_per_interval=7))
    powers = np.arange(15) % (coarse_order + 1)  # each of the 15 components a power t^p, p <= k
    field = coarse.node_times[:, None] ** powers[None, :]
    assert np.allclose(prolong(coarse, field, fine), fine.node_times[:, None] ** powers[None, :], rtol=0, atol=1e-13)


def test_mesh_sequencing_finds_the_same_solution_in_one_fine_stage():
    """Coarser meshes first (the continuation on the coarsest): the fine mesh then needs one stage at
    full aerodynamics, and the discrete solution is the one the continuation finds."""
    sc = scenario("type200-3s").with_statetime(order=3, elements_per_interval=48)
    plain = solve(sc, throw=True)
    sequenced = solve(sc.with_statetime(mesh_sequence=[4, 16]), throw=True)
    levels = sequenced.info["mesh_sequence"]
    assert [level["elements_per_interval"] for level in levels] == [4, 16]
    assert len(levels[0]["stages"]) == len(sc.statetime.continuation) and len(levels[1]["stages"]) == 1
    assert [s["aero_scale"] for s in sequenced.info["stages"]] == [1.0] and sequenced.info["stages"][0]["polished"]
    assert sum(sequenced.info["newton_iterations"]) < sum(plain.info["newton_iterations"])
    for field in ("x", "v", "omega", "dcm"):
        a, b = getattr(plain, field), getattr(sequenced, field)
        assert np.abs(a - b).max() <= 1e-10 * max(np.abs(a).max(), 1.0), field
    # the coarser meshes are only guesses: solved to SEQUENCE_TOL and not polished
    from statetime.fem.sequencing import SEQUENCE_TOL

    for level in levels:
        assert not any(stage["polished"] for stage in level["stages"])
        assert SEQUENCE_TOL / 1e3 < level["stages"][-1]["residuals"][-1] <= SEQUENCE_TOL


def test_a_coarser_mesh_that_does_not_converge_is_not_a_failed_run():
    """Robustness case 195 (seed 1, type200-3s with mesh_sequence [13, 38]: cG(1), 84 per interval):
    its coarsest mesh (6 per interval) does not converge at aero scale 0 (scaled residual 3e-3 after 25
    iterations), where the flight without the sequence converges in 3, 2, 3. The next mesh (17) is then
    solved from the closed form with the continuation, the run says so, and the solution is the plain one
    (it was a failed run)."""
    from statetime.reports.runner.robustness import draw_case
    from statetime.scenario.load import scenario_from_dict

    doc, options = draw_case(scenario("type200-3s").with_statetime(mesh_sequence=[13, 38]), 1, 195)
    sc = scenario_from_dict(doc, source="robustness case 195")
    assert (sc.statetime.elements_per_interval, sc.statetime.mesh_sequence) == (84, (6, 17))
    sequenced = solve(sc, **options, throw=True)
    plain = solve(sc.with_statetime(mesh_sequence=[]), **options, throw=True)
    assert any("the coarser mesh of 6 elements per interval did not converge" in w for w in sequenced.info["warnings"])
    assert [level["elements_per_interval"] for level in sequenced.info["mesh_sequence"]] == [17]
    assert [s["aero_scale"] for s in sequenced.info["mesh_sequence"][0]["stages"]] == [0.0, 0.5, 1.0]
    for field in ("x", "v", "omega", "dcm"):
        a, b = getattr(plain, field), getattr(sequenced, field)
        assert np.abs(a - b).max() <= 1e-10 * max(np.abs(a).max(), 1.0), field


def test_mesh_sequencing_falls_back_to_the_continuation(monkeypatch):
    """A coarse solution that the fine Newton cannot start from is not a failed run: the fine mesh is
    solved again from the closed form with the continuation, and the run says so."""
    from statetime.fem import sequencing

    sc = scenario("type200-reduced-spin").with_statetime(elements_per_interval=8)
    plain = solve(sc, throw=True)
    monkeypatch.setattr(sequencing, "prolong", lambda coarse, nodal, fine: np.full((fine.n_nodes, 15), np.nan))
    sequenced = solve(sc.with_statetime(mesh_sequence=[4]), throw=True)
    assert any("mesh sequencing" in w for w in sequenced.info["warnings"])
    assert [s["aero_scale"] for s in sequenced.info["stages"] if s["converged"]] == [0.0, 0.5, 1.0]
    assert np.abs(plain.x - sequenced.x).max() <= 1e-10 * np.abs(plain.x).max()
