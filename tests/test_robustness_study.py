"""The robustness study: reproducible, resolved cases, continuation that retries and stops with a
bound, and the report of its shares and histograms."""

from __future__ import annotations

import numpy as np
import pandas as pd
from conftest import build, scenario

from statetime.solvers import get_solver

# -- the robustness study --------------------------------------------------------------------------


def test_robustness_cases_are_reproducible_and_resolved():
    from statetime.reports.runner.robustness import MAX_ELEMENTS, draw_case

    base = scenario("type200-3s")
    first, options = draw_case(base, 1, 7)
    again, _ = draw_case(base, 1, 7)
    assert first == again and 0.0 <= options["guess_noise"] <= 1e-5
    sc = build(first)
    assert (
        sc.statetime.order in (1, 2, 3) and (sc.pulses.count + 1) * sc.statetime.elements_per_interval <= MAX_ELEMENTS
    )


def test_robustness_cases_keep_a_mesh_sequence_scaled_to_their_mesh():
    from statetime.reports.runner.robustness import draw_case

    base = scenario("type200-3s").with_statetime(mesh_sequence=[12, 48])  # 192 per interval: 1/16, 1/4
    for index in range(20):
        st = build(draw_case(base, 1, index)[0]).statetime  # a valid scenario: levels below the mesh
        expected = sorted({max(1, round(m * st.elements_per_interval / 192)) for m in (12, 48)})
        assert list(st.mesh_sequence) == [m for m in expected if m < st.elements_per_interval]


def test_a_diverging_continuation_stage_is_retried_with_a_shorter_step():
    """A slowly spinning craft (17 rad/s, 4.6 s): the jump from aero scale 0 to 0.5 diverges;
    the stage is abandoned and the step halved down to 0.0625, then continuation climbs back."""
    from statetime.reports.runner.robustness import draw_case

    doc, _ = draw_case(scenario("type200-3s"), 1, 3)
    traj = get_solver("statetime").solve(build(doc), threads=1)
    assert traj.ok and traj.info["continuation_used"] == [0.0, 0.0625, 0.125, 0.25, 0.5, 1.0]
    assert max(s["iterations"] for s in traj.info["stages"] if s["converged"]) <= 6


def test_a_stalled_continuation_fails_with_a_bound(monkeypatch):
    import statetime.fem.continuation
    from statetime.reports.runner.robustness import draw_case

    monkeypatch.setattr(statetime.fem.continuation, "MAX_STAGES", 4)
    doc, _ = draw_case(scenario("type200-3s"), 1, 3)
    traj = get_solver("statetime").solve(build(doc), threads=1)
    assert (
        traj.status == "failed"
        and "continuation stalled: 4 stages (the limit) reached aero scale 0 of 1" in traj.message
    )
    assert len(traj.info["stages"]) == 4


def test_the_robustness_study_reports_shares_and_histograms(tmp_path):
    from statetime.reports.runner.robustness import robustness, summarise

    cheap = {"duration": (0.5, 0.6), "spin_rate": (0.0, 200.0)}
    frame = robustness(scenario("type200-3s"), count=3, seed=5, jobs=1, ranges=cheap)
    summary = summarise(frame)
    assert summary["cases"] == 3 and set(frame["status"]) <= {"converged", "failed", "unresolved", "out_of_model"}
    assert (
        sum(sum(c.values()) for c in summary["histogram"].values())
        == frame.loc[(frame["status"] == "converged") & (frame["reference"] == "converged"), "iterations"]
        .str.split()
        .str.len()
        .sum()
    )


def test_a_marched_robustness_study_says_it_had_no_continuation_stages():
    """strategy = "sweep" flights have windows, not stages: the summary must not report "0 with every
    stage within 5 iterations" as if the stages had failed the paper's bound."""
    from statetime.reports.compare.bench_report import stage_summary
    from statetime.reports.runner.robustness import summarise

    rows = [{"case": i, "status": "converged", "reference": "converged", "iterations": "", "max_iterations": np.nan,
             "scales": "", "stages": 0, "wall_s": 0.1, "height_error": 1e-6} for i in range(3)]  # fmt: skip
    summary = summarise(pd.DataFrame(rows))
    assert summary["converged"] == 3 and summary["staged"] == 0
    assert stage_summary(summary) == "no continuation stages (the flights were marched window by window)"
    rows[0].update(iterations="2 3", max_iterations=3, scales="0 1", stages=2)
    summary = summarise(pd.DataFrame(rows))
    assert stage_summary(summary).startswith("1 of 1 with every stage within 5 Newton iterations")
