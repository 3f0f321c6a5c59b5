"""The diffrax peer (statetime.reference.diffrax_ref) and the JAX statement of the law it flies
(statetime.reference.jax_law): the law equals the compiled one on random states of every model, exact
and sliding, derivatives and loads included; diffrax's flights agree with SciPy's within tolerance."""

from __future__ import annotations

import importlib.util
import multiprocessing

import numpy as np
import pytest
from conftest import scenario

# JAX runs only in a spawned worker: a pytest process that has loaded it (multithreaded) must not fork
# later tests' workers (as tests/test_scan.py does it). diffrax is the accel extra, which `make setup` installs.
pytestmark = pytest.mark.skipif(importlib.util.find_spec("diffrax") is None, reason="the accel extra is not installed")


@pytest.fixture(scope="module")
def jax_worker():
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        yield pool


from statetime.models.rigid_body.aero import LOADS_SIZE, model_for, point_loads  # noqa: E402
from statetime.models.rigid_body.dynamics import DespunRHS, despun_derivative, despun_linearization  # noqa: E402
from statetime.reference.jax_law import derivative, jax_modules, law_parameters, loads  # noqa: E402
from statetime.scenario.load import with_settings  # noqa: E402
from statetime.solvers import run_solver  # noqa: E402

STATES = 1000
TABLE = [[0.5, 0.1, 0.3, 0.01], [0.8, 0.05, 0.25, 0.005], [0.95, 0.02, 0.22, 0.002], [1.0, 0.0, 0.2, 0.0]]


def case_of(name: str):
    if name != "table":
        return scenario(name)
    from statetime import scenario_from_dict

    doc = scenario("type200-3s").to_document()
    aero = {k: v for k, v in doc["aero"].items() if k not in ("lift", "drag", "moment")}
    doc["aero"] = {**aero, "model": "table", "table": TABLE}  # a cubic spline through the rows
    return scenario_from_dict(doc, source="a tabulated law")


MODELS = {"paper, exact": "type200-3s", "paper, sliding": "type200-3s-sliding", "table, exact": "table"}


def random_states(rng, n: int) -> np.ndarray:
    """States of a flight in the model's range: speeds up to 60 m/s, C a rotation near the vertical."""
    from scipy.spatial.transform import Rotation

    y = np.empty((n, 18))
    y[:, 0:3] = rng.normal(0.0, 5.0, (n, 3))
    y[:, 3:6] = rng.normal(0.0, 20.0, (n, 3))
    tilt = Rotation.from_rotvec(rng.normal(0.0, 0.4, (n, 3)))
    y[:, 6:15] = tilt.as_matrix().reshape(n, 9)
    y[:, 15:18] = rng.normal(0.0, 50.0, (n, 3))
    return y


@pytest.mark.parametrize("case", list(MODELS))
def test_the_jax_law_is_the_compiled_law(jax_worker, case):
    """1,000 random states (each with its own expansion point when the law slides): the right-hand side,
    its Jacobian (jax.jacfwd against the compiled linearisation) and the loads, to 1e-13 of their size."""
    errors, loaded, active = jax_worker.apply(_law_errors, (case,))
    assert max(errors.values()) <= 1e-13, errors
    assert loaded or not active  # the loads are there to compare


def _law_errors(case: str):
    jax, jnp = jax_modules()
    sc = case_of(MODELS[case])
    model = model_for(sc)
    rhs = DespunRHS(sc, model)
    rng = np.random.default_rng(11)
    ys = random_states(rng, STATES)
    opening = ys + rng.normal(0.0, 1e-2, ys.shape)  # the state that opened each one's interval
    points = np.zeros((STATES, len(rhs.aero.point)))
    for n, o in enumerate(opening):
        if model.sliding_active:
            rhs.set_expansion(o[3:6], o[6])
        points[n] = rhs.aero.point
    params = law_parameters(rhs)
    sliding = params.pop("sliding")

    def field(y, point):
        return derivative(y, {**params, "point": point, "sliding": sliding})

    def drag_and_moment(y, point):
        force, moment = loads(y[3:6], y[6], {**params, "point": point, "sliding": sliding})
        return jnp.concatenate((force, moment))

    theirs = np.asarray(jax.jit(jax.vmap(field))(ys, points))
    jacobians = np.asarray(jax.jit(jax.vmap(jax.jacfwd(field)))(ys, points))
    their_loads = np.asarray(jax.jit(jax.vmap(drag_and_moment))(ys, points))
    a = rhs.aero
    ours, a_out = np.empty((STATES, 18)), np.empty((STATES, 18, 18))
    despun_linearization(ys, rhs.craft, a.law, points, np.arange(STATES), a.k, a.active, a.sliding, ours, a_out)
    pairs = zip(ys, points, strict=True)
    our_loads = np.array([point_loads(y[3], y[4], y[5], y[6], a.law, p, a.k, a.sliding) for y, p in pairs])
    single, direct = np.empty(18), 0.0  # the marching right-hand side itself, on a few of them
    for y, p, row in zip(ys[:50], points[:50], theirs[:50], strict=True):
        despun_derivative(y, rhs.craft, a.law, p, a.k, a.active, a.sliding, np.zeros(LOADS_SIZE), rhs.work, single)
        direct = max(direct, float(np.max(np.abs(row - single)) / np.max(np.abs(single))))

    def worst(mine, compiled):
        size = np.max(np.abs(compiled.reshape(STATES, -1)), axis=1)
        return float(np.max(np.max(np.abs((mine - compiled).reshape(STATES, -1)), axis=1) / np.maximum(size, 1e-300)))

    errors = {"f": worst(theirs, ours), "jacobian": worst(jacobians, a_out), "loads": worst(their_loads, our_loads),
              "despun_derivative": direct}  # fmt: skip
    return errors, bool(np.max(np.abs(our_loads)) > 1e-3), bool(model.active)


def final_state(run) -> np.ndarray:
    return np.concatenate([run.x[-1], run.v[-1], run.omega[-1], run.dcm[-1].ravel()])


@pytest.mark.parametrize("method", ["Dopri8", "Tsit5"])
@pytest.mark.parametrize("name", ["type200-reduced-spin", "type200-3s-sliding", "tumbling-brick"])
def test_diffrax_flights_agree_with_scipy_within_their_tolerance(jax_worker, name, method):
    rtol = 1e-8
    theirs = run_solver("scipy", scenario(name), rtol=1e-12)
    ok, message, x, compile_s = jax_worker.apply(_diffrax_flight, (name, method, rtol))
    assert ok, message
    scale = np.max(np.abs(theirs.x))
    assert np.max(np.abs(x - theirs.x)) <= 1e3 * rtol * max(scale, 1.0)


def _diffrax_flight(name: str, method: str, rtol: float):
    ours = run_solver("diffrax", scenario(name), rtol=rtol, method=method)
    return ours.ok, ours.message, ours.x, ours.info.get("compile_s")


def test_batched_flights_are_the_single_flights(jax_worker):
    from statetime.models import model_of

    sc = scenario("type200-reduced-spin")
    y0 = model_of(sc).initial_state()
    batch = np.repeat(y0[None], 4, axis=0)
    batch[:, 15:18] += np.linspace(0.0, 0.3, 4)[:, None]  # four initial transverse rates
    finals = jax_worker.apply(_batched, (batch,))
    for row, start in zip(finals, batch, strict=True):
        one = with_settings(sc, {"initial.angular_velocity": start[15:18].tolist()})
        single = run_solver("scipy", one, rtol=1e-12)
        y = np.concatenate([single.x[-1], single.v[-1], single.dcm[-1].ravel(), single.omega[-1]])  # y's layout
        assert np.max(np.abs(row - y)) <= 1e-5 * np.max(np.abs(y))


def _batched(batch):
    from statetime.reference.diffrax_ref import batched_final_states

    return batched_final_states(scenario("type200-reduced-spin"), batch, 1e-9)


def test_this_process_never_loaded_jax():
    """Run after the tests above (pytest keeps a module's order): JAX stayed in the spawned worker."""
    import sys

    assert "jax" not in sys.modules
