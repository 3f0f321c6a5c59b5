"""Independent runs in local worker processes: a worker's death costs only its own run, and a stop
takes at most :data:`STOP_GRACE` seconds.

Each worker is a forked process with a pipe of its own: the parent hands it one task at a time
and waits on every busy worker's pipe and process at once. A worker that dies (kill -9, the OOM
killer) is seen by its process sentinel: its task is reported lost (:class:`WorkerLost`) and a new
worker takes the queue on. There is no shared queue, so no lock a dying worker can take with it
(``concurrent.futures.ProcessPoolExecutor`` breaks as a whole when one worker dies, and can hang
on its queue's lock). When the parent is stopped (SIGTERM, Ctrl-C) or fails, the workers get
SIGTERM, unwind as an interrupt (their atomic writes remove their temporary files) and exit; one
still alive after STOP_GRACE seconds is killed.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import wait

STOP_GRACE = 1.5  # s between SIGTERM and SIGKILL of the workers of a stopped parent


@dataclass(frozen=True)
class WorkerLost:
    """The outcome of a task whose worker process died before it answered."""

    exitcode: int | None

    @property
    def reason(self) -> str:
        code = self.exitcode
        how = "" if code is None else f"killed by signal {-code}: " if code < 0 else f"exit code {code}: "
        return f"its worker process died ({how}killed, or out of memory) before the run ended"


@dataclass(frozen=True)
class _Failure:
    """An exception a task raised, carried back to the parent to be raised there."""

    error: BaseException


def _serve(connection, function: Callable) -> None:
    """A worker's life: answer tasks until told to stop; an interrupt ends it quietly."""
    from statetime.running.parallel import die_with_parent

    die_with_parent()
    try:
        while True:
            message = connection.recv()
            if message is None:
                break
            index, task = message
            try:
                answer = function(task)
            except Exception as exc:  # noqa: BLE001 (the parent raises it)
                answer = _Failure(exc)
            connection.send((index, answer))
    except (KeyboardInterrupt, EOFError, BrokenPipeError):  # stopped (SIGTERM, Ctrl-C) or orphaned
        os._exit(143)
    os._exit(0)


class _Worker:
    def __init__(self, context, function: Callable) -> None:
        parent, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child, function), daemon=True)
        self.process.start()
        child.close()
        self.connection = parent
        self.task: tuple[int, object] | None = None

    def give(self, index: int, task) -> None:
        self.task = (index, task)
        self.connection.send(self.task)


def imap_unordered(function: Callable, tasks: Iterable, jobs: int) -> Iterator[tuple[int, object]]:
    """``(index, function(task))`` for every task, in the order they finish, computed by ``jobs``
    worker processes; the result is a :class:`WorkerLost` where the worker died, and an exception
    a task raised is raised here. Closing the iterator (or an exception here) stops the workers."""
    queue = list(enumerate(tasks))
    queue.reverse()
    context = multiprocessing.get_context("fork")  # the parent's loaded modules and warmed kernels come along
    workers: list[_Worker] = []
    try:
        while queue or any(w.task for w in workers):
            while queue and len([w for w in workers if w.task]) < jobs:
                idle = next((w for w in workers if w.task is None), None)
                if idle is None:
                    idle = _Worker(context, function)
                    workers.append(idle)
                idle.give(*queue.pop())
            busy = [w for w in workers if w.task]
            ready = wait([w.connection for w in busy] + [w.process.sentinel for w in busy])
            for worker in busy:
                if worker.connection in ready or worker.connection.poll():
                    try:
                        index, answer = worker.connection.recv()
                    except (EOFError, OSError):  # it died while answering
                        yield _lose(worker, workers)
                        continue
                    worker.task = None
                    if isinstance(answer, _Failure):
                        raise answer.error
                    yield index, answer
                elif worker.process.sentinel in ready:
                    yield _lose(worker, workers)
    finally:
        stop(workers)


def _lose(worker: _Worker, workers: list[_Worker]) -> tuple[int, WorkerLost]:
    """The dead worker's task, lost; the worker is dropped (a new one takes the queue on)."""
    worker.process.join(timeout=STOP_GRACE)
    index = worker.task[0]
    worker.task = None
    workers.remove(worker)
    worker.connection.close()
    return index, WorkerLost(worker.process.exitcode)


def stop(workers: list[_Worker]) -> None:
    """End every worker: a polite stop to the idle ones, SIGTERM to the busy ones, SIGKILL to any
    still alive after STOP_GRACE seconds."""
    for worker in workers:
        try:
            if worker.task is None:
                worker.connection.send(None)
            else:
                worker.process.terminate()
        except (OSError, ValueError):
            pass
    deadline = time.monotonic() + STOP_GRACE
    for worker in workers:
        worker.process.join(timeout=max(0.0, deadline - time.monotonic()))
        if worker.process.is_alive():
            os.kill(worker.process.pid, signal.SIGKILL)
            worker.process.join(timeout=STOP_GRACE)
        worker.connection.close()
