"""Output folders and atomic files: one writer per folder, no half-written result.

- :func:`claim` makes a folder one command's own for the length of a run: it checks that the
  path is (or can become) a writable folder *before* any work, refuses a second writer with
  a lock file (``.statetime.lock``: an advisory ``flock`` that the kernel releases when its
  process dies, holding the writer's host and pid), removes the run files that a previous run
  left, and releases the lock. A lock that names another host is never taken over (on a shared
  file system its process may be alive there): the message says how to clear one that is not.
- :func:`write_atomic` writes a file under a temporary name in the same folder and renames it
  into place (``os.replace`` is atomic on POSIX): a reader sees the old file, no file, or the
  whole new one, never a prefix, whatever kills the writer.
- :func:`file_digest` is the SHA-256 that run.json records for its trajectory.csv;
  :func:`read_json_object` reads the project's JSON files with errors that name them.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import select
import signal
import socket
import stat
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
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
    try:
        exists = directory.exists()
    except OSError as exc:  # a name too long, a loop of links: the path cannot be a folder
        raise UsageError(f"{directory}: cannot be an output folder ({exc.strerror})") from None
    if exists and not directory.is_dir():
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


def _lock_owner(fd: int) -> dict:
    """The host and pid written into an open lock file ({} when empty or unreadable; an old
    lock holding only a pid is this host's)."""
    try:
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
    except OSError:
        return {}
    if not text:
        return {}
    if text.isdigit():
        owner = {"host": socket.gethostname(), "pid": int(text)}
    else:
        try:
            owner = json.loads(text)
        except ValueError:
            return {}
    if not isinstance(owner, dict):
        return {}
    pid = owner.get("pid")
    if not (isinstance(pid, int) and not isinstance(pid, bool) and pid > 0):  # "0" or "-1" names no process
        owner.pop("pid", None)
    return owner


def _take_lock(directory: Path) -> tuple[Path, int]:
    """Lock ``directory`` for this process: (the lock's path, its open descriptor, holding the
    flock until :func:`_release`). Raises UsageError while another writer holds it."""
    lock = directory / LOCK
    host = socket.gethostname()
    # a dead owner's janitor holds the flock while it sweeps (JANITOR_SWEEPS): a run started at once
    # after a kill waits for it instead of calling the folder busy
    cleanup_deadline = time.monotonic() + JANITOR_WAIT + sum(JANITOR_SWEEPS) + 1.0
    for _ in range(1000):  # a rival that removes its lock between our open and our flock: try again
        try:
            fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
        except IsADirectoryError:
            raise UsageError(f"{directory}: {lock} is a folder, not a lock file; remove it") from None
        except OSError as exc:
            raise UsageError(f"{directory}: cannot write to the output folder ({exc.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = _lock_owner(fd)
            os.close(fd)
            dead = owner.get("host") == host and owner.get("pid") is not None and not _pid_alive(int(owner["pid"]))
            if dead and time.monotonic() < cleanup_deadline:
                time.sleep(0.02)
                continue
            raise UsageError(_busy(directory, lock, owner, host)) from None
        except OSError:
            pass  # a file system without flock (some network mounts): the host and pid below still decide
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the file we locked was removed by its owner in between: lock the new one
            os.close(fd)
            continue
        owner = _lock_owner(fd)
        theirs = owner.get("host") not in (None, host)
        alive = (
            owner.get("host") == host and owner.get("pid") not in (None, os.getpid()) and _pid_alive(int(owner["pid"]))
        )
        if theirs or alive:
            os.close(fd)
            raise UsageError(_busy(directory, lock, owner, host))
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps({"host": host, "pid": os.getpid()}) + "\n").encode(), 0)
        return lock, fd
    raise UsageError(f"{directory}: cannot take the lock {lock}")


def _busy(directory: Path, lock: Path, owner: dict, host: str) -> str:
    """What to tell a second writer."""
    pid, where = owner.get("pid", "?"), owner.get("host") or host
    text = f"{directory}: another statetime process (pid {pid}" + ("" if where == host else f" on host {where}")
    text += ") is writing here; wait for it"
    if where != host:
        return text + f" (a lock of another host is never taken over: remove {lock} if that run is gone)"
    return text + f", or remove {lock} if it is gone"


def held(directory: Path) -> dict | None:
    """The owner ({"host", "pid"}) of ``directory``'s lock while a live process holds it, else None."""
    lock = Path(directory) / LOCK
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return _lock_owner(fd) or {"pid": "?"}
        except OSError:
            return None
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def _refuse_inside_a_claimed_folder(directory: Path) -> None:
    """A run into a folder of a running suite (a parent holds a live lock) would race it."""
    for parent in directory.resolve().parents:
        owner = held(parent)
        if owner is not None:
            raise UsageError(f"{directory}: inside {parent}, which statetime pid {owner.get('pid')} is writing; "
                             "wait for it or choose another output folder")  # fmt: skip


def _release(lock: Path, fd: int) -> None:
    """Remove the lock file, then let go of its flock (in this order: a rival that opened the
    old file sees that it is gone and locks a new one)."""
    with contextlib.suppress(OSError):
        if os.fstat(fd).st_ino == os.stat(lock).st_ino:
            lock.unlink()
    os.close(fd)


@contextlib.contextmanager
def claim(directory: str | Path, *, stale: Callable[[Path], list[Path]] | None = None) -> Iterator[Path]:
    """Own ``directory`` for one run (see the module docstring).

    ``stale(directory)`` lists the files a previous run left that must go before this one
    starts (default: run.json and trajectory.csv of the folder itself).
    """
    directory = prepare_folder(Path(directory))
    _refuse_inside_a_claimed_folder(directory)
    lock, fd = _take_lock(directory)
    janitor = _start_janitor(directory, lock)
    CLAIMS[directory] = (lock, fd, janitor)
    try:
        for path in stale(directory) if stale else [directory / name for name in RUN_FILES]:
            path.unlink(missing_ok=True)
        remove_partials(directory)
        yield directory
    finally:
        CLAIMS.pop(directory, None)
        remove_partials(directory)  # a worker killed while writing leaves its temporary file behind
        _release(lock, fd)
        _stop_janitor(janitor)


CLAIMS: dict[
    Path, tuple[Path, int, Janitor | None]
] = {}  # the folders this process owns now: lock, descriptor, janitor


def remove_partials(directory: Path) -> None:
    """Remove the temporary files of atomic writes (``.NAME.partial``) under ``directory``."""
    with contextlib.suppress(OSError):
        for partial in Path(directory).rglob(f".*{PARTIAL}"):
            with contextlib.suppress(OSError):
                partial.unlink()


def abandon() -> None:
    """Release every folder this process owns, at once (the process is about to end without
    unwinding: an MPI job aborting on a lost rank): their temporary files and locks go, and their
    janitors, told to exit, are gone when this returns."""
    for directory, (lock, fd, janitor) in list(CLAIMS.items()):
        remove_partials(directory)
        with contextlib.suppress(OSError):
            _release(lock, fd)
        _stop_janitor(janitor)
        CLAIMS.pop(directory, None)


# The janitor: a process of its own session (a launcher that kills the job's processes does not
# reach it) that holds the read end of a pipe whose write end only the owner holds. When the owner
# releases its folder it writes a byte and the janitor exits; when the owner dies in any way
# (SIGKILL included) the pipe reads end-of-file and the janitor removes what the owner left: its
# temporary files and its lock, if the lock still names the dead owner and no one holds it.
# The janitor also holds the write end of a second pipe, its lifeline, so that an owner that
# releases can wait until its janitor is gone: an owner that exits with its janitor still alive
# opens a race in MPICH's hydra proxy (it can reap rank 0 before it sees rank 0's PMI socket close,
# and then never ends the other ranks: a job left running after losing rank 0).
_JANITOR_FDS: set[int] = set()
JANITOR_SWEEPS = (0.0, 0.2, 0.5)  # s between the janitor's sweeps of temporary files
JANITOR_WAIT = 2.0  # s the janitor waits for a dead owner's flock to go
JANITOR_EXIT = 2.0  # s an owner waits for a released janitor to be gone


@dataclass(frozen=True)
class Janitor:
    """The owner's ends of its janitor's pipes: ``release`` (write a byte: exit; close: clean up)
    and ``lifeline`` (reads end-of-file once the janitor has exited)."""

    release: int
    lifeline: int


def _close_janitor_pipes_in_child() -> None:
    for fd in list(_JANITOR_FDS):  # a forked worker must not keep the owner's ends of the pipes open
        with contextlib.suppress(OSError):
            os.close(fd)
    _JANITOR_FDS.clear()


os.register_at_fork(after_in_child=_close_janitor_pipes_in_child)


def _start_janitor(directory: Path, lock: Path) -> Janitor | None:
    """Fork the janitor of ``directory``; returns the owner's ends of its pipes (None if it cannot)."""
    owner = os.getpid()
    try:
        read, write = os.pipe()
    except OSError:
        return None
    try:
        lifeline, alive = os.pipe()
    except OSError:
        os.close(read)
        os.close(write)
        return None
    _JANITOR_FDS.update((write, lifeline))
    try:
        pid = os.fork()
    except OSError:
        _JANITOR_FDS.difference_update((write, lifeline))
        for fd in (read, write, lifeline, alive):
            os.close(fd)
        return None
    if pid == 0:  # the child: its own session, then a grandchild that nobody waits for
        try:
            # nothing of the owner's but the two pipes: an inherited lock descriptor would hold its flock
            keep = sorted((read, alive))
            os.closerange(3, keep[0])
            os.closerange(keep[0] + 1, keep[1])
            os.closerange(keep[1] + 1, os.sysconf("SC_OPEN_MAX") if hasattr(os, "sysconf") else 4096)
            os.setsid()
            if os.fork() == 0:
                _janitor(read, directory, lock, owner)
        finally:
            os._exit(0)
    os.close(read)
    os.close(alive)
    os.waitpid(pid, 0)
    return Janitor(release=write, lifeline=lifeline)


def _janitor(read: int, directory: Path, lock: Path, owner: int) -> None:
    """Wait for the owner; if it died without releasing, clean up after it. Never returns (its
    lifeline closes with the process)."""
    with contextlib.suppress(BaseException):
        for fd in range(3):  # no terminal of the owner's: nothing to print, nothing to block on
            with contextlib.suppress(OSError):
                os.dup2(os.open(os.devnull, os.O_RDWR), fd)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        if os.read(read, 1) == b"":  # end of file: the owner is gone without releasing
            fd = os.open(lock, os.O_RDWR)
            # a dying process closes its descriptors one by one: the pipe's may go before the lock's,
            # whose flock is then still the dead owner's for a moment
            deadline = time.monotonic() + JANITOR_WAIT
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise  # held on: someone else's now
                    time.sleep(0.02)
            if _lock_owner(fd).get("pid") == owner:
                # the owner's workers (an MPI job's other ranks) may outlive it by a moment and
                # leave a temporary file as they die: holding the lock, sweep until they are gone
                for pause in JANITOR_SWEEPS:
                    time.sleep(pause)
                    remove_partials(directory)
                lock.unlink()
            os.close(fd)
    os._exit(0)


def _stop_janitor(janitor: Janitor | None) -> None:
    """Tell the janitor to exit and wait (at most JANITOR_EXIT) until it has: the owner may be
    about to end, and nothing of its process tree may outlive it."""
    if janitor is None:
        return
    with contextlib.suppress(OSError):
        os.write(janitor.release, b"x")
    deadline = time.monotonic() + JANITOR_EXIT
    with contextlib.suppress(OSError):
        while (left := deadline - time.monotonic()) > 0:
            ready, _, _ = select.select([janitor.lifeline], [], [], left)
            if ready and os.read(janitor.lifeline, 1) == b"":
                break
    for fd in (janitor.release, janitor.lifeline):
        with contextlib.suppress(OSError):
            os.close(fd)
        _JANITOR_FDS.discard(fd)


def refuse_to_replace(path: Path, what: str = "") -> None:
    """UsageError unless ``path`` is absent or a regular file that an output may replace: a device
    (``/dev/null``), a FIFO, a socket, a folder or a symbolic link is never replaced by one.
    ``what`` names the option or key that chose the path."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise UsageError(f"{what + ': ' if what else ''}{path}: cannot be an output file ({exc.strerror})") from None
    if not stat.S_ISREG(mode):
        kind = "a folder" if stat.S_ISDIR(mode) else "a symbolic link" if stat.S_ISLNK(mode) else "not a regular file"
        raise UsageError(f"{what + ': ' if what else ''}{path}: is {kind}; an output never replaces it, "
                         "choose another file")  # fmt: skip


def check_output_file(path: Path, what: str, *, beside: Path | None = None, suffix: str = "") -> Path:
    """Refuse, before any work, an output file (``what`` names its option) that cannot be written:
    its folder missing or not writable, the path a device, FIFO, folder or link
    (:func:`refuse_to_replace`), or inside the command's own output folder ``beside``, whose files
    are the command's (a file directly in it is allowed when its name ends with ``suffix``, which
    the command never writes). Returns the path."""
    path = Path(path)
    refuse_to_replace(path, what)
    folder = path.parent
    if not folder.is_dir():
        raise UsageError(f"{what}: {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{what}: {path}: the folder {folder} is not writable")
    if beside is not None:
        inside, own = path.resolve(), Path(beside).resolve()
        if own in inside.parents and not (inside.parent == own and suffix and inside.name.endswith(suffix)):
            raise UsageError(f"{what}: {path}: is inside the output folder {beside}, whose files are the "
                             f"command's own; choose a file outside it" + (f" or NAME{suffix} at its top" if suffix
                                                                             else ""))  # fmt: skip
    return path


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write(temporary_path)``, then rename the temporary file to ``path``; on any
    failure (including KeyboardInterrupt) the temporary file is removed and ``path`` is
    untouched. A ``path`` that is not a regular file is refused (:func:`refuse_to_replace`),
    and a failure to write (a full disk) is an OSError that names ``path``."""
    path = Path(path)
    refuse_to_replace(path)
    partial = path.with_name(f".{path.name}{PARTIAL}")
    try:
        write(partial)
        os.replace(partial, path)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write it ({exc.strerror or exc})", str(path)) from None
    finally:
        partial.unlink(missing_ok=True)


def write_text_atomic(path: Path, text: str) -> None:
    write_atomic(path, lambda p: p.write_text(text, encoding="utf-8"))


def write_csv_atomic(path: Path, frame) -> None:
    """A pandas DataFrame as CSV (no index), written atomically."""
    write_atomic(path, lambda p: frame.to_csv(p, index=False))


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
