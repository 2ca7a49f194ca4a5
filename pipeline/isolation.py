"""The one isolation of an untrusted log: long-lived worker processes, each log with a time and a memory limit.

A worker is forked from the caller (one fork and one import of the format libraries serve many
logs), caps its address space (``RLIMIT_AS``) at ``memory_limit_gib`` beyond what it starts with,
and runs one log at a time; the caller kills a worker whose log runs past ``timeout_s``. A crash, a
hang or a log past the memory limit is one line for that log ("worker died (exit code N)", "timed
out after N s", "exceeded the memory limit of N GiB: ..."), its worker is replaced and the caller
goes on; any other failure of a log is its one-line reason too (``failed``). Two drivers:

- ``run_local``: many logs on up to ``jobs`` workers at once (the ensemble's batch, ``pipeline.batch``);
- ``Reader``: one log at a time, in the order asked, for a command that reads several logs and
  handles each as it comes (``identify``, ``inspect``, ``diagnose``, ``design --logs`` given more
  than one log).

What a worker runs is fixed when it is forked (the fork copies it: nothing of it is pickled, so a
test's stand-in reaches the worker); what it returns crosses the pipe pickled by multiprocessing.
Apart from the batch runner (``pipeline.batch``: the ensemble's tasks, Dask, the store) so that
every command reads logs through it without importing the batch.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import resource
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait as mp_wait
from multiprocessing.reduction import ForkingPickler
from pathlib import Path
from types import MappingProxyType, TracebackType
from typing import Any

from indicial.ingest.errors import IngestError

from .settings import SettingsLogError

DEFAULT_TIMEOUT_S = 600.0
#: What each local worker may map beyond the address space it starts with (``RLIMIT_AS``) [GiB]. The start (the
#: interpreter and the libraries inherited from the parent, some 0.6 GiB here, more where thread pools reserve
#: a stack per core) is not counted; what is, is all that reading and fitting map, reservations included (a
#: thread pool started in the worker, an array allocated and never written), so it stands well above a log's needs.
DEFAULT_MEMORY_LIMIT_GIB = 8.0
#: How a failure under the memory limit begins (``failed``); the worker that gave one is replaced.
OVER_MEMORY = "exceeded the memory limit of"
#: A local worker is replaced by a fresh fork after this many logs, to bound what a library leaks.
RECYCLE_AFTER = 200

#: What a worker runs for each task: ``run(*task, memory_limit_gib=...)`` -> (result, encoded part or None,
#: whether the worker is spent: a log exceeded its memory limit in it). A task's first two items are the
#: log's path and content hash (what a failure the caller sees, a death or a time-out, is written with).
Run = Callable[..., tuple[Any, Any, bool]]
OnDone = Callable[[Any, Any], None]


def _read_only(items: dict[Any, Any]) -> MappingProxyType[Any, Any]:
    return MappingProxyType(items)


# The library's frozen results keep their mappings read-only (MappingProxyType), which pickle does not take:
# across a worker's pipe they go as their dict and come back read-only. Registered with multiprocessing's
# own pickler only, so that no other pickling in the process changes.
ForkingPickler.register(MappingProxyType, lambda m: (_read_only, (dict(m),)))


@dataclass(frozen=True, slots=True)
class Failure:
    """A log that failed in its worker: its path and content hash as the task gave them, its one-line
    reason, and whether that is a usage error (a setting the log cannot honour). The batch stores it as a
    failed ``store.TaskOutcome``; this module knows nothing of the store."""

    path: str
    sha256: str
    reason: str
    usage_error: bool = False


def _out_of_memory(err: BaseException | None) -> bool:
    """True for a MemoryError, also one that an adapter wrapped into its own error."""
    seen: set[int] = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, MemoryError):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def failed(path: str, sha: str, exc: Exception, memory_limit_gib: float | None) -> Failure:
    """The failure of a log whose work raised ``exc``: its one-line reason."""
    if memory_limit_gib is not None and _out_of_memory(exc):  # under the worker's limit: a hostile or huge log
        detail = (exc.reason if isinstance(exc, IngestError) else str(exc)) or type(exc).__name__
        return Failure(path=path, sha256=sha, reason=f"{OVER_MEMORY} {memory_limit_gib:g} GiB: {detail}")
    if isinstance(exc, IngestError):
        return Failure(path=path, sha256=sha, reason=exc.reason)
    if isinstance(exc, SettingsLogError):
        return Failure(path=path, sha256=sha, reason=str(exc), usage_error=True)
    tb = traceback.extract_tb(exc.__traceback__)[-1]
    return Failure(path=path, sha256=sha,
                   reason=f"internal error {type(exc).__name__}: {exc} ({Path(tb.filename).name}:{tb.lineno})")


def _address_space() -> int:
    """This process's mapped address space [bytes] (0 where /proc does not say: the limit is then absolute)."""
    try:
        return int(Path("/proc/self/statm").read_text().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def _limit_memory(memory_limit_gib: float) -> None:
    """Cap this process's address space (soft and hard) at ``memory_limit_gib`` beyond what it maps now, never
    above a hard limit already set."""
    cap = _address_space() + int(memory_limit_gib * 2**30)
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))


def _worker(conn: Any, parent: int, inherited: Sequence[Any], memory_limit_gib: float, run: Run) -> None:
    """A long-lived worker: run the tasks the parent sends, one at a time, until it sends ``None``.

    One fork and one import of the format libraries then serve many logs. The parent kills a
    worker that crashes or hangs and forks a fresh one, so a bad log still costs only itself.
    It may map ``memory_limit_gib`` beyond what it starts with: an allocation past that raises
    MemoryError in the log that asked, and the worker says it is spent (replaced rather than trusted
    further).
    """
    for other in inherited:  # the other workers' pipes, copied by the fork: without them closed
        other.close()        # a worker would not see its parent's end close
    _limit_memory(memory_limit_gib)
    try:
        while True:
            while not conn.poll(1.0):
                if os.getppid() != parent:  # the parent was SIGKILLed: no one will read a result
                    return
            args: tuple | None = conn.recv()  # a task, as the caller made it
            if args is None:
                return
            conn.send(run(*args, memory_limit_gib=memory_limit_gib))
    except (EOFError, OSError):  # the parent's end closed
        return
    except KeyboardInterrupt:  # Ctrl-C reaches the whole group: the parent says what is kept
        sys.exit(130)
    finally:
        conn.close()


@dataclass(slots=True)
class _Slot:
    """One local worker as the parent sees it: the task it runs (``None`` when idle) and since when."""

    proc: Any
    conn: Any
    served: int = 0
    task: tuple | None = None
    t0: float = 0.0


def _start(ctx: Any, slots: list[_Slot], memory_limit_gib: float, run: Run) -> _Slot:
    """Fork a fresh worker; it closes the other workers' pipes it inherits and caps its memory (``_worker``)."""
    mine, theirs = ctx.Pipe()
    proc = ctx.Process(target=_worker, args=(theirs, os.getpid(), [s.conn for s in slots] + [mine], memory_limit_gib,
                                             run), daemon=True)
    proc.start()
    theirs.close()
    return _Slot(proc=proc, conn=mine)


def _retire(slots: list[_Slot], slot: _Slot, *, kill: bool) -> None:
    """End a worker (asked to stop, or killed) and take it out of ``slots``."""
    if kill:
        slot.proc.kill()
    else:
        try:
            slot.conn.send(None)
        except OSError:
            pass
    slot.proc.join(5)
    if slot.proc.is_alive():
        slot.proc.kill()
        slot.proc.join(5)
    slot.conn.close()
    slots.remove(slot)


def _died(slot: _Slot, args: tuple) -> Failure:
    slot.proc.join(5)
    return Failure(path=args[0], sha256=args[1], reason=f"worker died (exit code {slot.proc.exitcode})")


def _hand_out(ctx: Any, slots: list[_Slot], pending: list[tuple], jobs: int, memory_limit_gib: float,
              run: Run) -> None:
    """Retire the idle workers that are worn out or dead (all idle ones once nothing is pending), fork up
    to ``jobs`` workers, and send each idle worker the next pending task."""
    for slot in [s for s in slots if s.task is None]:
        if slot.served >= RECYCLE_AFTER or not slot.proc.is_alive() or not pending:
            _retire(slots, slot, kill=False)
    while pending and len(slots) < jobs:
        slots.append(_start(ctx, slots, memory_limit_gib, run))
    for slot in slots:
        if slot.task is None and pending:
            slot.task, slot.t0 = pending.pop(0), time.monotonic()
            try:
                slot.conn.send(slot.task)
            except OSError:  # died between the check and the send: _collect says so
                pass


def _collect(slot: _Slot, timeout_s: float) -> tuple[Any, Any, bool]:
    """What a busy worker's task came to: ``(result, encoded part, worker gone)``, or ``(None, None, False)``
    while it still runs within its time limit. A worker that died, ran past the limit or is spent (a log
    exceeded its memory limit) is gone; its result is then a ``Failure``."""
    args = slot.task
    if args is None:  # idle
        return None, None, False
    if slot.conn.poll():
        try:
            outcome, encoded, spent = slot.conn.recv()
            return outcome, encoded, spent
        except (EOFError, OSError):  # the pipe closed without a result: the worker died
            return _died(slot, args), None, True
    if not slot.proc.is_alive():
        return _died(slot, args), None, True
    if time.monotonic() - slot.t0 > timeout_s:
        slot.proc.kill()
        slot.proc.join(5)
        timed_out = Failure(path=args[0], sha256=args[1], reason=f"timed out after {timeout_s:.0f} s")
        return timed_out, None, True
    return None, None, False


def _wait(slots: list[_Slot], timeout_s: float) -> None:
    """Sleep until a busy worker sends a result or dies, or the next time limit (at most 1 s)."""
    busy = [s for s in slots if s.task is not None]
    if busy:
        left = min(s.t0 + timeout_s for s in busy) - time.monotonic()
        mp_wait([s.conn for s in busy] + [s.proc.sentinel for s in busy], timeout=max(0.0, min(left, 1.0)))


def _finish(slots: list[_Slot], slot: _Slot, gone: bool) -> None:
    """A worker's task is over: it is idle again, or retired where it is gone."""
    slot.task = None
    slot.served += 1
    if gone:
        _retire(slots, slot, kill=True)


def run_local(tasks: Sequence[tuple], jobs: int, timeout_s: float, memory_limit_gib: float, on_done: OnDone,
              run: Run) -> None:
    """Run tasks on up to ``jobs`` long-lived child processes, each task with a time limit, each worker
    with a memory limit; ``on_done(result, encoded)`` as each ends.

    A worker takes one task at a time over its pipe. One that dies (a segfault in a C
    extension, ``os._exit``), runs past ``timeout_s`` or whose log exceeded ``memory_limit_gib``
    fails only the task it had and is replaced by a fresh fork; one that has served
    ``RECYCLE_AFTER`` tasks is retired and replaced, so that memory a library leaks per log stays
    bounded.
    """
    ctx = mp.get_context("fork")
    pending = list(tasks)
    slots: list[_Slot] = []
    try:
        while pending or any(s.task is not None for s in slots):
            _hand_out(ctx, slots, pending, jobs, memory_limit_gib, run)
            # Wait, then collect: a worker whose result is collected gets its next task at once (waiting after
            # the collection left it idle until another worker finished, and --jobs 2 ran about as --jobs 1).
            _wait(slots, timeout_s)
            for slot in [s for s in slots if s.task is not None]:
                outcome, encoded, gone = _collect(slot, timeout_s)
                if outcome is None:
                    continue
                _finish(slots, slot, gone)
                on_done(outcome, encoded)
    finally:
        for slot in list(slots):  # at the end, or on an error or Ctrl-C in the parent
            _retire(slots, slot, kill=slot.task is not None)


@dataclass(frozen=True, slots=True)
class _Value:
    """What ``Reader``'s function returned for a log (a failure comes as a ``Failure``)."""

    value: Any


def _call(fn: Callable[..., Any], args: tuple, path: str, sha: str, given: Any, *,
          memory_limit_gib: float) -> tuple[Any, None, bool]:
    """``Reader``'s task in its worker: ``fn(given, *args)``, or the failure's outcome (``failed``)."""
    try:
        return _Value(fn(given, *args)), None, False
    except Exception as exc:  # noqa: BLE001 - a bug in one log is its failure, one line
        outcome = failed(path, sha, exc, memory_limit_gib)
        return outcome, None, outcome.reason.startswith(OVER_MEMORY)


class Reader:
    """``fn(path, *args)`` for one log at a time in a worker, each log with the time and memory limits.

    ``reader(path)`` returns what ``fn`` returned for it, or raises ``IngestError`` naming the log
    with its one-line reason where it failed (unreadable, a crash, a hang, the memory limit, an
    internal error: ``failed``), and ``SettingsLogError`` where a setting cannot be honoured for it.
    One worker serves the logs in turn and is replaced after a failure that cost it. With
    ``isolated=False`` (a command given one log) ``fn`` runs here, its exceptions as they are. Use it
    as a context manager: leaving it ends the worker.
    """

    def __init__(self, fn: Callable[..., Any], *args: Any, isolated: bool = True,
                 timeout_s: float = DEFAULT_TIMEOUT_S, memory_limit_gib: float = DEFAULT_MEMORY_LIMIT_GIB) -> None:
        self.fn, self.args, self.isolated = fn, args, isolated
        self.timeout_s, self.memory_limit_gib = timeout_s, memory_limit_gib
        self._slots: list[_Slot] = []
        self._run: Run = lambda *task, memory_limit_gib: _call(fn, args, *task, memory_limit_gib=memory_limit_gib)

    def __call__(self, path: str | Path) -> Any:
        if not self.isolated:
            return self.fn(path, *self.args)
        _hand_out(mp.get_context("fork"), self._slots, [(str(path), "", path)], 1, self.memory_limit_gib, self._run)
        slot = next(s for s in self._slots if s.task is not None)
        outcome, _, gone = _collect(slot, self.timeout_s)
        while outcome is None:
            _wait(self._slots, self.timeout_s)
            outcome, _, gone = _collect(slot, self.timeout_s)
        _finish(self._slots, slot, gone)
        if isinstance(outcome, _Value):
            return outcome.value
        if outcome.usage_error:
            raise SettingsLogError(outcome.reason)
        raise IngestError(str(path), outcome.reason)

    def close(self) -> None:
        for slot in list(self._slots):
            _retire(self._slots, slot, kill=slot.task is not None)

    def __enter__(self) -> Reader:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.close()
