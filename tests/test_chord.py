"""The march's chord steps and windows in compiled code (statetime.fem.chord): the same residual, the same
guesses, natural terms and end states, the same steps and the same budget as the Python path, and the Python
path where a formulation gives no compiled kernel."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scenario

from statetime.errors import BudgetError, ConvergenceError
from statetime.fem import assembly
from statetime.fem import march as marching
from statetime.fem.chord import CompiledWindow
from statetime.fem.march import march
from statetime.fem.problem import problem_for
from statetime.fem.rigid_body import cg, dg
from statetime.fem.rigid_body.window import march_state, unpack, window_guess
from statetime.fem.system import DiscreteSystem
from statetime.running.budget import Budget


def marched(name: str, **options):
    sc = scenario(name).with_statetime(strategy="sweep", **options)
    problem, st = problem_for(sc), sc.statetime
    return problem, lambda **kw: march(problem, tol=st.newton_tol, max_iter=st.max_newton, threads=1, **kw)


@pytest.mark.parametrize("name", ["type200-3s", "type200-3s-dg", "type200-3s-cubic"])
def test_the_compiled_window_residual_is_the_assemblys(name):
    """At a point away from the solution (every row O(its terms)), on the first window (node 0's natural
    terms), one that opens with a pulse (its impulse term and, in cG, the previous element's last test
    row) and the last."""
    problem, run = marched(name)
    nodal = assembly.nodal_values(problem, run())
    rng = np.random.default_rng(1)
    starts = problem.mesh.interval_first_element.tolist() + [problem.mesh.n_elements]
    for j in (0, 7, len(starts) - 2):
        window = DiscreteSystem(problem, problem.aero(1.0), nodal, slice(starts[j], starts[j + 1]), threads=1)
        fast = CompiledWindow.of(window)
        u = window.get() * (1.0 + 1e-3 * rng.standard_normal(window.get().shape))
        expected = window.residual(u)
        got = fast.residual(u)
        assert np.abs(got - expected).max() <= 1e-13 * np.abs(expected).max(), (name, j)
        assert np.array_equal(window.get(), u)  # the unknowns written into the shared nodal array, as the assembly's


MESHES = [("type200-3s", {}), ("type200-3s-dg", {}), ("type200-3s", {"order": 4, "elements_per_interval": 12}),
          ("type200-3s-dg", {"order": 2, "elements_per_interval": 16})]  # fmt: skip


@pytest.mark.parametrize(("name", "options"), MESHES)
def test_the_compiled_chord_steps_take_the_python_paths_steps(name, options):
    """Every window compiled (in runs of windows, or each window's chord steps alone), the same Newton
    iterations and Jacobians (the same tests on the same norms), and the same unknowns (measured: equal to the
    last bit)."""
    _, run = marched(name, **options)
    fast_info, steps_info, slow_info = {}, {}, {}
    slow = run(info=slow_info, compiled=False)
    fast, steps = run(info=fast_info), run(info=steps_info, runs=False)
    fast_info, steps_info, slow_info = fast_info["sweep"], steps_info["sweep"], slow_info["sweep"]
    assert fast_info["compiled_windows"] == steps_info["compiled_windows"] == fast_info["windows"]
    assert slow_info["compiled_windows"] == 0
    # the windows on a kept Jacobian ran in compiled runs: all but those that built one
    assert fast_info["run_windows"] == fast_info["windows"] - fast_info["jacobians"]
    assert steps_info["run_windows"] == slow_info["run_windows"] == 0
    for key in ("newton_iterations_total", "iterations_histogram", "jacobians"):
        assert fast_info[key] == steps_info[key] == slow_info[key], key
    for got in (fast, steps):
        assert np.abs(got - slow).max() <= 1e-12 * np.abs(slow).max()


@pytest.mark.parametrize("name", ["type200-3s-sliding", "gyrostat-nutation"])
def test_a_formulation_without_a_compiled_kernel_marches_on_the_python_path(name):
    """The sliding model's expansion points move with the unknowns, and a first-order model's law is passed
    to its kernel as values: their windows take the Python path's steps."""
    info = {}
    marched(name)[1](info=info)
    assert info["sweep"]["compiled_windows"] == 0 and info["sweep"]["run_windows"] == 0
    assert info["sweep"]["windows"] > 1


@pytest.mark.parametrize("max_steps", [1, 6, 37])
def test_a_compiled_march_spends_its_budget_at_the_python_paths_step(max_steps):
    """Each compiled step is spent after its run, one by one, so the budget raises at the same iteration
    with the same words (in the first window's fresh step, in its chord steps, and windows later)."""
    from statetime.scenario.model import Limits

    problem, run = marched("type200-3s-dg")
    outcomes = []
    for compiled in (True, False):
        budget = Budget(Limits(max_steps=max_steps), "statetime", problem.duration)
        with pytest.raises(BudgetError) as info:
            run(budget=budget, compiled=compiled)
        outcomes.append((str(info.value), budget.steps))
    assert outcomes[0] == outcomes[1] and outcomes[0][1] == max_steps + 1


def windows_of(problem):
    return np.array([*problem.mesh.interval_first_element, problem.mesh.n_elements])


@pytest.mark.parametrize("name", ["type200-3s", "type200-3s-dg", "type200-3s-cubic"])
def test_the_compiled_window_hooks_are_the_python_paths(name):
    """At a point away from the solution: the guess from a state with every field nonzero, the natural and
    impulse terms of the first window, a pulse window and the last, and the end state with and without the
    pulse, against the formulation's Python hooks (the closed form of free_motion, natural_terms, end_state
    with the jumps of velocity_jump and rate_jump)."""
    from statetime.models.rigid_body.analytic import free_motion
    from statetime.models.rigid_body.pulses import rate_jump, velocity_jump

    problem, run = marched(name)
    form, mesh = problem.formulation, problem.mesh
    kernel = form.window_kernel(problem, problem.aero(1.0), windows_of(problem))
    module = dg if form.name == "dg" else cg
    rng = np.random.default_rng(3)
    nodal = assembly.nodal_values(problem, run())
    nodal[1:] *= 1.0 + 1e-3 * rng.standard_normal(nodal[1:].shape)
    starts = windows_of(problem)
    tau = mesh.node_times[1 : starts[1] * mesh.stride + 1]
    state = march_state(*(rng.standard_normal(3) for _ in range(4)), nodal[-1, 6:15].reshape(3, 3))
    guess = np.empty((len(tau), mesh.node_size))
    window_guess(kernel.data, state, tau, guess)
    x, v, q, w, dcm = free_motion(tau, *unpack(state), problem.gravity, problem.inertia, problem.spin_rate)
    assert np.allclose(guess, form.motion_nodes(x, v, q, w, dcm), rtol=1e-13, atol=1e-15)
    for j in (0, 7, len(starts) - 2):
        lo, hi = int(starts[j]), int(starts[j + 1])
        window = DiscreteSystem(problem, problem.aero(1.0), nodal, slice(lo, hi), threads=1)
        first = max(lo - 1, 0) if mesh.shared_rows else lo
        got = np.empty((hi - lo) * mesh.stride * mesh.node_size)
        (cg.window_natural_terms if form.name == "cg" else dg.no_natural_terms)(kernel.data, nodal, lo, hi, first, got)
        assert np.array_equal(got, CompiledWindow.of(window).rows.natural), (name, j)
        for pulse in (None, min(j, len(problem.linear_impulse) - 1)):
            end = state.copy()
            module.window_end(kernel.data, nodal, lo, hi, -1 if pulse is None else pulse, end)
            x, v, q, w, dcm = window.end_state()
            if pulse is not None:
                v = v + velocity_jump(dcm, problem.linear_impulse[pulse], problem.mass)
                w = w + rate_jump(problem.angular_impulse[pulse], problem.inertia)
            assert np.allclose(end, march_state(x, v, q, w, dcm), rtol=1e-13, atol=1e-15), (name, j, pulse)


def test_the_cg_windows_with_a_pulse_among_their_unknowns_are_not_compiled():
    """Its impulse term reads C there: such a window takes the Python path (windows of two intervals each)."""
    problem, _ = marched("type200-3s")
    model, starts = problem.aero(1.0), windows_of(problem)
    assert problem.formulation.window_kernel(problem, model, starts).covered.all()
    pairs = problem.formulation.window_kernel(problem, model, starts[::2]).covered
    assert not pairs[:-1].any()


def test_a_triaxial_body_is_marched_from_python():
    """Its closed form (the window's guess) is elliptic, in Python: no compiled windows."""
    info = {}
    marched("tumbling-brick")[1](info=info)
    assert info["sweep"]["run_windows"] == 0 and info["sweep"]["compiled_windows"] > 0


@pytest.mark.parametrize("name", ["type200-3s", "type200-3s-dg"])
def test_a_run_of_windows_ends_where_python_must_take_over(name, monkeypatch):
    """Runs of at most two windows take the same steps; a window that does not converge in its run (one
    iteration allowed) is solved again from Python, which fails it with the Python path's words."""
    _, run = marched(name)
    slow = run(compiled=False)
    monkeypatch.setattr(marching, "MAX_RUN_WINDOWS", 2)
    info = {}
    assert np.abs(run(info=info) - slow).max() <= 1e-12 * np.abs(slow).max()
    assert info["sweep"]["run_windows"] > 2
    problem, _ = marched(name)
    st = scenario(name).statetime
    messages, tried = [], []
    original = marching.WindowRuns.run
    monkeypatch.setattr(marching.WindowRuns, "run", lambda self, j, *a: tried.append(j) or original(self, j, *a))
    for compiled in (True, False):
        with pytest.raises(ConvergenceError) as failed:
            march(problem, tol=st.newton_tol, max_iter=1, threads=1, compiled=compiled)
        messages.append(str(failed.value))
    assert messages[0] == messages[1] and f"window {tried[-1]} " in messages[0]
