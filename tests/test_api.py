"""The Python API as a SciPy user scripts it: solve a path or a scenario, a DataFrame of the
samples, validated copies of a scenario, figures into given axes, errors that list what is valid."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

import statetime
from statetime import ScenarioError


def test_solve_takes_a_path_or_a_bundled_name():
    by_name = statetime.solve("ballistic-pulses", "scipy")
    by_path = statetime.solve(ROOT / "scenarios" / "ballistic-pulses.toml", "scipy")
    assert by_name.ok and np.array_equal(by_name.x, by_path.x)
    with pytest.raises(ScenarioError, match="no such file, nor a bundled scenario"):
        statetime.solve("no-such-scenario")


def test_to_dataframe_has_typed_columns_and_two_rows_at_a_pulse():
    tr = statetime.solve("ballistic-pulses", "scipy")
    df = tr.to_dataframe()
    assert (
        list(df.columns)[:2] == ["t", "side"] and str(df["side"].dtype) == "int8" and str(df["x1"].dtype) == "float64"
    )
    pulse = df[df.side != 0]
    assert len(pulse) == 2 * statetime.load_scenario("ballistic-pulses").pulses.count
    assert (pulse.side.values[::2] == -1).all() and (pulse.side.values[1::2] == 1).all()  # pre-pulse row first
    one_per_time = df[df.side >= 0]
    assert one_per_time.t.is_unique and len(one_per_time) == len(np.unique(tr.t))
    assert len(statetime.Trajectory.failed("x", "why").to_dataframe()) == 0


def test_every_way_of_changing_a_scenario_is_validated():
    sc = statetime.load_scenario("torque-free-top")
    with pytest.raises(ScenarioError, match=r"duration: must be > 0, got -1.0"):
        sc.replace(duration=-1.0)
    with pytest.raises(ScenarioError, match=r"statetime\.order: must be 1, 2, 3 or 4, got 7"):
        sc.with_statetime(order=7)
    with pytest.raises(ScenarioError, match=r"statetime\.order: must be 1, 2, 3 or 4, got 7"):
        statetime.solve(sc, order=7)
    assert sc.with_statetime(order=3).statetime.order == 3


def test_wrong_names_say_what_is_valid():
    with pytest.raises(TypeError, match=r"takes no option 'rtl' \(did you mean 'rtol'\?\); its options: rtol, method"):
        statetime.solve("ballistic-pulses", "scipy", rtl=1e-3)
    with pytest.raises(KeyError, match=r"did you mean 'scipy'"):
        statetime.solve("ballistic-pulses", "scipi")
    assert statetime.__version__.count(".") == 2


def test_figure_functions_draw_into_given_axes_and_select_no_backend():
    probe = "import sys; from statetime.reports.compare import figures; print('pyplot' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False"]  # importing the figure helpers touches neither pyplot nor the (inline) backend
    from matplotlib.figure import Figure

    from statetime.reports.compare import figures

    runs = [statetime.solve("torque-free-top"), statetime.solve("torque-free-top", "scipy")]
    ax = Figure().subplots()
    assert figures.plot_height(runs, ax=ax) is ax and len(ax.lines) == 2
    axes = Figure().subplots(3, 1)
    assert list(figures.plot_errors(runs, axes=axes)) == list(axes) and len(axes[0].lines) == 1


def test_figures_draw_every_run_with_the_callers_labels(tmp_path):
    from matplotlib.figure import Figure

    from statetime.reports.compare import figures

    top = statetime.load_scenario("torque-free-top")
    k2, k3, ref = statetime.solve(top), statetime.solve(top, order=3), statetime.solve(top, "scipy")
    ax = Figure().subplots()
    figures.plot_height([k2, k3, ref], ax=ax)  # two runs of one solver drew one line before
    labels = [line.get_label() for line in ax.lines]
    assert (
        len(labels) == 3 and labels[0].startswith("state-time order=2") and labels[1].startswith("state-time order=3")
    )
    assert len({line.get_color() for line in ax.lines}) == 3
    ax = Figure().subplots()
    figures.plot_height({"mine": k2, "k = 3": k3}, ax=ax)  # KeyError: no solver named 'mine' before
    assert [line.get_label().split(":")[0] for line in ax.lines] == ["mine", "k = 3"]
    one = Figure().subplots()
    assert figures.plot_rates([k2, ref], axes=one) is one and len(one.lines) == 6  # TypeError before
    assert figures.plot_errors({"k = 2": k2, "k = 3": k3, "SciPy": ref}, axes=one) is one
    paths = figures.scenario_figures({"statetime": k2, "scipy": ref}, tmp_path)
    assert all(path.with_suffix(".svg").read_text().lstrip().startswith("<?xml") for path in paths.values())


def test_a_rate_that_oscillates_faster_than_the_panel_is_drawn_as_its_envelope():
    from matplotlib.figure import Figure

    from statetime.reports.compare import figures
    from statetime.results.trajectory import Trajectory

    t = np.linspace(0.0, 3.0, 30001)
    omega = np.column_stack((np.zeros_like(t), 0.5 * np.sin(2 * np.pi * 90 * t), 0.5 * np.cos(2 * np.pi * 90 * t)))
    zeros = np.zeros((len(t), 3))
    eye = np.broadcast_to(np.eye(3), (len(t), 3, 3))
    run = Trajectory.of_rigid_body(t=t, side=np.zeros(len(t), int), x=zeros, v=zeros, omega=omega, dcm=eye, aero=zeros,
                                   solver="scipy")  # fmt: skip
    axes = figures.plot_rates(run, axes=Figure().subplots(3, 1))
    assert axes[0].lines[0].get_xdata().size == len(t)  # omega1: a line of every row
    edges = axes[1].lines
    assert "envelope" in edges[0].get_label() and edges[0].get_xdata().size <= figures.ENVELOPE_BINS
    np.testing.assert_allclose(edges[0].get_ydata(), 0.5, atol=0.01)  # the greatest value per bin


def test_verify_takes_a_scenario_of_ones_own(tmp_path):
    cmd = [sys.executable, "-m", "statetime.reports.cli", "verify", "torque-free-top", "--orders", "2",
           "--elements", "100", "200", "400", "--out", str(tmp_path)]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    import pandas as pd

    orders = pd.read_csv(tmp_path / "orders.csv").set_index("quantity")
    assert abs(orders.loc["rotation", "observed_fit"] - 4.0) < 0.3  # nodal O(h^2k), k = 2
    assert abs(orders.loc["angular_rate", "observed_fit"] - 4.0) < 0.3


def test_verify_quick_on_ones_own_scenario_starts_where_the_mesh_resolves_it(tmp_path, capsys):
    from statetime.reports.runner.verify import own_levels, run_verification

    flight = statetime.load_scenario("type200-reduced-spin")
    # the study's coarsest level for k = 1 (16 per interval) is unresolved here: verify aborted on it
    assert own_levels(flight, 1, None, 3) == [32, 64, 128]
    assert own_levels(flight, 1, [8, 32, 64], 3) == [32, 64] and "levels [8] do not resolve" in capsys.readouterr().out
    with pytest.raises(statetime.StatetimeError, match="needs two levels that resolve the rotation"):
        own_levels(flight, 1, [8, 16, 32], 3)
    assert run_verification(tmp_path, quick=True, scenario=flight, orders=(1,), levels=[32, 64]) == 0
    import pandas as pd

    orders = pd.read_csv(tmp_path / "orders.csv").set_index("quantity")
    assert abs(orders.loc["rotation", "observed_fit"] - 2.0) < 0.3  # nodal O(h^2k), k = 1
