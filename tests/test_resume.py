"""``suite --resume`` keeps a saved run only when the code that would compute it now is the code
that did (statetime's source by content, the solver plugin's distribution, version and module),
and never deletes a run it was not asked to replace."""

from __future__ import annotations

import shutil

from conftest import ROOT, SCENARIOS

from statetime.reports.runner.suite import run_suite
from statetime.results.trajectory import Trajectory
from statetime.running import runinfo

PATHS = [SCENARIOS / "ballistic-pulses.toml"]


def test_the_source_hash_follows_every_byte_of_the_code(tmp_path):
    copy = tmp_path / "statetime"
    shutil.copytree(ROOT / "statetime", copy, ignore=shutil.ignore_patterns("__pycache__", "fem"))
    folders = {"statetime": [copy], "statetime.models.rigid_body": [copy / "models" / "rigid_body"]}
    before = runinfo.source_hash(folders)
    assert runinfo.source_hash(folders) == before
    module = copy / "models" / "rigid_body" / "pulses.py"
    module.write_text(module.read_text().replace("mass", "mass ", 1))  # a change the commit string would not see
    assert runinfo.source_hash(folders) != before
    assert len(runinfo.code_hash()) == 16 and runinfo.provenance()["code_hash"] == runinfo.code_hash()


def test_resume_reruns_what_other_code_computed(tmp_path, capsys, monkeypatch):
    out = tmp_path / "suite"
    assert run_suite(PATHS, out=out, solvers=["statetime", "scipy"]) == 0
    capsys.readouterr()
    assert run_suite(PATHS, out=out, solvers=["statetime", "scipy"], resume=True) == 0
    assert "resume: kept 2 saved runs, running 0" in capsys.readouterr().err
    monkeypatch.setattr(runinfo, "code_hash", lambda: "0123456789abcdef")  # the source changed since
    assert run_suite(PATHS, out=out, solvers=["statetime", "scipy"], resume=True) == 0
    assert "resume: kept" not in capsys.readouterr().err  # nothing kept: every run computed again


def test_resume_with_fewer_solvers_keeps_the_others_runs(tmp_path, capsys):
    out = tmp_path / "suite"
    assert run_suite(PATHS, out=out, solvers=["statetime", "scipy"]) == 0
    saved = (out / "ballistic-pulses" / "statetime" / "trajectory.csv").read_bytes()
    capsys.readouterr()
    assert run_suite(PATHS, out=out, solvers=["scipy"], resume=True, allow_incomplete=True) == 0
    err = capsys.readouterr().err
    assert "runs removed" not in err and "resume: kept 1 saved runs, running 0" in err
    assert Trajectory.read(out / "ballistic-pulses" / "statetime").ok  # not asked to replace it: still there
    assert (out / "ballistic-pulses" / "statetime" / "trajectory.csv").read_bytes() == saved


def test_resume_reruns_a_plugin_whose_version_or_code_changed(tmp_path):
    import os
    import subprocess
    import sys

    plugins = tmp_path / "plugins"
    shutil.copytree(ROOT / "tests" / "plugins", plugins, ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(plugins)}

    def suite(*extra):
        cmd = [sys.executable, "-m", "statetime.reports.cli", "suite", "torque-free-top", "--solvers", "statetime",
               "scipy", "radau", "--out", str(tmp_path / "s"), *extra]  # fmt: skip
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        return proc.stderr

    suite()
    assert "resume: kept 3 saved runs, running 0" in suite("--resume")
    metadata = plugins / "statetime_radau-0.1.dist-info" / "METADATA"
    metadata.write_text(metadata.read_text().replace("Version: 0.1", "Version: 0.2"))
    assert "resume: kept 2 saved runs, running 1" in suite("--resume")  # a new version of the plugin
    module = plugins / "statetime_radau.py"
    module.write_text(module.read_text() + "\n# a change of code under the same version\n")
    assert "resume: kept 2 saved runs, running 1" in suite("--resume")
    assert "resume: kept 3 saved runs, running 0" in suite("--resume")
