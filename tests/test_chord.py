"""The march's chord steps in compiled code (statetime.fem.chord): the same residual, the same steps and the
same budget as the Python path, and the Python path where a formulation gives no compiled kernel."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import scenario

from statetime.errors import BudgetError
from statetime.fem import assembly
from statetime.fem.chord import CompiledWindow
from statetime.fem.march import march
from statetime.fem.problem import problem_for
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
    """Every window compiled, the same Newton iterations and Jacobians (the same tests on the same norms),
    and the same unknowns (measured: equal to the last bit)."""
    _, run = marched(name, **options)
    fast_info, slow_info = {}, {}
    fast, slow = run(info=fast_info), run(info=slow_info, compiled=False)
    fast_info, slow_info = fast_info["sweep"], slow_info["sweep"]
    assert fast_info["compiled_windows"] == fast_info["windows"] and slow_info["compiled_windows"] == 0
    for key in ("newton_iterations_total", "iterations_histogram", "jacobians"):
        assert fast_info[key] == slow_info[key], key
    assert np.abs(fast - slow).max() <= 1e-12 * np.abs(slow).max()


@pytest.mark.parametrize("name", ["type200-3s-sliding", "gyrostat-nutation"])
def test_a_formulation_without_a_compiled_kernel_marches_on_the_python_path(name):
    """The sliding model's expansion points move with the unknowns, and a first-order model's law is passed
    to its kernel as values: their windows take the Python path's steps."""
    info = {}
    marched(name)[1](info=info)
    assert info["sweep"]["compiled_windows"] == 0 and info["sweep"]["windows"] > 1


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
