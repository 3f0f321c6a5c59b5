"""Command line: files written, exit codes 0 / 1 / 2, one-line errors without tracebacks."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from conftest import MINIMAL, SCENARIOS

from statetime.reports.cli import main
from statetime.scenario.load import load_scenario


def run_cli(*args, cwd=None, env=None):
    return subprocess.run([sys.executable, "-m", "statetime.reports.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, env=None if env is None else {**os.environ, **env})  # fmt: skip


@pytest.mark.parametrize("solver", ("scipy", "exudyn", "statetime"))
def test_run_writes_contract_files(tmp_path, solver):
    out = tmp_path / solver
    code = main(["run", str(SCENARIOS / "ballistic-pulses.toml"), "--solver", solver, "--out", str(out)])
    assert code == 0
    record = json.loads((out / "run.json").read_text())
    assert record["status"] == "converged" and record["solver"] == solver
    assert (out / "trajectory.csv").read_text().startswith("t,side,x1,x2,x3,v1")


def test_bad_input_exit_2_one_line(write_toml):
    path = write_toml(MINIMAL.replace("mass = 0.05", "mass = -0.05"))
    proc = run_cli("run", path, "--solver", "scipy")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "craft.mass" in lines[0] and str(path) in lines[0]


def test_unknown_option_exit_2(tmp_path):
    proc = run_cli("run", SCENARIOS / "ballistic-pulses.toml", "--solver", "autolev")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_failed_solve_exit_1(write_toml, tmp_path):
    text = MINIMAL + "[statetime]\nmax_newton = 1\nnewton_tol = 1e-30\n"
    path = write_toml(text)
    out = tmp_path / "failed"
    proc = run_cli("run", path, "--solver", "statetime", "--out", out)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "did not converge" in proc.stderr
    assert json.loads((out / "run.json").read_text())["status"] == "failed"
    assert not (out / "trajectory.csv").exists()


def test_help():
    proc = run_cli("--help")
    assert proc.returncode == 0 and "run" in proc.stdout and "suite" in proc.stdout
    for sub in ("run", "suite", "report", "verify", "bench"):
        assert run_cli(sub, "--help").returncode == 0


@pytest.mark.parametrize("study", ["work-precision", "scaling", "breakdown"])
def test_bench_studies_write_csv_and_page(tmp_path, study):
    out = tmp_path / study
    name = "type200-reduced-spin" if study == "scaling" else "torque-free-top"
    code = main(["bench", str(SCENARIOS / f"{name}.toml"), "--study", study, "--quick", "--repeats", "1",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    import pandas as pd

    frame = pd.read_csv(out / f"{study}.csv")
    assert (out / f"{study}.html").exists() and len(frame)
    if study == "work-precision":
        assert {"statetime", "scipy", "exudyn"} <= set(frame["solver"]) and (frame["status"] == "converged").all()
        assert frame["height_err"].max() < 1e-3  # every point measured against the tight reference
        assert "state-time newton k=3 sequenced" in set(frame["family"])
        assert {"state-time dG newton k=2", "state-time dG sweep k=3"} <= set(frame["family"])  # both formulations
        assert_priced_or_explained(frame)
    if study == "scaling":
        assert set(frame["strategy"]) == {"newton", "sweep"} and frame["exponent"].notna().all()
    if study == "breakdown":
        total = frame[frame["part"] == "total (wall)"]["seconds"].iloc[0]
        assert 0 < frame[frame["part"] == "linear steps"]["seconds"].sum() < total


def test_work_precision_runs_the_families_asked_for_beside_scipys_curve(tmp_path):
    import pandas as pd

    code = main(["bench", str(SCENARIOS / "torque-free-top.toml"), "--study", "work-precision", "--quick",
                 "--repeats", "1", "--family", "dG sweep", "--out", str(tmp_path)])  # fmt: skip
    frame = pd.read_csv(tmp_path / "work-precision.csv")
    assert code == 0 and set(frame["family"]) == {"state-time dG sweep k=2", "state-time dG sweep k=3",
                                                  "state-time dG sweep k=4", "SciPy DOP853", "compiled DOP853",
                                                  "compiled Dormand-Prince 5(4)"}  # fmt: skip
    assert (frame["status"] == "converged").all()
    assert_priced_or_explained(frame)


def test_the_work_precision_study_of_a_second_model_reads_its_fields(tmp_path):
    """The gyrostat: an error column per field, runs matched on the platform rates w (rad/s), and only
    the families its discretisation and references take (no mesh sequence or tolerance for the generic
    kernels, no fixed-step Exudyn RK44 sized for the lightcraft's spin)."""
    import pandas as pd

    from statetime.reports.runner.bench import work_precision_configs

    scenario = load_scenario(SCENARIOS / "gyrostat-nutation.toml")
    configs = work_precision_configs(scenario)
    families = {c.family for c in configs}
    # the scenario is a dG one: the cG families say so, or they would run dG under cG's name
    assert {c.options["formulation"] for c in configs if c.family.startswith("state-time dG")} == {"dg"}
    assert {c.options["formulation"] for c in configs if c.family.startswith("state-time ")} == {"cg", "dg"}
    assert {"state-time sweep k=3", "state-time dG newton k=3", "Exudyn DOPRI5", "compiled DOP853"} <= families
    assert not {f for f in families if "sequenced" in f or "adaptive" in f or "RK44" in f}
    code = main(["bench", str(SCENARIOS / "gyrostat-nutation.toml"), "--study", "work-precision", "--quick",
                 "--repeats", "1", "--family", "dG sweep k=3", "--set", "statetime.elements_per_interval=32",
                 "--out", str(tmp_path)])  # fmt: skip
    frame = pd.read_csv(tmp_path / "work-precision.csv")
    assert code == 0 and (frame["status"] == "converged").all() and (tmp_path / "work-precision.html").exists()
    assert {"C_err", "w_err", "phi_err", "s_err", "final_w_err", "final_w_floor"} <= set(frame.columns)
    assert "height_err" not in frame
    frame = frame.assign(price_note=frame["price_note"].fillna(""))
    assert (frame["matched_s"].notna() ^ (frame["price_note"] != "")).all()
    dg = frame[frame["family"] == "state-time dG sweep k=3"]
    assert len(dg) == 2 and dg["final_w_err"].min() < 1e-7  # 16 per interval: inside SciPy's curve
    priced = dg[dg["matched_s"].notna()]
    assert len(priced) and priced["fastest"].fillna("").ne("").all()  # priced against a marcher too


def assert_priced_or_explained(frame):
    """Every work-precision row has a price or says why not; on the top's parabolic flight the height
    is exact for every solver, so SciPy's errors are round-off (0 to 1.2e-14 m measured under the
    round-off mode's perturbations, 1 to 16 ulp: 110 times below the 1.4e-12 m floor) and nothing
    can be priced by it."""
    frame = frame.assign(price_note=frame["price_note"].fillna(""))  # an empty note reads back as NaN
    assert (frame["matched_s"].notna() ^ (frame["price_note"] != "")).all()  # a price, or a reason: never a silent NaN
    scipy = frame[frame["family"] == "SciPy DOP853"]
    assert len(scipy) >= 2 and scipy["price_note"].str.startswith("at round-off").all(), scipy.T
    priced = frame[frame["matched_s"].notna()]
    assert np.isfinite(priced["vs_matched"]).all()


def test_matched_cost_interpolates_scipys_curve_and_never_extrapolates():
    import pandas as pd

    from statetime.reports.runner.bench import matched_cost

    frame = pd.DataFrame({
        "family": ["SciPy DOP853"] * 3 + ["state-time sweep k=3"] * 3,
        "wall_s": [1.0, 2.0, 4.0, 1.5, 1.0, 1.0],
        "final_height_err": [1e-4, 1e-6, 1e-8, 1e-7, 1e-9, np.nan],
    })  # fmt: skip
    priced = matched_cost(frame)
    assert priced["matched_s"].iloc[:3].tolist() == pytest.approx([1.0, 2.0, 4.0])  # SciPy against itself: 1
    assert priced["matched_s"].iloc[3] == pytest.approx(np.sqrt(8.0))  # halfway in log error: the geometric mean
    assert priced["vs_matched"].iloc[3] == pytest.approx(1.5 / np.sqrt(8.0))
    assert priced["matched_s"].iloc[4:].isna().all()  # beyond the curve, and a failed run: no price
    assert priced["price_note"].iloc[4].startswith("outside SciPy DOP853's curve")
    assert priced["price_note"].iloc[5].startswith("no error measured")
    assert (priced["price_note"].iloc[:4] == "").all()


def test_every_row_is_priced_against_the_fastest_marcher_at_its_error():
    import pandas as pd

    from statetime.reports.runner.bench import matched_cost

    frame = pd.DataFrame({
        "family": ["SciPy DOP853"] * 3 + ["compiled DOP853"] * 3 + ["compiled Dormand-Prince 5(4)"] * 2
                  + ["state-time sweep k=3"] * 2,
        "wall_s": [1.0, 2.0, 4.0, 0.02, 0.04, 0.08, 0.01, 0.2, 0.5, 0.5],
        "final_height_err": [1e-4, 1e-6, 1e-8, 1e-4, 1e-6, 1e-8, 1e-4, 1e-8, 1e-7, 1e-3],
    })  # fmt: skip
    priced = matched_cost(frame)
    # at 1e-7 m: compiled DOP853 sqrt(0.04 x 0.08), Dormand-Prince 5(4) 0.2^(3/4) x 0.01^(1/4): the cheaper wins
    assert priced["fastest_s"].iloc[8] == pytest.approx(np.sqrt(0.04 * 0.08))
    assert priced["fastest"].iloc[8] == "compiled DOP853"
    assert priced["vs_fastest"].iloc[8] == pytest.approx(0.5 / np.sqrt(0.04 * 0.08))
    assert priced["vs_matched"].iloc[8] == pytest.approx(0.5 / np.sqrt(8.0))
    assert np.isnan(priced["vs_fastest"].iloc[9]) and priced["fastest"].iloc[9] == ""  # outside every curve


def test_matched_cost_leaves_errors_at_round_off_unpriced_with_the_reason():
    import pandas as pd

    from statetime.reports.runner.bench import matched_cost

    floor = 1e-12
    frame = pd.DataFrame({
        "family": ["SciPy DOP853"] * 3 + ["state-time sweep k=3"] * 3,
        "wall_s": [1.0, 2.0, 4.0, 1.5, 1.0, 2.0],
        "final_height_err": [1e-6, 0.0, 7e-15, 1e-7, 5e-13, 1e-6],
        "final_height_floor": [floor] * 6,
    })  # fmt: skip
    priced = matched_cost(frame)
    assert priced["matched_s"].iloc[[1, 2, 4]].isna().all() and not np.isinf(priced["vs_matched"]).any()  # no log(0)
    notes = priced["price_note"]
    assert notes.iloc[1].startswith("at round-off") and notes.iloc[2].startswith("at round-off")
    assert notes.iloc[4].startswith("at round-off")
    # SciPy's curve reaches down to the floor through its cheapest run at round-off (2 s): 1e-7 m is a sixth of
    # the way from 1e-6 m to the floor in log error
    assert priced["matched_s"].iloc[3] == pytest.approx(2.0 ** (1 / 6))
    # with a point above round-off only, and none at it, there is no curve
    alone = matched_cost(frame.iloc[[0, 3]])
    assert alone["matched_s"].isna().all() and "curve has 1 point(s)" in alone["price_note"].iloc[1]
    # with a curve above round-off, the rows above the floor are priced and those below are not
    frame.loc[1, "final_height_err"] = 1e-8
    priced = matched_cost(frame)
    assert priced["matched_s"].iloc[[0, 1, 3, 5]].notna().all() and priced["matched_s"].iloc[[2, 4]].isna().all()


@pytest.mark.parametrize("tightest", [0.97e-11, 1.2e-11])
def test_the_fastest_marcher_is_priced_to_the_floor_whatever_the_last_bits_of_its_tightest_run(tightest):
    """The compiled DOP853's tightest run lands just below or just above the floor (its last bits, from one
    machine to the next): a row between its two tightest runs is priced against it either way, never
    against a slower marcher whose curve happens to reach lower (measured: 0.63x against the compiled
    Dormand-Prince 5(4), where the compiled DOP853 gave 1.4x)."""
    import pandas as pd

    from statetime.reports.runner.bench import matched_cost

    frame = pd.DataFrame({
        "family": ["compiled DOP853"] * 2 + ["compiled Dormand-Prince 5(4)"] * 2 + ["state-time dG sweep k=4"],
        "wall_s": [0.25, 0.42, 0.3, 1.2, 0.388],
        "final_height_err": [1.13e-9, tightest, 1e-8, 1e-11, 4.25e-10],
        "final_height_floor": [1e-11] * 5,
    })  # fmt: skip
    priced = matched_cost(frame)
    assert priced["fastest"].iloc[4] == "compiled DOP853"
    assert priced["vs_fastest"].iloc[4] == pytest.approx(1.39, abs=0.01)


def test_the_work_precision_repeats_are_rounds_over_every_configuration(monkeypatch):
    """Each round runs every configuration once, in turn (a machine's drift falls on every row alike); a
    configuration that fails leaves the later rounds with its row as it failed; each wall time is the median
    of its rounds."""
    from types import SimpleNamespace

    from statetime.reports.runner import bench

    calls = []

    class Solver:
        def solve(self, scenario, *, tag):
            calls.append(tag)
            ok = tag != "broken"
            return SimpleNamespace(ok=ok, status="converged" if ok else "failed", info={"wall_time_s": len(calls)})

    configs = [bench.Config("fake", family, {"tag": family}) for family in ("a", "broken", "b")]
    monkeypatch.setattr(bench, "work_precision_configs", lambda scenario, quick: configs)
    monkeypatch.setattr(bench, "solver_class", lambda name: Solver)
    monkeypatch.setattr(bench, "get_solver", lambda name: SimpleNamespace(solve=lambda *a, **k: None))
    monkeypatch.setattr(bench, "_errors", lambda traj, reference: {"final_height_err": 1e-6})
    monkeypatch.setattr(bench, "roundoff_floor", lambda reference: 0.0)
    frame = bench.work_precision(load_scenario(SCENARIOS / "torque-free-top.toml"), repeats=3)
    assert calls == ["a", "broken", "b", "a", "b", "a", "b"]
    assert frame["wall_s"].tolist()[0::2] == [4.0, 5.0] and np.isnan(
        frame["wall_s"].iloc[1]
    )  # medians of 1, 4, 6 / 3, 5, 7
    assert frame["status"].tolist() == ["converged", "failed", "converged"] and frame["repeats"].tolist() == [3, 0, 3]


def test_version_check_set_and_solvers(tmp_path):
    import statetime
    from statetime import scenario_from_dict
    from statetime.scenario.load import load_scenario

    proc = run_cli("--version")
    assert proc.returncode == 0 and proc.stdout.strip() == f"statetime {statetime.__version__}"
    proc = run_cli("check", "torque-free-top", "--set", "statetime.order=3", "--set", "duration=1.5")
    assert proc.returncode == 0, proc.stderr
    toml = "\n".join(line for line in proc.stdout.splitlines() if not line.startswith("#"))
    import tomllib

    resolved = scenario_from_dict(tomllib.loads(toml))  # every key, defaults included, reads back
    expected = load_scenario("torque-free-top").with_statetime(order=3).replace(duration=1.5)
    assert resolved == expected and "state-time unknowns:" in proc.stdout and "valid" in proc.stdout
    proc = run_cli("check", "torque-free-top", "--set", "statetime.order=7")
    assert (
        proc.returncode == 2
        and "statetime.order: must be 1, 2, 3 or 4, got 7 (formulation 'cg'; 'dg' takes 0-4) (--set)" in proc.stderr
    )
    proc = run_cli("check", "torque-free-top", "--set", "statetime.elemnts_per_interval=4")
    assert proc.returncode == 2 and "did you mean 'elements_per_interval'" in proc.stderr
    out = tmp_path / "run"
    proc = run_cli("run", "torque-free-top", "--solver", "scipy", "--set", "reference.scipy_rtol=1e-8", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "run.json").read_text())["settings"]["rtol"] == 1e-8
    proc = run_cli("solvers")
    assert proc.returncode == 0 and "elements_per_interval" in proc.stdout and "default 12" in proc.stdout
    assert "Exudyn's step" in proc.stdout and " s " in proc.stdout


def test_run_json_records_provenance_and_compile_time_apart(tmp_path):
    out = tmp_path / "run"
    proc = run_cli("run", "torque-free-top", "--out", out)
    assert proc.returncode == 0, proc.stderr
    record = json.loads((out / "run.json").read_text())
    assert record["compile_s"] > record["wall_time_s"]  # loading the kernels (at least) costs more than this solve
    assert {"statetime", "numpy", "scipy", "numba", "exudyn", "python"} <= set(record["versions"])
    assert record["commit"] and len(record["commit"].split("+")[0]) == 40  # run from the checkout
    assert record["machine"]["cores"] >= 1 and "cpu" in record["machine"]


def test_compiling_is_said_while_it_happens_and_only_then(tmp_path):
    cache = {"NUMBA_CACHE_DIR": str(tmp_path / "cache")}  # an empty cache: this process compiles
    first = run_cli("run", "torque-free-top", "--solver", "scipy", "--out", tmp_path / "a", env=cache)
    assert first.returncode == 0 and "compiling the SciPy kernels" in first.stderr, first.stderr
    again = run_cli("run", "torque-free-top", "--solver", "scipy", "--out", tmp_path / "b", env=cache)
    assert again.returncode == 0 and "compiling" not in again.stderr, again.stderr
