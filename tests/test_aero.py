"""The aerodynamic models: every registered coefficient law, and every form derived from the
law and the loads structure (vectorised, compiled point, marching right-hand side), agree with
each other, with an independent NumPy statement and with finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scenario
from scipy.interpolate import CubicSpline

from statetime import ScenarioError, scenario_from_dict
from statetime.models.frames import cross_matrix, rotation_exp
from statetime.models.rigid_body.aero import MODELS, POINT_SIZE, AeroModel, CoefficientLaw, model_for, paper_law
from statetime.models.rigid_body.dynamics import DespunRHS, gravity_vector
from statetime.solvers import get_solver

TABLE_C11 = np.linspace(0.5, 1.0, 11)  # a table's rows: every 0.05 of C11 over the paper model's range


def table_rows(aero, bump: float = 0.0):
    """Rows (C11, cL, cD, cM) sampling the paper's law of ``aero``, plus ``bump`` times a smooth
    non-polynomial term (so that the spline is a law of its own)."""
    f, _, _ = paper_law(aero)(TABLE_C11)
    f = f + bump * np.cos(7.0 * TABLE_C11)[:, None] * np.array([1.0, 0.5, 0.2])
    return [[float(c), *map(float, row)] for c, row in zip(TABLE_C11, f, strict=True)]


def with_model(base, model: str, linearization: str = "exact", bump: float = 0.0):
    """``base`` flown with aerodynamic model ``model``, validated as a file would be."""
    doc = base.to_document()
    if model == "table":
        doc["aero"] = {"model": "table", "linearization": linearization, "table": table_rows(base.aero, bump)}
    elif model == "none":
        doc["aero"] = {"model": "none"}
    else:
        doc["aero"] = {**doc["aero"], "model": model, "linearization": linearization}
    doc["name"] = f"{base.name}-{model}"
    return scenario_from_dict(doc, source=f"{base.name} ({model})")


CASES = {name: with_model(scenario("type200-3s"), name, bump=0.05 if name == "table" else 0.0) for name in MODELS}


def test_every_registered_model_is_tested():
    assert set(CASES) == set(MODELS) and {"none", "paper", "table"} <= set(MODELS)  # the built-ins, and any other


def models(name):
    """The model of case ``name``, exact and sliding, at a continuation scale."""
    base = model_for(CASES[name]).scaled(0.8)
    return base, AeroModel(k=base.k, law=base.law, sliding=True, scale=base.scale, enabled=base.enabled)


def sample_states(model, n=12, seed=5):
    rng = np.random.default_rng(seed)
    lo, hi = model.law.valid
    c = rng.uniform(max(lo, 0.5), min(hi, 1.0), n)
    v = rng.normal(size=(n, 3)) * 8.0 + np.array([20.0, 0.0, 0.0])
    v_h = v * rng.uniform(0.9, 1.1, (n, 1))
    c_h = np.clip(c + rng.uniform(-0.02, 0.02, n), 0.5, 1.0)
    return v, c, model.expansion_values(v_h, c_h), (v_h, c_h)


def numpy_law(sc, scale):
    """The coefficient law of scenario ``sc`` at continuation ``scale``, evaluated independently of
    the package: the quadratic formula, or SciPy's spline through the table's rows."""
    aero = sc.aero
    if aero.model == "table":
        rows = np.asarray(aero.table)
        spline = CubicSpline(rows[:, 0], scale * rows[:, 1:], bc_type="not-a-knot", axis=0)
        return lambda c: (spline(c), spline(c, 1), spline(c, 2))
    x = scale * np.array([aero.lift, aero.drag, aero.moment])  # zeros for "none"

    def law(c):
        c = np.asarray(c)[..., None]
        return (
            x[:, 0] + x[:, 1] * c + x[:, 2] * c**2,
            x[:, 1] + 2 * x[:, 2] * c,
            np.broadcast_to(2 * x[:, 2], c.shape[:-1] + (3,)),
        )

    return law


def numpy_loads(sc, model, v, c, expansion):
    """The loads structure stated independently in NumPy: Q = K V^2 f(c), or its Taylor expansion
    in (V, c) about (V_h, c_h); F_D = (-D, -L, 0), M_D = (0, 0, M)."""
    law = numpy_law(sc, model.scale)
    speed = np.linalg.norm(v, axis=-1)[..., None]
    if model.sliding:
        v_h, c_h = expansion
        s = np.linalg.norm(v_h, axis=-1)[..., None]
        f, df, _ = law(c_h)
        q_h, q_v, q_c = model.k * s**2 * f, 2 * model.k * s * f, model.k * s**2 * df
        q = q_h + q_v * (speed - s) + q_c * (c - c_h)[..., None]
    else:
        f, _, _ = law(c)
        q = model.k * speed**2 * f
    lift, drag, moment = q[..., 0], q[..., 1], q[..., 2]
    zero = np.zeros_like(lift)
    return np.stack((-drag, -lift, zero), -1), np.stack((zero, zero, moment), -1), q


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("sliding", [False, True])
def test_derived_forms_agree(name, sliding):
    model = models(name)[sliding]
    v, c, points, expansion = sample_states(model)
    n = len(c)
    if not model.active:
        assert model.loads(v, c, points) is None and model.point_loads()(*v[0], c[0]) == (0.0,) * 6
        return
    loads = model.loads(v, c, points)
    force, moment, q = numpy_loads(CASES[name], model, v, c, expansion)
    scale = np.abs(force).max()
    assert np.abs(loads.force - force).max() <= 1e-14 * scale and np.abs(loads.moment - moment).max() <= 1e-14 * scale
    assert np.allclose(model.quantities(v, c, expansion), q, rtol=1e-14, atol=0)
    point = model.point_loads()
    rhs = DespunRHS(CASES[name], model)
    rng = np.random.default_rng(1)
    for i in range(n):
        if sliding:
            point.set_expansion(*(e[i] for e in expansion))
            rhs.set_expansion(*(e[i] for e in expansion))
        values = point(*v[i], c[i])
        assert np.allclose(values, np.concatenate((loads.force[i], loads.moment[i])), rtol=1e-15, atol=0)
        # the marching right-hand side applies the same loads: recover F_D from its v'
        dcm = rotation_exp(rng.normal(size=3) * 0.3)
        y = np.concatenate((np.zeros(3), v[i], dcm.ravel(), rng.normal(size=3)))
        expected = np.array(point(*v[i], dcm[0, 0])[:3])
        mass = CASES[name].craft.mass
        recovered = dcm.T @ ((rhs(0.0, y)[3:6] - gravity_vector(CASES[name].environment.gravity)) * mass)
        assert np.allclose(recovered, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("name", ["paper", "table"])
@pytest.mark.parametrize("sliding", [False, True])
def test_load_derivatives_against_finite_differences(name, sliding):
    model = models(name)[sliding]
    v, c, points, (v_h, c_h) = sample_states(model, n=4)
    loads = model.loads(v, c, points)
    eps = 1e-6
    for j in range(3):
        dv = np.zeros(3)
        dv[j] = eps * 10
        up, down = model.loads(v + dv, c, points), model.loads(v - dv, c, points)
        assert np.allclose(loads.dF_dv[..., j], (up.force - down.force) / (2 * dv[j]), rtol=1e-6, atol=1e-10)
        assert np.allclose(loads.dM_dv[..., j], (up.moment - down.moment) / (2 * dv[j]), rtol=1e-6, atol=1e-10)
    up, down = model.loads(v, c + eps, points), model.loads(v, c - eps, points)
    assert np.allclose(loads.dF_dc, (up.force - down.force) / (2 * eps), rtol=1e-6, atol=1e-10)
    assert np.allclose(loads.dM_dc, (up.moment - down.moment) / (2 * eps), rtol=1e-6, atol=1e-10)
    if not sliding:
        assert loads.dF_dext is None
        return
    # d / d(V_h, c_h): move the expansion point along v_h (its speed) and in c_h
    unit = v_h / np.linalg.norm(v_h, axis=1, keepdims=True)
    for s, (dvh, dch) in enumerate(((unit * eps * 10, 0.0), (0.0 * unit, eps))):
        step = 10 * eps if s == 0 else eps
        plus = model.loads(v, c, model.expansion_values(v_h + dvh, c_h + dch))
        minus = model.loads(v, c, model.expansion_values(v_h - dvh, c_h - dch))
        assert np.allclose(loads.dF_dext[..., s], (plus.force - minus.force) / (2 * step), rtol=1e-6, atol=1e-10)
        assert np.allclose(loads.dM_dext[..., s], (plus.moment - minus.moment) / (2 * step), rtol=1e-6, atol=1e-10)


@pytest.mark.parametrize("name", ["paper", "table"])
def test_law_derivatives_and_continuity(name):
    law = model_for(CASES[name]).law
    c = np.linspace(0.3013, 0.9987, 57)  # no point within eps of a knot: f'' jumps at the table's ends
    eps = 1e-6
    f, df, d2f = law(c)
    assert np.allclose(df, (law(c + eps)[0] - law(c - eps)[0]) / (2 * eps), rtol=1e-7, atol=1e-9)
    assert np.allclose(d2f, (law(c + eps)[1] - law(c - eps)[1]) / (2 * eps), rtol=1e-6, atol=1e-7)
    for knot in law.knots:  # value and slope continuous across every breakpoint (Newton's Jacobian is exact)
        left, right = law(np.array([knot - 1e-12])), law(np.array([knot]))
        assert np.allclose(left[0], right[0], atol=1e-10) and np.allclose(left[1], right[1], atol=1e-9)


def test_a_table_sampling_the_quadratic_law_is_that_law():
    aero = scenario("type200-3s").aero
    paper = paper_law(aero)
    table = model_for(with_model(scenario("type200-3s"), "table")).law
    inside = np.linspace(0.5, 1.0, 101)
    for a, b in zip(table(inside), paper(inside), strict=True):
        assert np.abs(a - b).max() < 1e-12  # the spline's linear solve: 1.1e-13 measured
    # outside [0.5, 1] the table continues with its end value and slope; the model says out_of_range there
    below = np.array([0.4, 0.2])
    f, df, d2f = table(below)
    f0, df0, _ = paper(np.array([0.5]))
    assert np.allclose(f, f0 + df0 * (below - 0.5)[:, None], atol=1e-13) and np.all(d2f == 0.0)
    model = model_for(with_model(scenario("type200-3s"), "table"))
    assert model.out_of_range(np.array([10.0, 10.0, 10.0]), np.array([0.45, 0.75, 1.0])).tolist() == [
        True,
        False,
        False,
    ]


def test_paper_model_values():
    model = model_for(scenario("type200-3s"))
    v, c = np.array([10.0, 1.0, -2.0]), 0.9
    q = model.quantities(v, c)
    qs = 0.5 * 1.225 * 105.0 * 0.01169
    assert np.allclose(q, [qs * (0.6 - 0.6 * c), qs * (0.35 + 0.1 * c + 0.15 * c * c), qs * 0.122 * (0.05 - 0.05 * c)])
    loads = model.loads(v, c)
    assert np.allclose(loads.force, [-q[1], -q[0], 0.0]) and np.allclose(loads.moment, [0.0, 0.0, q[2]])
    assert model.active and not model.sliding and not model.scaled(0.0).active
    assert np.allclose(model.scaled(0.5).law.poly, 0.5 * model.law.poly)
    assert model.out_of_range(np.array([10.0, 10.0, 150.0]), np.array([0.99, 0.3, 0.99])).tolist() == [
        False, True, True,
    ]  # fmt: skip
    inactive = model_for(scenario("ballistic-pulses"))
    assert not inactive.active and inactive.loads(np.ones((2, 3)), np.ones(2)) is None
    assert not inactive.out_of_range(1e9, -1.0)


def test_sliding_is_first_order_taylor_expansion():
    exact, sliding = models("paper")
    v_h, c_h = np.array([[8.0, 0.5, 0.1]]), np.array([0.97])
    point = sliding.expansion_values(v_h, c_h)
    assert point.shape == (1, POINT_SIZE)
    q_h = sliding.quantities(v_h, c_h, (v_h, c_h))
    assert np.allclose(q_h, exact.quantities(v_h, c_h))  # exact at the expansion point
    for delta in (1e-2, 1e-3):
        v = v_h * (1 + delta)
        err = np.abs(sliding.quantities(v, c_h - delta, (v_h, c_h)) - exact.quantities(v, c_h - delta)).max()
        assert err < 50 * delta**2 * np.abs(q_h).max() + 1e-15  # second-order remainder
    # sliding underestimates the quadratic drag away from the expansion point (the paper's remark)
    v = v_h * 0.8
    assert sliding.quantities(v, c_h, (v_h, c_h))[0, 1] < exact.quantities(v, c_h)[0, 1]


def numpy_state_derivative(y, sc, model, expansion):
    """The despun equations stated in NumPy (docs/formulation.md, section 2)."""
    craft = sc.craft
    inertia = np.asarray(craft.inertia)
    v, dcm, omega = y[3:6], y[6:15].reshape(3, 3), y[15:18]
    force, moment, _ = numpy_loads(sc, model, v, dcm[0, 0], expansion) if model.active else (np.zeros(3),) * 3
    h = inertia * omega + np.array([inertia[0] * craft.spin_rate, 0.0, 0.0])
    return np.concatenate((v, dcm @ force / craft.mass + gravity_vector(sc.environment.gravity),
                           (dcm @ cross_matrix(omega)).ravel(), (moment - np.cross(omega, h)) / inertia))  # fmt: skip


@pytest.mark.parametrize("name", sorted(MODELS))
@pytest.mark.parametrize("sliding", [False, True])
def test_marching_rhs_matches_the_numpy_statement(name, sliding):
    model = models(name)[sliding]
    rhs = DespunRHS(CASES[name], model)
    v_h, c_h = np.array([5.0, 0.4, -0.1]), 0.98
    rhs.set_expansion(v_h, c_h)
    rng = np.random.default_rng(5)
    for _ in range(5):
        y = rng.normal(size=18)
        y[6:15] = rotation_exp(rng.normal(size=3) * 0.2).ravel()
        expected = numpy_state_derivative(y, CASES[name], model, (v_h, c_h))
        assert np.allclose(rhs(0.0, y), expected, rtol=1e-13, atol=1e-13)


def test_table_flight_reproduces_the_paper_flight():
    base = scenario("type200-reduced-spin")
    table = with_model(base, "table")
    for solver in ("statetime", "scipy"):
        a, b = get_solver(solver).solve(base, throw=True), get_solver(solver).solve(table, throw=True)
        assert np.abs(a.x - b.x).max() < 1e-12 * np.abs(a.x).max() and np.abs(a.omega - b.omega).max() < 1e-9


@pytest.mark.parametrize("linearization", ["exact", "sliding"])
def test_every_solver_flies_a_table_law_alike(linearization):
    """A table that is not the quadratic law (a smooth bump added): the state-time solver and
    both references fly the same physics."""
    table = with_model(scenario("type200-reduced-spin"), "table", linearization, bump=0.05)
    paper = get_solver("scipy").solve(scenario("type200-reduced-spin"), throw=True)
    runs = {s: get_solver(s).solve(table, throw=True) for s in ("statetime", "scipy", "exudyn")}
    ref = runs["scipy"]
    assert np.abs(ref.drag - paper.drag).max() > 1e-3 * np.abs(paper.drag).max()  # it is another law
    for solver in ("statetime", "exudyn"):
        assert np.abs(runs[solver].x[:, 0] - ref.x[:, 0]).max() < 5e-8, solver  # the reduced-spin gate
        assert np.abs(runs[solver].omega - ref.omega).max() < 6e-4, solver


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ([[0.5, 0, 0, 0], [0.6, 0, 0, 0], [0.7, 0, 0, 0]], "at least 4 rows"),
        ([[0.5, 0, 0, 0], [0.7, 0, 0, 0], [0.6, 0, 0, 0], [0.8, 0, 0, 0]], "strictly increasing"),
        ([[0.5, 0, 0, 0], [0.6, 0, 0, 0], [0.7, 0, 0, 0], [1.2, 0, 0, 0]], r"in \[-1, 1\]"),
        ([[0.5, 0, 0], [0.6, 0, 0, 0], [0.7, 0, 0, 0], [1.0, 0, 0, 0]], "4 entries"),
        ("missing.csv", "cannot read aerodynamic table"),
        (3.0, "must be a CSV file name"),
    ],
)
def test_bad_tables_name_the_key(table, message):
    doc = scenario("type200-reduced-spin").to_document()
    doc["aero"] = {"model": "table", "table": table}
    with pytest.raises(ScenarioError, match=rf"aero\.table.*{message}"):
        scenario_from_dict(doc, source="case.toml")
    doc["aero"] = {"model": "paper", "table": [[0.5, 0, 0, 0]] * 4}
    with pytest.raises(ScenarioError, match=r"aero\.table: is read only with model = 'table'"):
        scenario_from_dict(doc, source="case.toml")
    doc["aero"] = {"model": "table", "lift": [0.0, 0.0, 0.0], "table": table_rows(scenario("type200-3s").aero)}
    with pytest.raises(ScenarioError, match=r"aero\.lift: the table model reads its coefficients"):
        scenario_from_dict(doc, source="case.toml")


def test_a_table_file_is_read_relative_to_the_scenario(tmp_path):
    rows = table_rows(scenario("type200-3s").aero)
    (tmp_path / "aero.csv").write_text("c11,lift,drag,moment\n" + "\n".join(",".join(map(repr, r)) for r in rows))
    text = scenario("type200-reduced-spin").source and open(scenario("type200-reduced-spin").source).read()
    start, end = text.index("[aero]"), text.index("\n[", text.index("[aero]") + 1)
    (tmp_path / "case.toml").write_text(text[:start] + '[aero]\nmodel = "table"\ntable = "aero.csv"\n' + text[end:])
    from statetime import load_scenario

    sc = load_scenario(tmp_path / "case.toml")
    assert sc.aero.model == "table" and np.allclose(sc.aero.table, rows)
    assert scenario_from_dict(sc.to_document()) == sc  # the rows travel with the scenario (run folders, --resume)
    assert isinstance(model_for(sc).law, CoefficientLaw)
