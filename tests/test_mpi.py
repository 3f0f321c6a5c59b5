"""Parallel in time over MPI: the distributed whole-flight Newton on 1, 2 and 4 ranks
gives the serial trajectory; rank 0 alone writes. MPI runs start with the venv's mpiexec."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import SCENARIOS, scenario

from statetime.results.trajectory import Trajectory
from statetime.running.parallel import time_slabs
from statetime.solvers import get_solver

BIN = Path(sys.executable).parent
MPIEXEC, STATETIME = BIN / "mpiexec", BIN / "statetime"
pytestmark = pytest.mark.skipif(not MPIEXEC.exists(), reason="the MPI extra is not installed (pip install -e .[mpi])")
AGREE = 1e-10  # relative to each quantity's largest value


def run_ranks(ranks: int, path: Path, out: Path, solver: str = "statetime") -> subprocess.CompletedProcess:
    cmd = [str(MPIEXEC), "-n", str(ranks), str(STATETIME), "run", str(path), "--solver", solver, "--out", str(out)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def variant(tmp_path: Path, name: str = "type200-reduced-spin", **statetime) -> Path:
    """A bundled scenario with some [statetime] / [aero] settings changed, as a TOML file."""
    import tomli_w

    doc = scenario(name).to_document()
    linearization = statetime.pop("linearization", None)
    if linearization:
        doc["aero"]["linearization"] = linearization
    doc["statetime"].update(statetime)
    label = "-".join(f"{k}{v}" for k, v in statetime.items()).replace(" ", "").replace(",", "_").strip("[]")
    path = tmp_path / f"{name}-{label or 'base'}-{linearization}.toml"
    path.write_text(tomli_w.dumps(doc))
    return path


def assert_same(a: Trajectory, b: Trajectory) -> None:
    assert np.array_equal(a.t, b.t) and np.array_equal(a.side, b.side)
    for name in ("x", "v", "omega", "dcm"):
        x, y = getattr(a, name), getattr(b, name)
        scale = max(float(np.max(np.abs(x))), 1e-12)
        assert float(np.max(np.abs(x - y))) <= AGREE * scale, (name, float(np.max(np.abs(x - y))) / scale)


def test_time_slabs_are_whole_intervals_balanced_by_elements():
    sc = scenario("type200-3s")
    from statetime.fem.mesh import TemporalMesh

    mesh = TemporalMesh.from_scenario(sc)
    for ranks in (1, 2, 3, 8):
        slabs = time_slabs(mesh.interval_first_element, mesh.n_elements, ranks)
        assert slabs[0][0] == 0 and slabs[-1][1] == mesh.n_elements
        assert all(a[1] == b[0] for a, b in zip(slabs, slabs[1:], strict=False))
        assert all(lo in mesh.interval_first_element for lo, _ in slabs)
        sizes = [hi - lo for lo, hi in slabs]
        assert max(sizes) - min(sizes) <= 2 * sc.statetime.elements_per_interval  # 75 intervals: near-even
        weighted = time_slabs(mesh.interval_first_element, mesh.n_elements, ranks, first_weight=2.0)
        if ranks > 1:
            first, rest = weighted[0][1], [hi - lo for lo, hi in weighted[1:]]
            assert abs(first - 2 * np.mean(rest)) <= 2 * sc.statetime.elements_per_interval


@pytest.mark.parametrize(
    ("settings", "ranks"),
    [
        ({"order": 1, "elements_per_interval": 120}, 2),
        ({"order": 2}, 2),
        ({"order": 3, "elements_per_interval": 16}, 2),
        ({"order": 2, "linearization": "sliding"}, 2),
        ({"order": 3, "elements_per_interval": 16, "linearization": "sliding", "slab_interface": "propagator"}, 4),
        ({"order": 3, "elements_per_interval": 16, "mesh_sequence": [4, 8]}, 2),
        ({"order": 2, "slab_interface": "propagator"}, 2),
        ({"order": 3, "elements_per_interval": 16, "linearization": "sliding", "slab_interface": "pipeline"}, 4),
        ({"order": 2}, 1),
        ({"formulation": "dg", "order": 2}, 2),
        ({"formulation": "dg", "order": 1, "elements_per_interval": 120, "linearization": "sliding",
          "slab_interface": "propagator"}, 4),
        ({"formulation": "dg", "order": 3, "elements_per_interval": 16, "mesh_sequence": [4, 8]}, 2),
    ],
)  # fmt: skip
def test_distributed_newton_gives_the_serial_trajectory(tmp_path, settings, ranks):
    path = variant(tmp_path, **settings)
    from statetime import load_scenario

    serial = get_solver("statetime").solve(load_scenario(path), throw=True)
    done = run_ranks(ranks, path, tmp_path / "par")
    assert done.returncode == 0, done.stderr[-3000:]
    parallel = Trajectory.read(tmp_path / "par")
    assert_same(serial, parallel)
    record = json.loads((tmp_path / "par" / "run.json").read_text())
    if ranks > 1:
        assert record["distributed"]["ranks"] == ranks and len(record["distributed"]["per_rank"]) == ranks
        assert f"converged on {ranks} ranks" in done.stdout
    # the same global Newton; the step differs in round-off, which may cost one more iteration
    # where a stage ends near newton_tol (4 slabs, k = 3, sliding: 2 iterations in stage 0, not 1)
    steps = np.array(record["newton_iterations"]) - np.array(serial.info["newton_iterations"])
    assert np.all(np.abs(steps) <= 1)


@pytest.mark.parametrize("formulation", ["dg", "cg"])
def test_the_parallel_prefix_gives_the_serial_trajectory_in_log2_rounds(tmp_path, formulation):
    path = variant(tmp_path, formulation=formulation, order=2, slab_interface="prefix")
    from statetime import load_scenario

    serial = get_solver("statetime").solve(load_scenario(path), throw=True)
    # 8 ranks on this machine's 2 cores: oversubscribed, a correctness check (dG: the 2, 4 and 8;
    # cG, whose maps grow faster, to 4: two rounds of compositions)
    for ranks in (2, 4, 8) if formulation == "dg" else (2, 4):
        out = tmp_path / f"prefix-{ranks}"
        done = run_ranks(ranks, path, out)
        assert done.returncode == 0, done.stderr[-3000:]
        assert_same(serial, Trajectory.read(out))
        facts = json.loads((out / "run.json").read_text())["distributed"]
        assert facts["interface"] == "prefix" and facts["interface_at_end"] == "prefix"
        assert facts["interface_rounds"] == int(np.ceil(np.log2(ranks))) == len(facts["prefix_growth"])
        # the 0.5 s flight's slab maps compose safely (on 2 ranks the one composition is with f_0 = 0)
        assert facts["prefix_amplification"] < 1e8 and (ranks == 2 or facts["prefix_amplification"] > 0)


def test_the_prefix_falls_back_to_the_root_recurrence_where_composing_would_lose_the_step(tmp_path, monkeypatch):
    path = variant(tmp_path, formulation="cg", order=2, slab_interface="prefix")
    from statetime import load_scenario

    serial = get_solver("statetime").solve(load_scenario(path), throw=True)
    out = tmp_path / "fallback"
    env_run = subprocess.run([str(MPIEXEC), "-n", "4", sys.executable, "-c",
                              "import sys, statetime.fem.scan as s; s.MAX_AMPLIFICATION = 1.0; "
                              "from statetime.reports.cli import main; sys.exit(main(sys.argv[1:]))",
                              "run", str(path), "--solver", "statetime", "--out", str(out)],
                             capture_output=True, text=True, timeout=300)  # fmt: skip
    assert env_run.returncode == 0, env_run.stderr[-3000:]
    assert_same(serial, Trajectory.read(out))  # never a wrong step
    record = json.loads((out / "run.json").read_text())
    assert record["distributed"]["interface_at_end"] == "pipeline"
    assert any("would lose the step" in w for w in record["warnings"])


def test_serial_solvers_under_mpiexec_run_once_on_rank_0(tmp_path):
    done = run_ranks(2, SCENARIOS / "ballistic-pulses.toml", tmp_path / "scipy", solver="scipy")
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.count("converged") == 1 and Trajectory.read(tmp_path / "scipy").ok


def test_a_busy_output_folder_stops_every_rank(tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    (out / ".statetime.lock").write_text("1\n")  # pid 1 is alive
    done = run_ranks(2, SCENARIOS / "ballistic-pulses.toml", out)
    assert done.returncode == 2 and done.stderr.count("another statetime process") == 1


def test_parareal_converges_to_the_scipy_trajectory():
    sc = scenario("type200-reduced-spin")
    fine = get_solver("scipy").solve(sc, throw=True)
    para = get_solver("parareal").solve(sc, throw=True, slabs=4)
    assert 1 <= para.info["parareal_iterations"] <= 4 and para.info["parareal_changes"][-1] <= 1.0
    assert float(np.max(np.abs(para.x - fine.x))) < 1e-9  # measured 1e-15: within the fine tolerance
    assert float(np.max(np.abs(para.omega - fine.omega))) < 1e-7


def test_parareal_on_two_ranks_is_the_serial_parareal(tmp_path):
    path = SCENARIOS / "type200-reduced-spin.toml"
    from statetime import load_scenario

    serial = get_solver("parareal").solve(load_scenario(path), throw=True, slabs=2)
    done = run_ranks(2, path, tmp_path / "para", solver="parareal")
    assert done.returncode == 0, done.stderr[-2000:]
    parallel = Trajectory.read(tmp_path / "para")
    assert_same(serial, parallel)
    assert json.loads((tmp_path / "para" / "run.json").read_text())["parareal_iterations"] == serial.info[
        "parareal_iterations"]  # fmt: skip


def test_the_parallel_study_measures_and_projects(tmp_path):
    from statetime.reports.cli import main

    assert main(["bench", str(SCENARIOS / "type200-reduced-spin.toml"), "--study", "parallel", "--ranks", "1", "2",
                 "--out", str(tmp_path)]) == 0  # fmt: skip
    import pandas as pd

    measured = pd.read_csv(tmp_path / "parallel-measured.csv")
    assert set(measured["method"]) == {"statetime", "parareal"} and (measured["status"] == "converged").all()
    assert (measured["agreement"] < 1e-10).all()
    model = pd.read_csv(tmp_path / "parallel-model.csv")
    assert set(model["ranks"]) == {10, 100, 1_000, 10_000, 100_000} and (model["wall_s"] > 0).all()
    assert set(measured.loc[measured["method"] == "statetime", "interface"]) == {
        "-",
        "pipeline",
        "propagator",
        "prefix",
    }
    assert {"state-time (pipeline)", "state-time (root recurrence, as built)", "state-time (parallel prefix)"} <= set(
        model["method"]
    )
    facts = json.loads((tmp_path / "parallel-facts.json").read_text())
    assert facts["link"]["latency_s"] > 0 and facts["costs"]["assembly"] > 0 and facts["costs"]["single"] > 0
    assert facts["link"]["allreduce_s"] > 0 and facts["link"]["sendrecv_s"] > 0  # what the model's collectives cost
    assert set(facts["model_check"]["p2"]) == {"pipeline", "propagator", "prefix"}
    assert all(v["wall_ratio"] > 0 for v in facts["model_check"]["p2"].values())
    assert (tmp_path / "parallel.html").exists() and (tmp_path / "parallel.png").exists()
