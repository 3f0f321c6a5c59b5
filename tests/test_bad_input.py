"""Bad input never crashes: bad files, arguments, environments and output folders exit 2 with one line
that names the file and key, before any solving."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import MINIMAL, SCENARIOS, STATETIME, one_line_exit_2

from statetime.errors import ScenarioError
from statetime.reports.cli import main
from statetime.reports.runner.suite import run_suite

# -- bad input never crashes -----------------------------------------------------------------------

BAD_FILES = [
    ("random binary", None, "not UTF-8 text"),
    ("latin-1 name", b'name = "caf\xe9"\n', "not UTF-8 text (byte 11)"),
    ("1e308 s with a pulse train", ("duration = 0.5", "duration = 1e308"), "pulses.rate: 10 Hz from 0.1 s to"),
    ("mass of 401 digits", ("mass = 0.05", "mass = 1" + "0" * 400), "craft.mass: must be finite"),
    ("10^30 elements", ("[pulses]", "[statetime]\nelements_per_interval = " + "1" + "0" * 30 + "\n[pulses]"),
     "statetime.elements_per_interval: must be <= 10000000, got about 1e30"),
    ("integer of 5000 digits", ("mass = 0.05", "mass = 1" + "0" * 5000), "not valid TOML"),
    ("1e308 mass", ("mass = 0.05", "mass = 1e308"), "craft.mass: implies inf (SI) for the weight"),
    ("1e308 impulse", ("linear_impulse = [0.02, 0.0, 0.0]", "linear_impulse = [1e308, 0.0, 0.0]"),
     "pulses.linear_impulse: implies"),
    ("pulses 3e-16 s apart", ("start = 0.1\nrate = 10.0", "times = [0.1, 0.1000000000000003]"),
     "pulses.times[1]: pulses (and the ends of the flight) must be at least 1e-09 x duration"),
    ("a reflection", ("tilt_deg = 1.0", "dcm = [[1,0,0],[0,1,0],[0,0,-1]]"), "is a reflection, not a rotation"),
    ("name ..", ('name = "minimal"', 'name = ".."'), "name: must be 1-64 letters"),
    ("name with a tab", ('name = "minimal"', 'name = "a\\tb"'), "name: must be 1-64 letters"),
    ("name with a newline", ('name = "minimal"', 'name = "a\\nb"'), "name: must be 1-64 letters"),
    ("name with a slash", ('name = "minimal"', 'name = "../x"'), "name: must be 1-64 letters"),
    ("1000 quadrature points", ("[pulses]", "[statetime]\nquadrature_points = 1000\n[pulses]"),
     "statetime.quadrature_points: must be <= 64"),
    ("1,000 nested arrays", ("mass = 0.05", "mass = " + "[" * 1000 + "]" * 1000),
     "nested more deeply than Python can read"),
    ("20 nested arrays", ("mass = 0.05", "mass = " + "[" * 20 + "]" * 20), "craft.mass[0]"),
    ("a table path with a NUL",
     ("start = 0.1\nrate = 10.0\nlinear_impulse = [0.02, 0.0, 0.0]", 'table = "a\\u0000b.csv"'),
     "a\\x00b.csv': a path cannot hold a NUL character"),
]  # fmt: skip


@pytest.mark.parametrize(("case", "change", "words"), BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_bad_scenario_files_exit_2_with_one_line(tmp_path, capsys, case, change, words):
    path = tmp_path / "bad.toml"
    if change is None:
        path.write_bytes(np.random.default_rng(7).bytes(300))
    elif isinstance(change, bytes):
        path.write_bytes(change)
    else:
        assert change[0] in MINIMAL
        path.write_text(MINIMAL.replace(change[0], change[1]))
    err = one_line_exit_2(capsys, ["run", str(path), "--solver", "scipy", "--out", str(tmp_path / "out")])
    assert str(path) in err and words in err
    assert not (tmp_path / "out").exists()  # rejected before the output folder was touched


@pytest.mark.parametrize(("value", "words"), [("[" * 1000 + "]" * 1000, "nested more deeply than Python can read"),
                                             ("[" * 20 + "]" * 20, "nested more than 16 levels deep")])  # fmt: skip
def test_a_set_value_nested_too_deeply_exits_2_with_one_line(tmp_path, capsys, value, words):
    err = one_line_exit_2(capsys, ["run", "torque-free-top", "--set", f"craft.mass={value}", "--out", str(tmp_path)])
    assert err.startswith("statetime: error: --set: craft.mass") and words in err


def test_a_byte_order_mark_and_crlf_are_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    table = tmp_path / "pulses.csv"
    table.write_bytes(b"\xef\xbb\xbft,G1,G2,G3,H1,H2,H3\r\n0.1,0.02,0,0,0,0,0\r\n0.2,0.02,0,0,0,0,0\r\n")
    text = MINIMAL.replace("start = 0.1\nrate = 10.0\nlinear_impulse = [0.02, 0.0, 0.0]", 'table = "pulses.csv"')
    path.write_bytes(b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode())
    from statetime import load_scenario

    sc = load_scenario(path)
    assert sc.pulses.times == (0.1, 0.2) and sc.pulses.linear_impulse[1] == (0.02, 0.0, 0.0)
    table.write_bytes(b"\x00\xff" * 50)
    with pytest.raises(ScenarioError, match="pulses.table: .*pulses.csv: not UTF-8 text"):
        load_scenario(path)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["bench", "SC", "--elements", "0"], "argument --elements: must be an integer >= 1, got 0"),
        (["bench", "SC", "--elements", "-3"], "argument --elements: must be an integer >= 1, got -3"),
        (["bench", "SC", "--threads", "-2"], "argument --threads: must be an integer >= 1, got -2"),
        (["suite", "--jobs", "0"], "argument --jobs: must be an integer >= 1"),
        (["run"], "the following arguments are required: scenario"),
        (["fly"], "invalid choice: 'fly'"),
    ],
)  # fmt: skip
def test_argument_errors_are_one_line(capsys, argv, words):
    argv = [str(SCENARIOS / "ballistic-pulses.toml") if a == "SC" else a for a in argv]
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err.strip()
    assert info.value.code == 2 and "\n" not in err and words in err


def test_bad_environment_and_output_folders_exit_2_before_the_solve(tmp_path, capsys, monkeypatch):
    scenario_file = str(SCENARIOS / "type200-reduced-spin.toml")
    monkeypatch.setenv("STATETIME_THREADS", "abc")
    assert "STATETIME_THREADS: must be an integer >= 0" in one_line_exit_2(capsys, ["run", scenario_file])
    monkeypatch.delenv("STATETIME_THREADS")
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    assert "exists and is not a folder" in one_line_exit_2(capsys, ["run", scenario_file, "--out", str(blocker)])
    err = one_line_exit_2(capsys, ["run", scenario_file, "--out", str(blocker / "sub")])
    assert "a file is in the way" in err

    def read_only(*args, **kwargs):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(os, "open", read_only)  # as root, chmod cannot make a folder read-only
    started = time.perf_counter()
    err = one_line_exit_2(capsys, ["run", scenario_file, "--solver", "statetime", "--out", str(tmp_path / "ro")])
    assert "cannot write to the output folder (Read-only file system)" in err
    assert time.perf_counter() - started < 1.0  # before the solve


def test_a_failed_run_is_not_reported_as_a_nan_gate(tmp_path, capsys):
    text = (SCENARIOS / "type200-reduced-spin.toml").read_text().replace("elements_per_interval = 38",
                                                                         "elements_per_interval = 2")  # fmt: skip
    path = tmp_path / "coarse.toml"
    path.write_text(text)
    assert run_suite([path], out=tmp_path / "out", solvers=["statetime", "scipy"]) == 1
    out = capsys.readouterr().out
    assert "FAILED RUN  type200-reduced-spin / statetime (unresolved)" in out and "FAILED GATE" not in out
    gates = (tmp_path / "out" / "type200-reduced-spin" / "gates.csv").read_text()
    assert "no result" in gates and "statetime has no result" in gates


@pytest.mark.parametrize("kind", ["fifo", "device", "huge"])
def test_files_that_are_not_scenarios_are_refused_before_reading(tmp_path, capsys, kind):
    if kind == "fifo":
        path = tmp_path / "pipe.toml"
        os.mkfifo(path)
    elif kind == "device":
        path = Path("/dev/zero")
    else:
        path = tmp_path / "huge.toml"
        with path.open("wb") as handle:
            handle.truncate(65 * 2**20)  # sparse: 65 MB of nothing
    err = one_line_exit_2(capsys, ["check", str(path)])
    assert str(path) in err and ("not a regular file" in err or "more than any sane one" in err)
    text = (SCENARIOS / "type200-3s.toml").read_text().replace("start = 0.02", 'table = "pipe.csv"')
    if kind == "fifo":  # a pulse table that is a pipe
        os.mkfifo(tmp_path / "pipe.csv")
        lines = [line for line in text.splitlines() if not line.startswith(("rate", "linear_impulse", "angular_imp"))]
        (tmp_path / "case.toml").write_text("\n".join(lines))
        err = one_line_exit_2(capsys, ["check", str(tmp_path / "case.toml")])
        assert "pulses.table" in err and "not a regular file" in err


def test_os_errors_are_one_line(tmp_path, capsys, monkeypatch):
    long = tmp_path / ("x" * 300)
    err = one_line_exit_2(capsys, ["run", str(SCENARIOS / "ballistic-pulses.toml"), "--solver", "scipy",
                                   "--out", str(long)])  # fmt: skip
    assert "name too long" in err.lower()

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "r" / "trajectory.csv"))

    monkeypatch.setattr("statetime.results.trajectory.Trajectory.write", full)
    assert (
        main(["run", str(SCENARIOS / "ballistic-pulses.toml"), "--solver", "scipy", "--out", str(tmp_path / "r")]) == 1
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"statetime: failed: {tmp_path / 'r' / 'trajectory.csv'}: No space left on device"


def test_commands_that_are_not_distributed_refuse_an_mpi_launch(tmp_path):
    mpiexec = Path(sys.executable).parent / "mpiexec"
    if not mpiexec.exists():
        pytest.skip("the mpi extra is not installed")
    cmd = [str(mpiexec), "-n", "2", STATETIME, "suite", str(SCENARIOS / "ballistic-pulses.toml"), "--out",
           str(tmp_path / "s")]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("is not distributed") == 1  # rank 0 alone speaks
    bad = tmp_path / "bad.toml"
    bad.write_text((SCENARIOS / "ballistic-pulses.toml").read_text().replace("mass = ", "mass = -"))
    done = subprocess.run([str(mpiexec), "-n", "2", STATETIME, "run", str(bad), "--out", str(tmp_path / "r")],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and done.stderr.count("craft.mass") == 1


def test_outputs_that_cannot_be_folders_are_refused_before_any_solving(tmp_path, capsys, small_suite):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    capsys.readouterr()  # the fixture's suite output
    err = one_line_exit_2(capsys, ["verify", "torque-free-top", "--orders", "2", "--elements", "100", "--out",
                                   str(blocker)])  # fmt: skip
    assert str(blocker) in err
    err = one_line_exit_2(capsys, ["bench", "torque-free-top", "--study", "scaling", "--out", str(blocker)])
    assert str(blocker) in err
    run_folder = small_suite / "ballistic-pulses" / "scipy"
    for path in run_folder.iterdir():
        path.unlink()
    run_folder.rmdir()
    run_folder.write_text("a file where a run folder was")
    err = one_line_exit_2(capsys, ["suite", str(SCENARIOS / "ballistic-pulses.toml"), "--solvers", "statetime",
                                   "scipy", "--resume", "--out", str(small_suite)])  # fmt: skip
    assert f"{run_folder}: a file is in the way" in err
