"""The discretisation generic over a model (statetime.fem.first_order): cG and dG kernels closed over a
model's compiled point law, solved by the whole-flight Newton and the march, at their nodal orders on a
model that is not the lightcraft, and equal to the rigid body's own dG kernel on Kane's equations."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import ROOT, scenario
from scipy.integrate import solve_ivp

from statetime import load_scenario
from statetime.errors import ScenarioError
from statetime.fem import first_order
from statetime.fem.problem import problem_for
from statetime.fem.solver import sample, solve_nodal
from statetime.models import MODELS
from statetime.models.rigid_body.pulses import rate_jump, velocity_jump
from statetime.models.rigid_body.state import Y_C, Y_SIZE, Y_V, Y_W
from statetime.models.rigid_body.symbolic import pulse_increment, pulse_increment_jacobian
from statetime.sampling import sample_grid
from statetime.scenario.model import formulation

sys.path.insert(0, str(ROOT / "docs" / "examples"))  # the docs' example model, "Writing a model"
PENDULUM = ROOT / "docs" / "examples" / "kicked-pendulum.toml"  # its scenario
import kicked_pendulum as example  # noqa: E402


@pytest.fixture
def pendulum(monkeypatch):
    monkeypatch.setitem(MODELS, example.KickedPendulum.name, "kicked_pendulum:KickedPendulum")
    return load_scenario(PENDULUM)


def marched_reference(sc) -> np.ndarray:
    """The pendulum marched by SciPy's DOP853 at rtol 1e-13 from pulse to pulse: y at T."""
    body = example.KickedPendulum(sc)
    law = body.point_law()
    p = law.parameters
    y = body.initial_state()
    bounds = [0.0, *body.pulse_times(), sc.duration]
    for j in range(len(bounds) - 1):
        y = solve_ivp(lambda t, y: example.law(t, y, p), (bounds[j], bounds[j + 1]), y, method="DOP853", rtol=1e-13,
                      atol=1e-15).y[:, -1]  # fmt: skip
        if j < len(bounds) - 2:
            y = y + example.kick(y, law.impulses[j], p)
    return y


@pytest.mark.parametrize("form", ["cg", "dg"])
@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_the_generic_jacobian_is_the_residuals_derivative(pendulum, form, order):
    sc = pendulum.with_statetime(formulation=form, order=order, elements_per_interval=2)
    problem = problem_for(sc)
    assert isinstance(problem, first_order.FirstOrderProblem) and problem.mesh.node_size == 2
    rng = np.random.default_rng(order)
    nodal = first_order.guess(problem).reshape(-1, 2)
    nodal = np.vstack((problem.y0[None], nodal + 0.05 * rng.standard_normal(nodal.shape)))
    elements = slice(1, 5)  # element 2 opens interval 1: its kick's chain rule is in it
    law = problem.aero(1.0)
    _, je, _ = first_order.element_terms(problem, law, nodal, elements, jacobian=True)
    nodes = problem.mesh.element_nodes[elements]
    step = 1e-6
    for e in range(len(nodes)):  # one element's node at a time: a node is shared with the element before
        for slot in range(nodes.shape[1]):
            for value in range(2):
                plus, minus = nodal.copy(), nodal.copy()
                plus[nodes[e, slot], value] += step
                minus[nodes[e, slot], value] -= step
                rp = first_order.element_terms(problem, law, plus, elements, jacobian=False)[0][e]
                rm = first_order.element_terms(problem, law, minus, elements, jacobian=False)[0][e]
                assert np.allclose(je[e, :, :, slot, value], (rp - rm) / (2 * step), rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize(("form", "order", "levels"), [
    ("cg", 1, [2, 4, 8]), ("cg", 2, [1, 2, 4]), ("cg", 3, [1, 2, 3]),
    ("dg", 1, [4, 8, 16]), ("dg", 2, [2, 4, 8]), ("dg", 3, [2, 3, 4]),
])  # fmt: skip
def test_the_generic_formulations_reach_their_nodal_orders_on_a_pendulum(pendulum, form, order, levels):
    exact = marched_reference(pendulum)
    errors = []
    for m in levels:
        sc = pendulum.with_statetime(formulation=form, order=order, elements_per_interval=m)
        solution = solve_nodal(sc, threads=1)
        errors.append(np.max(np.abs(solution.nodal[-1] - exact)))
    assert min(errors) > 1e-12  # far above the reference's and the round-off's floors
    rates = np.log(np.array(errors[:-1]) / errors[1:]) / np.log(np.array(levels[1:]) / levels[:-1])
    expected = formulation(form, example.KickedPendulum.name).expected_order(
        type("Sweep", (), {"order": order, "where": "nodes"}), "state"
    )
    assert expected == (2 * order if form == "cg" else 2 * order + 1)
    assert np.all(np.abs(rates - expected) < 0.35), (errors, rates)


@pytest.mark.parametrize("form", ["cg", "dg"])
def test_the_march_solves_the_whole_flights_equations(pendulum, form):
    sc = pendulum.with_statetime(formulation=form, order=2, elements_per_interval=3)
    whole = solve_nodal(sc, threads=1).nodal
    marched = solve_nodal(sc.with_statetime(strategy="sweep"), threads=1).nodal
    assert np.max(np.abs(marched - whole)) <= 1e-10 * np.max(np.abs(whole))


@pytest.mark.parametrize("order", [2, 3])
def test_kanes_rigid_body_by_the_generic_dg_is_the_rigid_bodys_own_dg(order):
    """The same discrete equations (dG on the first-order system, divided by m and I row by row), one
    kernel closed over the sympy law, the other written by hand for the despun body."""
    sc = scenario("type200-reduced-spin").with_statetime(formulation="dg", order=order, elements_per_interval=12)
    t, side = sample_grid(sc)
    own = sample(solve_nodal(sc, threads=1), t, side)
    kane = sc.replace({"model": "rigid_body_sympy"})
    solution = solve_nodal(kane, threads=1)
    assert isinstance(solution.problem, first_order.FirstOrderProblem)
    y = first_order.sample(solution.problem, solution.nodal, t, side, 1e-12 * t[-1])
    layout = solution.problem.body.state
    for name, states in (("x", own.x), ("v", own.v), ("w", own.omega)):
        assert np.max(np.abs(y[:, layout[name]] - states)) <= 1e-12 * np.max(np.abs(states)), name
    assert np.max(np.abs(y[:, layout["C"]] - own.dcm.reshape(-1, 9))) <= 1e-12


def test_the_compiled_pulse_map_is_the_rigid_bodys_jumps():
    rng = np.random.default_rng(5)
    p = np.array([0.05, 1.3e-4, 8.5e-5, 8.1e-5])
    for _ in range(20):
        y, g = rng.standard_normal(Y_SIZE), rng.standard_normal(6)
        dy = pulse_increment(y, g, p)
        assert np.allclose(dy[Y_V], velocity_jump(y[Y_C].reshape(3, 3), g[:3], p[0]), rtol=1e-14, atol=0)
        assert np.allclose(dy[Y_W], rate_jump(g[3:], p[1:4]), rtol=1e-14, atol=0)
        step = 1e-7 * np.eye(Y_SIZE)
        numeric = np.array([(pulse_increment(y + s, g, p) - pulse_increment(y - s, g, p)) / 2e-7 for s in step]).T
        assert np.allclose(pulse_increment_jacobian(y, g, p), numeric, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize(
    ("settings", "key"),
    [({"linear_solver": "direct"}, "statetime.linear_solver"), ({"mesh_sequence": [4]}, "statetime.mesh_sequence"),
     ({"tolerance": 1e-6}, "statetime.tolerance")],
)  # fmt: skip
def test_what_the_generic_kernels_cannot_carry_is_refused_naming_the_key(pendulum, settings, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        pendulum.with_statetime(**settings)


OUTSIDE = """
import json, sys
import numpy as np
from statetime import load_scenario
from statetime.fem import first_order
from statetime.fem.solver import solve_nodal
from statetime.models import model_class, registered

sc = load_scenario(sys.argv[1])
out = {"registered": list(registered()), "module": model_class("kicked_pendulum").__module__}
for form, order, m in (("cg", 3, 3), ("dg", 3, 3)):
    whole = solve_nodal(sc.with_statetime(formulation=form, order=order, elements_per_interval=m))
    marched = solve_nodal(sc.with_statetime(formulation=form, order=order, elements_per_interval=m, strategy="sweep"))
    out[form] = {"end": whole.nodal[-1].tolist(), "march": float(np.max(np.abs(marched.nodal - whole.nodal)))}
print(json.dumps(out))
"""


def test_the_docs_model_from_outside_the_checkout_is_found_by_its_entry_point_and_solved(tmp_path, pendulum):
    """docs/examples/kicked_pendulum.py as a user's own distribution (the module and its entry point in
    ``statetime.models``, on the path as an installed one is) and its scenario file: cG and dG solve it
    through the API; ``statetime suite`` runs every solver that flies it, compares and gates them,
    ``statetime report`` rebuilds the pages, ``statetime verify`` measures dG's nodal orders 2k + 1."""
    import csv
    import json
    import os
    import shutil
    import subprocess

    shutil.copy(ROOT / "docs" / "examples" / "kicked_pendulum.py", tmp_path / "kicked_pendulum.py")
    shutil.copy(PENDULUM, tmp_path / PENDULUM.name)
    info = tmp_path / "kicked_pendulum-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: kicked-pendulum\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[statetime.models]\nkicked_pendulum = kicked_pendulum:KickedPendulum\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "STATETIME_THREADS": "1"}

    def command(*args):
        return subprocess.run([sys.executable, *args], capture_output=True, text=True, cwd=tmp_path, env=env)

    run = command("-c", OUTSIDE, PENDULUM.name)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.splitlines()[-1])
    assert "kicked_pendulum" in out["registered"] and out["module"] == "kicked_pendulum"
    exact = marched_reference(pendulum)
    for form, bound in (("cg", 1e-6), ("dg", 1e-8)):  # measured 1.7e-7 (cG(3)), 9.2e-10 (dG(3), 3 per interval)
        assert np.max(np.abs(np.array(out[form]["end"]) - exact)) < bound, form
        assert out[form]["march"] <= 1e-10
    cli = ("-m", "statetime.reports.cli")
    suite = command(*cli, "suite", PENDULUM.name, "--out", "suite")
    assert suite.returncode == 0, suite.stdout + suite.stderr
    ran = sorted(p.parent.name for p in (tmp_path / "suite" / "kicked-pendulum").glob("*/run.json"))
    assert ran == ["dop853", "dopri5", "parareal", "scipy", "statetime"]  # every solver that flies it
    with (tmp_path / "suite" / "kicked-pendulum" / "gates.csv").open() as handle:
        gates = {row["gate"]: row["status"] for row in csv.DictReader(handle)}
    assert gates == {"theta": "pass", "omega": "pass"}
    page = (tmp_path / "suite" / "kicked-pendulum" / "report.md").read_text().replace("\\", "")  # unescaped
    assert "theta(T) [rad]" in page and "x1" not in page and "drag" not in page  # its own quantities
    report = command(*cli, "report", "suite")
    assert report.returncode == 0, report.stdout + report.stderr
    verify = command(*cli, "verify", PENDULUM.name, "--orders", "1", "2", "3", "--elements", "2", "4", "8",
                     "--out", "verify")  # fmt: skip
    assert verify.returncode == 0, verify.stdout + verify.stderr
    with (tmp_path / "verify" / "orders.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert {row["quantity"] for row in rows} == {"theta", "omega"}
    for row in rows:  # measured 2.97, 4.98, 6.99-7.01
        assert abs(float(row["observed_fit"]) - (2 * int(row["order_k"]) + 1)) < 0.3, row


def test_the_estimate_counts_the_generic_discretisations_unknowns():
    from statetime.fem.solver import estimate

    sc = scenario("type200-reduced-spin").with_statetime(formulation="cg", order=2)
    elements = 13 * sc.statetime.elements_per_interval
    assert f"state-time unknowns: {15 * 2 * elements} (15 k per element)" in estimate(sc)[1]
    kane = sc.replace({"model": "rigid_body_sympy"})  # the generic cG: the 18 values of y at each node
    assert f"state-time unknowns: {18 * 2 * elements} (18 k per element)" in estimate(kane)[1]
