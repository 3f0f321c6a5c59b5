"""What a newcomer trips on (issue 42): one component order, the body rate by name, figure helpers
that all take ``ax=``, pages about the scenario at hand, and messages that say what to do."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from conftest import SCENARIOS, chromium, dump_dom

import statetime
from statetime.errors import ConvergenceError, ScenarioError, UsageError
from statetime.results.trajectory import COLUMNS, Trajectory


@pytest.fixture(scope="module")
def runs():
    top = statetime.load_scenario("torque-free-top")
    return [statetime.solve(top, throw=True), statetime.solve(top, "scipy", throw=True)]


# -- one component order, the body rate by name


def test_the_columns_are_in_the_states_order(runs):
    st = runs[0]
    np.testing.assert_array_equal(st.table()[:, 2:20], st.y)  # x, v, C, w: as Trajectory.y and the events
    frame = st.to_dataframe()
    assert list(frame.columns[2:20]) == [*"x1 x2 x3 v1 v2 v3".split(), *(f"C{i}{j}" for i in "123" for j in "123"),
                                         "w1", "w2", "w3"]  # fmt: skip
    np.testing.assert_array_equal(frame[["w1", "w2", "w3"]].to_numpy(), st.omega)


def test_a_run_written_in_the_earlier_column_order_reads_by_name(runs, tmp_path):
    st = runs[0]
    st.write(tmp_path / "run")
    path = tmp_path / "run" / "trajectory.csv"
    old = [*COLUMNS[:8], "w1", "w2", "w3", *COLUMNS[8:17], *COLUMNS[20:]]  # w before C, as written before
    table = st.table()[:, [COLUMNS.index(name) for name in old]]
    np.savetxt(path, table, delimiter=",", header=",".join(old), comments="", fmt="%.17g")
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    from statetime.running.outputs import file_digest

    record["trajectory"]["sha256"] = file_digest(path)
    (tmp_path / "run" / "run.json").write_text(json.dumps(record))
    read = Trajectory.read(tmp_path / "run")
    np.testing.assert_array_equal(read.omega, st.omega)
    np.testing.assert_array_equal(read.dcm, st.dcm)


def test_the_body_rate_is_the_despun_rate_plus_the_spin(runs, tmp_path):
    lightcraft = statetime.solve("type200-reduced-spin", "scipy", throw=True)
    spin = lightcraft.spin_rate
    assert spin == statetime.load_scenario("type200-reduced-spin").craft.spin_rate == 100.0
    np.testing.assert_array_equal(lightcraft.body_rate[:, 1:], lightcraft.omega[:, 1:])
    np.testing.assert_allclose(lightcraft.body_rate[:, 0], lightcraft.omega[:, 0] + spin, rtol=0, atol=1e-12)
    assert abs(lightcraft.omega[-1, 0]) < 1e-6 < 99 < lightcraft.body_rate[-1, 0]  # what a user expects to see
    lightcraft.write(tmp_path / "run")
    read = Trajectory.read(tmp_path / "run")
    np.testing.assert_array_equal(read.body_rate, lightcraft.body_rate)  # run.json records the spin rate
    between = lightcraft.at([0.1, 0.2])
    np.testing.assert_allclose(between.body_rate[:, 0] - spin, between.omega[:, 0], rtol=0, atol=1e-12)
    with pytest.raises(UsageError, match="no body rate"):
        _ = Trajectory.failed("scipy", "diverged").body_rate


# -- figure helpers


def _helpers():
    from statetime.reports.compare import figures

    return figures, figures.PLOTS, figures.PANELS


@pytest.mark.parametrize("key", ["height", "velocity_drag", "rates", "errors", "mesh"])
def test_every_figure_helper_takes_ax_one_axes_or_its_panels(runs, key):
    from matplotlib.figure import Figure

    _, plots, panels = _helpers()
    plot = plots[key]
    one = Figure().subplots()
    plot(runs, ax=one)  # plot_rates(runs, ax=ax) was a TypeError
    several = Figure().subplots(panels[key], 1) if panels[key] > 1 else Figure().subplots()
    plot(runs, ax=several)
    plot(runs, axes=several)  # the same argument under its other name
    with pytest.raises(TypeError, match="not both"):
        plot(runs, ax=one, axes=one)


def test_a_helper_without_axes_draws_through_pyplot():
    probe = ("import matplotlib.pyplot as plt, statetime\n"
             "from statetime.reports.compare import figures\n"
             "run = statetime.solve('torque-free-top', 'scipy', throw=True)\n"
             "for plot in figures.PLOTS.values():\n"
             "    plot(run)\n"
             "print(len(plt.get_fignums()))\n")  # fmt: skip
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == "6"  # plt.show() showed nothing when they were drawn outside pyplot


def test_panels_on_one_axes_keep_a_colour_per_run_and_a_line_style_per_quantity(runs):
    from matplotlib.figure import Figure

    figures, _, _ = _helpers()
    ax = Figure().subplots()
    figures.plot_rates(runs, ax=ax)
    by_run = {}
    for line in ax.lines:
        run, component = line.get_label().split(": ")
        by_run.setdefault(run, set()).add((line.get_color(), line.get_linestyle(), component))
    assert len(by_run) == 2
    for lines in by_run.values():
        assert len({c for c, _, _ in lines}) == 1 and len({s for _, s, _ in lines}) == 3  # 9 lines in one colour before
    assert len({next(iter(lines))[0] for lines in by_run.values()}) == 2
    ax = Figure().subplots()
    figures.plot_velocity_drag(runs, ax=ax)
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert sum(": v1" in t for t in labels) == 2 and sum(": drag" in t for t in labels) == 2  # only drag before


def test_the_errors_figure_draws_each_solvers_own_error_once():
    from matplotlib.figure import Figure

    figures, _, _ = _helpers()
    top = statetime.load_scenario("torque-free-top")
    runs = {name: statetime.solve(top, name, throw=True) for name in ("statetime", "scipy", "exudyn")}
    ax = Figure().subplots()
    figures.plot_errors(runs, ax=ax)
    pairs = {line.get_label().split(":")[0] for line in ax.lines}
    assert pairs == {"state-time vs SciPy", "Exudyn vs SciPy"}  # state-time vs Exudyn lay on state-time vs SciPy


def test_captions_cite_the_paper_only_on_the_papers_cases():
    figures, _, _ = _helpers()
    paper, own = statetime.load_scenario("type200-3s"), statetime.load_scenario("ballistic-pulses")
    assert figures.caption("height", paper).endswith("type200-3s (paper Fig. 6)")
    assert "paper" not in figures.caption("height", own) and "ballistic-pulses" in figures.caption("height", own)


@pytest.mark.browser
@pytest.mark.skipif(chromium() is None and not os.environ.get("CI"), reason="no browser installed")
def test_a_page_speaks_of_its_scenario_and_shows_the_runs_warnings(tmp_path):
    from statetime.reports.runner.suite import rebuild_reports, run_suite

    browser = chromium()
    assert browser, "CI must run the browser test: scripts/setup.sh --browser installs Debian's chromium"
    out = tmp_path / "suite"
    assert run_suite([SCENARIOS / "ballistic-pulses.toml"], out=out, jobs=1, solvers=("statetime", "scipy")) == 0
    record_path = out / "ballistic-pulses" / "statetime" / "run.json"
    record = json.loads(record_path.read_text())
    record["warnings"] = ["the mesh looks coarse: a warning the page must show"]
    record_path.write_text(json.dumps(record))
    assert rebuild_reports(out) == 0
    markdown = (out / "ballistic-pulses" / "report.md").read_text()
    assert "paper Fig." not in markdown and "Height at the final time\n" in markdown
    dom = dump_dom(browser, (out / "ballistic-pulses" / "report.html").as_uri(), tmp_path / "p", budget_ms=10000)
    assert "paper Fig." not in dom and "Height x1 against time: ballistic-pulses" in dom
    assert "a warning the page must show" in dom and re.search(r"<h3[^>]*>Warnings", dom)


# -- messages


def test_an_unknown_solver_is_named_with_the_known_ones():
    with pytest.raises(KeyError) as caught:  # a lookup's error, as before
        statetime.solve("torque-free-top", "dop835")
    assert isinstance(caught.value, UsageError)
    assert str(caught.value).startswith("no solver named 'dop835' (did you mean 'dop853'?); known: statetime")


def test_replace_takes_a_sections_keys_or_dotted_paths():
    sc = statetime.load_scenario("type200-3s")
    by_section = sc.replace(craft={"mass": 0.06})  # "craft.inertia: is required" before
    by_path = sc.replace({"craft.mass": 0.06})
    assert by_section == by_path and by_section.craft.mass == 0.06 and by_section.craft.inertia == sc.craft.inertia
    changed = sc.replace(description="mine", statetime={"order": 3})
    assert changed.description == "mine" and changed.statetime.order == 3 and changed.statetime.tolerance == 0
    with pytest.raises(ScenarioError, match=r"craft.mas: unknown key \(did you mean 'mass'\?\)"):
        sc.replace(craft={"mas": 0.06})


def test_an_initial_attitude_outside_the_model_is_refused_before_the_run(write_toml):
    text = (SCENARIOS / "type200-3s.toml").read_text()
    with pytest.raises(ScenarioError, match=r"initial.tilt_deg: must be within \[-180, 180\] degrees, got 500"):
        statetime.load_scenario(write_toml(text.replace("tilt_deg = 1.0", "tilt_deg = 500.0")))
    upside_down = write_toml(text.replace("tilt_deg = 1.0", "tilt_deg = 140.0"))
    proc = subprocess.run([sys.executable, "-m", "statetime.reports.cli", "check", str(upside_down)],
                          capture_output=True, text=True)  # fmt: skip
    assert proc.returncode == 1 and "valid, but every solver would report it out_of_model" in proc.stdout
    assert "C11 = -0.766" in proc.stdout and "initial.tilt_deg" in proc.stdout  # passed check before


def test_the_newton_hint_offers_continuation_only_where_there_are_aerodynamics():
    with pytest.raises(ConvergenceError) as caught:
        statetime.solve("torque-free-top", max_newton=1, throw=True)
    assert "continuation stages" not in str(caught.value) and "more elements per interval" in str(caught.value)
    with pytest.raises(ConvergenceError) as caught:
        statetime.solve("type200-reduced-spin", max_newton=1, throw=True)
    assert "more continuation stages" in str(caught.value)
