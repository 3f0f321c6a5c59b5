"""Output folders and atomic files: one writer per folder, no half-written result.

- :func:`claim` makes a folder one command's own for the length of a run: it checks that the
  path is (or can become) a writable folder *before* any work, refuses a second writer with
  a lock file (``.statetime.lock``, holding the writer's pid; a lock whose process is gone is
  taken over), removes the run files that a previous run left, and releases the lock.
- :func:`write_atomic` writes a file under a temporary name in the same folder and renames it
  into place (``os.replace`` is atomic on POSIX): a reader sees the old file, no file, or the
  whole new one, never a prefix, whatever kills the writer.
- :func:`file_digest` is the SHA-256 that run.json records for its trajectory.csv;
  :func:`read_json_object` reads the project's JSON files with errors that name them.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path

from statetime.errors import RunDataError, UsageError

LOCK = ".statetime.lock"
RUN_FILES = ("run.json", "trajectory.csv")
PARTIAL = ".partial"  # suffix of a file being written


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def prepare_folder(directory: Path) -> Path:
    """Create ``directory`` (and its parents) or raise UsageError saying why it cannot be an
    output folder: a file is in the way, or the file system refuses."""
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise UsageError(f"{directory}: exists and is not a folder; choose another output folder")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise UsageError(f"{directory}: a file is in the way of this output folder") from None
    except OSError as exc:
        raise UsageError(f"{directory}: cannot create the output folder ({exc.strerror})") from None
    if not os.access(directory, os.W_OK | os.X_OK):
        raise UsageError(f"{directory}: the output folder is not writable")
    return directory


def _take_lock(directory: Path) -> Path:
    lock = directory / LOCK
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and _pid_alive(pid):  # this process too: one writer per folder
                raise UsageError(f"{directory}: another statetime process (pid {pid}) is writing here; wait for it, "
                                 f"or remove {lock} if it is gone") from None  # fmt: skip
            lock.unlink(missing_ok=True)  # left by a process that no longer runs
            continue
        except OSError as exc:
            raise UsageError(f"{directory}: cannot write to the output folder ({exc.strerror})") from None
        with os.fdopen(fd, "w") as handle:
            handle.write(f"{os.getpid()}\n")
        return lock
    raise UsageError(f"{directory}: cannot take the lock {lock}")


@contextlib.contextmanager
def claim(directory: str | Path, *, stale: Callable[[Path], list[Path]] | None = None) -> Iterator[Path]:
    """Own ``directory`` for one run (see the module docstring).

    ``stale(directory)`` lists the files a previous run left that must go before this one
    starts (default: run.json and trajectory.csv of the folder itself).
    """
    directory = prepare_folder(Path(directory))
    lock = _take_lock(directory)
    try:
        for path in stale(directory) if stale else [directory / name for name in RUN_FILES]:
            path.unlink(missing_ok=True)
        for partial in directory.glob(f".*{PARTIAL}"):
            partial.unlink(missing_ok=True)
        yield directory
    finally:
        lock.unlink(missing_ok=True)


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write(temporary_path)``, then rename the temporary file to ``path``; on any
    failure (including KeyboardInterrupt) the temporary file is removed and ``path`` is
    untouched."""
    path = Path(path)
    partial = path.with_name(f".{path.name}{PARTIAL}")
    try:
        write(partial)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)


def write_text_atomic(path: Path, text: str) -> None:
    write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_json_object(path: Path) -> dict:
    """A JSON file of this project's (run.json, scenario.json, suite.json) as a dict;
    RunDataError naming the file for anything else (missing, not UTF-8, not JSON, not an
    object)."""
    try:
        content = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunDataError(f"{path}: missing") from None
    except OSError as exc:
        raise RunDataError(f"{path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise RunDataError(f"{path}: not UTF-8 text (byte {exc.start}): damaged") from None
    except json.JSONDecodeError as exc:
        raise RunDataError(f"{path}: not valid JSON ({exc}): damaged") from None
    if not isinstance(content, dict):
        raise RunDataError(f"{path}: must hold a JSON object, got {type(content).__name__}: damaged")
    return content
