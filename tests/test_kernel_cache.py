"""The compiled kernels' cache (statetime.running.kernels): one folder per version of the code,
never beside a module, and a damaged entry is a miss, never an error or another kernel's code."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numba
import pytest
from conftest import ROOT

from statetime.running import kernels, runinfo

# two small kernels of the package, one calling the other: law_at of f = 1 + 2x + 3x^2 on one piece
PROGRAM = """
import numpy as np
import statetime
from statetime.models.rigid_body.aero import expansion_at, law_at
law = np.array([1.0, 0.0] + [1.0, 2.0, 3.0, 0.0] * 3)
coef, point = np.zeros(9), np.zeros(32)
law_at(0.5, law, coef)
expansion_at(2.0, 0.0, 0.0, 0.5, law, np.ones(3), np.zeros(9), point)
print(float(coef[0]), float(coef[3]), float(point[0]), float(point[2]))
"""
EXPECTED = "2.75 5.0 2.0 11.0"  # f(0.5), f'(0.5), V, then K V^2 f = 4 x 2.75


def run(environ: dict) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    return subprocess.run([sys.executable, "-c", PROGRAM], capture_output=True, text=True, timeout=300,
                          env={**env, **environ}, cwd=ROOT)  # fmt: skip


def module_side_kernels() -> list[Path]:
    return [p for folder in ("statetime", "reference", "reports") for p in (ROOT / folder).rglob("*.nb[ic]")]


def test_every_kernel_of_the_package_goes_through_the_versioned_cache():
    """No statetime dispatcher keeps numba's own cache (beside its module, stamped by that module's time)."""
    import statetime.fem.blocks  # noqa: F401  the modules with kernels
    import statetime.fem.rigid_body.dg  # noqa: F401
    import statetime.fem.rigid_body.estimate  # noqa: F401
    import statetime.fem.rigid_body.gauss  # noqa: F401
    import statetime.models.rigid_body.analytic  # noqa: F401

    ours = [m for m in list(sys.modules.values()) if (getattr(m, "__name__", "") or "").startswith("statetime")]
    found = [v for m in ours for v in vars(m).values() if isinstance(v, numba.core.registry.CPUDispatcher)]
    assert len(found) > 20
    for dispatcher in found:
        assert type(dispatcher._cache).__name__ in ("VersionedCache", "NullCache"), dispatcher
        if type(dispatcher._cache).__name__ == "VersionedCache":
            assert Path(dispatcher._cache.cache_path).name == runinfo.code_hash()


def test_an_unusable_cache_folder_falls_back_to_a_versioned_one_never_beside_the_modules(tmp_path):
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    before = module_side_kernels()
    done = run({"NUMBA_CACHE_DIR": str(blocked), "XDG_CACHE_HOME": str(blocked), "TMPDIR": str(tmp_path)})
    assert done.returncode == 0 and done.stdout.split() == EXPECTED.split(), done.stderr
    assert module_side_kernels() == before
    assert list((tmp_path / f"statetime-numba-{os.getuid()}" / runinfo.code_hash()).glob("*law_at*.nbi"))


def test_no_writable_folder_turns_caching_off(tmp_path, monkeypatch):
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    monkeypatch.setattr(kernels.tempfile, "gettempdir", lambda: str(blocked))
    environ = {"NUMBA_CACHE_DIR": str(blocked), "XDG_CACHE_HOME": str(blocked), "HOME": str(blocked)}
    assert kernels.use_numba_cache_of_this_code(environ) is None and environ["NUMBA_CACHE_DIR"] == str(blocked)


def test_kernel_folders_are_kept_per_version_of_the_code(tmp_path):
    """The folder is the code's hash, the oldest beyond NUMBA_CACHE_VERSIONS go; NUMBA_CACHE_DIR is the
    base when set, and an inherited one that names this version is kept as it is."""
    base = tmp_path / "statetime" / "numba"
    for i, name in enumerate(["v1", "v2", "v3", "v4", "v5"]):
        (base / name).mkdir(parents=True)
        os.utime(base / name, (i, i))
    environ = {"XDG_CACHE_HOME": str(tmp_path)}
    folder = kernels.use_numba_cache_of_this_code(environ)
    assert folder == base / runinfo.code_hash() and environ["NUMBA_CACHE_DIR"] == str(folder)
    assert sorted(p.name for p in base.iterdir()) == sorted(["v3", "v4", "v5", runinfo.code_hash()])
    mine = tmp_path / "mine"
    assert kernels.use_numba_cache_of_this_code({"NUMBA_CACHE_DIR": str(mine)}) == mine / runinfo.code_hash()
    again = {"NUMBA_CACHE_DIR": str(mine / runinfo.code_hash())}
    assert kernels.use_numba_cache_of_this_code(again) == mine / runinfo.code_hash()


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: len(path.read_bytes()) // 2])


def _empty(path: Path) -> None:
    path.write_bytes(b"")


def _garble(path: Path) -> None:
    data = bytearray(path.read_bytes())
    for i in range(0, len(data), 7):
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", [_truncate, _empty, _garble])
@pytest.mark.parametrize("which", ["nbi", "nbc"])
def test_a_damaged_cache_entry_is_a_miss(tmp_path, damage, which):
    cache = tmp_path / "cache"
    first = run({"NUMBA_CACHE_DIR": str(cache)})
    assert first.returncode == 0 and first.stdout.split() == EXPECTED.split(), first.stderr
    files = sorted((cache / runinfo.code_hash()).glob(f"*.{which}"))
    assert files
    for path in files:
        damage(path)
    again = run({"NUMBA_CACHE_DIR": str(cache)})
    assert again.returncode == 0 and again.stdout.split() == EXPECTED.split(), again.stderr
    assert "Traceback" not in again.stderr
    healed = run({"NUMBA_CACHE_DIR": str(cache)})  # the entries were rewritten
    assert healed.returncode == 0 and healed.stdout.split() == EXPECTED.split(), healed.stderr


def test_another_kernels_data_file_in_its_place_is_a_miss(tmp_path):
    cache = tmp_path / "cache"
    assert run({"NUMBA_CACHE_DIR": str(cache)}).returncode == 0
    folder = cache / runinfo.code_hash()
    (law,) = folder.glob("*law_at*.nbc")
    (expansion,) = folder.glob("*expansion_at*.nbc")
    law_bytes = law.read_bytes()
    law.write_bytes(expansion.read_bytes())
    expansion.write_bytes(law_bytes)
    again = run({"NUMBA_CACHE_DIR": str(cache)})
    assert again.returncode == 0 and again.stdout.split() == EXPECTED.split(), again.stderr
