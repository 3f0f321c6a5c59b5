"""What a researcher used to solve_ivp meets first: a result that says what it is in one line, and
mistakes that are answered with the key they meant (issue 28's smaller items)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS, scenario

from statetime import ScenarioError, load_scenario
from statetime.results.trajectory import Trajectory
from statetime.solvers import get_solver


def test_a_result_is_one_line_and_says_whether_it_succeeded():
    trajectory = get_solver("scipy").solve(scenario("type200-reduced-spin"), throw=True)
    text = repr(trajectory)
    assert len(text) < 200 and "status='converged'" in text and f"rows={len(trajectory.t)}" in text  # not 12 kB
    assert trajectory.success and "<table" in trajectory._repr_html_()
    failed = Trajectory.failed("scipy", "the budget is spent\nsecond line")
    assert not failed.success and repr(failed).endswith("message='the budget is spent')")


def test_a_mistyped_setting_from_python_names_the_key():
    with pytest.raises(ScenarioError, match=r"statetime\.ordr: unknown key \(did you mean 'order'\?\)"):
        scenario("type200-reduced-spin").with_statetime(ordr=3)
    with pytest.raises(ScenarioError, match=r"duratoin: unknown key \(did you mean 'duration'\?\)"):
        scenario("type200-reduced-spin").replace(duratoin=1.0)


def test_a_mistyped_bundled_name_lists_the_bundled_ones():
    with pytest.raises(ScenarioError, match=r"no such file, nor a bundled scenario \(did you mean 'type200-3s'\?\); "
                                            r"bundled: .*scale/type200-15s"):  # fmt: skip
        load_scenario("type200-3ss")


def test_a_section_key_at_the_top_level_is_answered_with_its_section():
    with pytest.raises(
        ScenarioError, match=r"order: unknown key at the top level \(did you mean 'statetime.order'\?\)"
    ):
        load_scenario(SCENARIOS / "type200-reduced-spin.toml", {"order": 3})


def test_an_aerodynamic_table_may_carry_comment_lines(tmp_path):
    sc = scenario("type200-3s")
    rows = [(c, *(float(np.polyval(p[::-1], c)) for p in (sc.aero.lift, sc.aero.drag, sc.aero.moment)))
            for c in np.linspace(0.8, 1.0, 6)]  # fmt: skip
    body = "\n".join(",".join(repr(float(v)) for v in r) for r in rows)
    plain, commented = tmp_path / "plain.csv", tmp_path / "commented.csv"
    plain.write_text("c11,lift,drag,moment\n" + body)
    commented.write_text("# measured by ...\n# C11, cL, cD, cM\nc11,lift,drag,moment\n# the first rows\n" + body)
    text = (SCENARIOS / "type200-reduced-spin.toml").read_text()
    start, end = text.index("[aero]"), text.index("\n[", text.index("[aero]") + 1)
    for name in ("plain", "commented"):
        (tmp_path / f"{name}.toml").write_text(text[:start] + f'[aero]\nmodel = "table"\ntable = "{name}.csv"\n'
                                               + text[end:])  # fmt: skip
    assert load_scenario(tmp_path / "commented.toml").aero.table == load_scenario(tmp_path / "plain.toml").aero.table


def test_a_runs_peak_memory_is_its_own_not_the_workers_so_far():
    from statetime.running.runinfo import measured, peak_rss_mb

    earlier = np.ones(50_000_000)  # 400 MB touched by an earlier run of this worker, then freed
    high = peak_rss_mb()
    del earlier
    info: dict = {}
    with measured(info):
        np.ones(1000)
    assert info["peak_rss_scope"] == "run"  # Linux resets VmHWM through /proc/self/clear_refs
    assert info["peak_rss_mb"] < high - 300, (info["peak_rss_mb"], high)  # was the worker's 465 MiB for SciPy


def test_check_says_what_run_would_call_an_unresolved_mesh(capsys):
    from statetime.reports.cli import main

    args = ["check", "type200-3s", "--set", "statetime.elements_per_interval=12"]
    assert main(args) == 1  # was "valid", and run then reported the mesh unresolved
    out = capsys.readouterr().out.strip().splitlines()[-1]
    assert "valid, but a state-time run would be unresolved" in out and "elements_per_interval = 108" in out
    assert main(["check", "type200-3s"]) == 0 and capsys.readouterr().out.strip().endswith("valid")
    assert main(["check", "type200-3s", "--solver", "scipy", "--set", "statetime.elements_per_interval=12"]) == 0


@pytest.mark.parametrize(("name", "options", "counted"), [
    ("statetime", {}, ("nfev", "njev", "nlu", "newton_iterations")),
    ("scipy", {"method": "Radau"}, ("nfev", "njev", "nlu")),
    ("parareal", {}, ("nfev",)),
])  # fmt: skip
def test_the_work_counts_are_where_a_scipy_user_looks(name, options, counted):
    run = get_solver(name).solve(scenario("type200-reduced-spin"), throw=True, **options)
    assert all(isinstance(run.counts[key], int) and run.counts[key] > 0 for key in counted)
    assert (run.nfev, run.njev, run.nlu) == (run.counts["nfev"], run.counts["njev"], run.counts["nlu"])
    assert run.counts["steps"] == run.info["steps"]


def test_to_xarray_has_units_and_the_pulse_side_as_a_dimension():
    run = get_solver("scipy").solve(scenario("type200-reduced-spin"), throw=True)
    ds = run.to_xarray()
    pulse = run.t[run.side == 1][0]
    assert ds.sizes["t"] == len(np.unique(run.t)) and list(ds.side.values) == [-1, 1]
    jump = ds.v.sel(t=pulse, axis=1).values
    np.testing.assert_array_equal(jump, run.v[run.t == pulse, 0])  # pre, then post
    calm = run.t[run.side == 0][5]
    assert ds.x.sel(t=calm, axis=1).values.tolist() == [run.x[run.t == calm, 0][0]] * 2  # one state, both sides
    assert ds.drag.attrs["units"] == "N" and ds.t.attrs["units"] == "s" and ds.attrs["solver"] == "scipy"
