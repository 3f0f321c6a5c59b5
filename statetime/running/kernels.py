"""Where the compiled kernels are kept: one folder per version of the code, never beside a module.

numba keeps a kernel beside its module by default and checks only that module's own time stamp:
a kernel made of another module's code (the one Gauss-point integrator of both formulations is
made of ``statetime.models.rigid_body.dynamics``) would load stale machine code after that module changed,
and report an old flight as converged. So every statetime kernel is cached through
:class:`VersionedCache`:

- in one folder of this code's hash (:func:`statetime.running.runinfo.code_hash`), the first that
  can be written of ``$NUMBA_CACHE_DIR/<hash>`` (when the user sets it), ``$XDG_CACHE_HOME`` or
  ``~/.cache`` ``/statetime/numba/<hash>``, and ``<temp dir>/statetime-numba-<uid>/<hash>``;
  where none can, caching is off for the process (said once) and every kernel compiled afresh;
- with the hash as the source stamp, so no entry of another version is ever served;
- a damaged entry (a truncated, emptied or garbled index or data file, or another kernel's data
  file in its place) is a cache miss: the kernel is compiled again and the entry rewritten.

Kernels of other packages keep numba's own caching.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

NUMBA_CACHE_VERSIONS = 4  # compiled-kernel folders kept (the newest versions of the code)
_STATE: dict = {"folder": None, "roots": (), "said": False}


def _usable(folder: Path) -> bool:
    """Whether ``folder`` is (or can become) a folder this process can write kernels into."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except (OSError, RuntimeError, ValueError):
        return False
    return True


def candidate_bases(environ) -> list[Path]:
    """The base folders to try, in order (each gets a ``<code hash>`` folder inside)."""
    bases = []
    if environ.get("NUMBA_CACHE_DIR"):
        bases.append(Path(environ["NUMBA_CACHE_DIR"]))
    with contextlib.suppress(RuntimeError, KeyError):  # no home
        bases.append(Path(environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "statetime" / "numba")
    bases.append(Path(tempfile.gettempdir()) / f"statetime-numba-{os.getuid()}")
    return bases


def choose_folder(environ, code_hash: str) -> Path | None:
    """The first usable ``<base>/<code hash>`` (an inherited ``NUMBA_CACHE_DIR`` that already names
    this hash is taken as it is); the oldest beyond NUMBA_CACHE_VERSIONS of its base are removed.
    None when no folder can be written."""
    for base in candidate_bases(environ):
        folder = base if base.name == code_hash else base / code_hash
        if not _usable(folder):
            continue
        with contextlib.suppress(OSError):
            os.utime(folder)  # the newest in use
            if folder.parent == base:
                older = sorted(
                    (p for p in base.iterdir() if p != folder and p.is_dir()), key=lambda p: p.stat().st_mtime
                )
                for stale in older[: max(len(older) - (NUMBA_CACHE_VERSIONS - 1), 0)]:
                    shutil.rmtree(stale, ignore_errors=True)
        return folder
    return None


def use_numba_cache_of_this_code(environ: dict | None = None) -> Path | None:
    """Choose the kernels' folder (:func:`choose_folder`) and route every statetime kernel through
    :class:`VersionedCache`; returns the folder (None: caching off, said once on stderr).

    With ``environ`` (a dict, as a test passes) only the folder is chosen and written into it as
    ``NUMBA_CACHE_DIR``; the process's own environment is used and numba set up otherwise."""
    from statetime.running.runinfo import code_hash, code_packages

    live = environ is None
    environ = os.environ if live else environ
    folder = choose_folder(environ, code_hash())
    if folder is not None:
        environ["NUMBA_CACHE_DIR"] = str(folder)  # the workers this process starts inherit it
    if live:
        roots = tuple(str(Path(p).resolve()) for paths in code_packages().values() for p in paths)
        _STATE.update(folder=folder, roots=roots)
        _install()
    return folder


def _ours(py_func) -> bool:
    try:
        path = str(Path(py_func.__code__.co_filename).resolve())
    except (AttributeError, OSError):
        return False
    return any(path.startswith(root + os.sep) for root in _STATE["roots"])


def _install() -> None:
    """Give numba's dispatcher our cache for statetime's kernels (once per process)."""
    from numba.core import dispatcher

    if getattr(dispatcher.Dispatcher.enable_caching, "_statetime", False):
        return
    numba_enable = dispatcher.Dispatcher.enable_caching

    def enable_caching(self):
        if not _ours(self.py_func):
            return numba_enable(self)
        if _STATE["folder"] is None:  # self._cache stays numba's NullCache: compiled every time
            if not _STATE["said"]:
                _STATE["said"] = True
                print("statetime: no folder can hold the compiled kernels (NUMBA_CACHE_DIR, ~/.cache and the "
                      "temporary folder are not writable): caching is off, every run compiles them",
                      file=sys.stderr, flush=True)  # fmt: skip
            return None
        self._cache = _versioned_cache_class()(self.py_func)
        return None

    enable_caching._statetime = True
    dispatcher.Dispatcher.enable_caching = enable_caching


def _versioned_cache_class():
    """:class:`VersionedCache`, built on first use (numba is imported only then)."""
    if "cache" in _STATE:
        return _STATE["cache"]
    from numba.core import caching, sigutils

    from statetime.running.runinfo import code_hash

    class VersionedLocator(caching._CacheLocator):
        """Every statetime kernel in the one folder of this code version, stamped with its hash."""

        def __init__(self, py_func, py_file):
            self._py_file = py_file

        def get_cache_path(self):
            return str(_STATE["folder"])

        def get_source_stamp(self):
            return code_hash()

        def get_disambiguator(self):
            # the module's path below its package root: two modules named alike stay apart
            path = Path(self._py_file).resolve()
            for root in _STATE["roots"]:
                with contextlib.suppress(ValueError):
                    return ".".join(path.relative_to(Path(root).parent).with_suffix("").parts)
            return path.stem

        @classmethod
        def from_function(cls, py_func, py_file):
            return cls(py_func, py_file)

    class GuardedFile(caching.IndexDataCacheFile):
        """An index or data file that cannot be read is no entry (a miss), never an error."""

        def _load_index(self):
            try:
                return super()._load_index()
            except Exception:  # truncated, emptied, garbled: rewritten by the next save
                return {}

        def _load_data(self, name):
            try:
                return super()._load_data(name)
            except OSError:
                raise
            except Exception as exc:  # IndexDataCacheFile.load reads an OSError as a missing entry
                raise OSError(f"damaged kernel cache entry {name}") from exc

    class Impl(caching.CompileResultCacheImpl):
        _locator_classes = [VersionedLocator]

        def __init__(self, py_func):
            saved = caching.config.CACHE_LOCATOR_CLASSES
            caching.config.CACHE_LOCATOR_CLASSES = None  # ours, whatever NUMBA_CACHE_LOCATOR_CLASSES says
            try:
                super().__init__(py_func)
            finally:
                caching.config.CACHE_LOCATOR_CLASSES = saved

    class VersionedCache(caching.FunctionCache):
        """numba's per-function cache in this code version's folder, read defensively."""

        _impl_class = Impl

        def __init__(self, py_func):
            super().__init__(py_func)
            self._cache_file = GuardedFile(self._cache_path, self._impl.filename_base, code_hash())

        def load_overload(self, sig, target_context):
            try:
                result = super().load_overload(sig, target_context)
            except Exception:  # an entry that cannot be rebuilt: compile afresh
                return None
            if result is None:
                return None
            # another kernel's data file under this one's name loads foreign machine code: refuse it
            fndesc, wanted = getattr(result, "fndesc", None), self._py_func
            args = tuple(sigutils.normalize_signature(sig)[0])
            if (
                fndesc is None
                or fndesc.qualname != wanted.__qualname__
                or fndesc.modname != wanted.__module__
                or tuple(result.signature.args) != args
            ):
                return None
            return result

    _STATE["cache"] = VersionedCache
    return VersionedCache
