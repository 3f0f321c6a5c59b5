"""The examples run as a user runs them: the quick-start script, and the notebook top to bottom
in a real Jupyter kernel."""

from __future__ import annotations

import subprocess
import sys

from conftest import ROOT


def test_the_quickstart_script_runs(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), str(tmp_path / "h.png")],
                          capture_output=True, text=True, cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "height" in proc.stdout and (tmp_path / "h.png").stat().st_size > 1000


def test_the_notebook_runs_top_to_bottom(tmp_path):
    import nbformat
    from nbclient import NotebookClient

    notebook = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    source = "\n".join(cell.source for cell in notebook.cells if cell.cell_type == "code")
    assert all(use in source for use in (".at(", "events=", "statetime.sweep("))  # what a solve_ivp user looks for
    NotebookClient(
        notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)  # the plot was drawn inline


def test_the_scenario_reference_names_every_key_the_bundled_files_use():
    import tomllib

    from statetime.models import model_class
    from statetime.scenario.schema import OPEN, key_reference

    documented = {row["key"] for row in key_reference()}
    used = set()
    for path in (ROOT / "scenarios").rglob("*.toml"):
        document = tomllib.loads(path.read_text())
        body = model_class(document.get("model", "rigid_body"))
        for name, value in document.items():
            if name == "parameters":  # a model's own keys: its declared parameters, the reference's one table
                assert set(value) <= set(body.parameters), (path, set(value) - set(body.parameters))
                used.add(name)
                continue
            fields = {f.name for f in body.state.fields} if name == "gates" and "craft" not in body.sections else ()
            used |= {f"{name}.{OPEN if k in fields else k}" for k in value} if isinstance(value, dict) else {name}
    assert used <= documented, used - documented
    assert {"statetime.order", "aero.table", "pulses.start", "initial.tilt_deg", "limits.wall_time"} <= documented
