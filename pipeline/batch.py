"""Batch runs: one log per task on local worker processes, or chunks of logs per task on a Dask cluster.

Locally each task runs on one of ``jobs`` long-lived worker processes, with a time limit and a
memory limit (the address space a worker may map beyond what it starts with, ``RLIMIT_AS``):
this is the one isolation of an untrusted log. A crash or hang in one log kills only its
worker, is recorded, and a fresh worker goes on; a log that needs more memory than the limit
fails alone ("exceeded the memory limit of N GiB: ..."), and its worker is replaced.
Finished work is kept in the results store (``store``: one part per log, written atomically),
so a rerun skips what is done and an interrupted run loses at most the logs in flight. A worker
also draws the report's per-maneuver figures of the logs it identifies (``figures``), kept beside
their parts, so that the report is not drawn figure by figure in the parent.
Progress reaches the caller through a callback (``OnProgress``); the CLI draws it.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import resource
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from multiprocessing.connection import wait as mp_wait
from pathlib import Path
from typing import Any

from indicial.model import Aircraft

from .extract import file_sha256
from .identify import identify_log
from .settings import Settings, SettingsLogError
from .store import BatchResult, PartBytes, Store, TaskOutcome, part_bytes, results_parquet, sweep_stale_temps

DEFAULT_TIMEOUT_S = 600.0
#: What each local worker may map beyond the address space it starts with (``RLIMIT_AS``) [GiB]. The start (the
#: interpreter and the libraries inherited from the parent, some 0.6 GiB here, more where thread pools reserve
#: a stack per core) is not counted; what is, is all that reading and fitting map, reservations included (a
#: thread pool started in the worker, an array allocated and never written), so it stands well above a log's needs.
DEFAULT_MEMORY_LIMIT_GIB = 8.0
#: How a failure under the memory limit begins (``_failed``); the worker that gave one is replaced.
OVER_MEMORY = "exceeded the memory limit of"
#: A local worker is replaced by a fresh fork after this many logs, to bound what a library leaks.
RECYCLE_AFTER = 200


class SchedulerError(RuntimeError):
    """``--scheduler`` cannot be used: Dask is not installed, or no scheduler answers at the address."""


def _drawn(outcome: TaskOutcome, settings: Settings, figures: int, table: bytes | None = None) -> TaskOutcome:
    """``outcome`` with the report's figures of its first ``figures`` maneuvers (``report_logs.log_figures``),
    drawn here, where the log was identified; ``table`` is its Parquet part where already encoded."""
    if not (figures and outcome.ok and outcome.rows):
        return outcome
    try:
        from .report_logs import log_figures

        table = table if table is not None else results_parquet(_frame(outcome.rows))
        return replace(outcome, figures=log_figures(table, outcome.traces, settings, figures))
    except Exception:  # noqa: BLE001 - a figure never fails its log: the report draws it, and says any error
        return outcome


def _frame(rows: Sequence[dict[str, Any]]) -> Any:
    import pandas as pd

    return pd.DataFrame(list(rows))


def _run_task(path: str, sha: str, aircraft: Aircraft, settings: Settings, digest: str,
              memory_limit_gib: float | None = None) -> TaskOutcome:
    """Identify one log; every failure becomes a one-line reason (``_failed``)."""
    try:
        res = identify_log(path, aircraft, settings)
    except Exception as exc:  # noqa: BLE001 - a bug in one log must not stop the batch
        return _failed(path, sha, exc, memory_limit_gib)
    name = Path(path).name
    return TaskOutcome(path=path, sha256=sha, ok=True, rows=tuple(res.rows(digest)),
                       maneuvers=tuple(m.to_dict(name) for m in res.maneuvers), rejected=res.rejected,
                       warnings=res.warnings, traces=tuple(m.trace() for m in res.maneuvers), partial=res.partial)


def _out_of_memory(err: BaseException | None) -> bool:
    """True for a MemoryError, also one that an adapter wrapped into its own error."""
    seen: set[int] = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, MemoryError):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def _failed(path: str, sha: str, exc: Exception, memory_limit_gib: float | None) -> TaskOutcome:
    """The outcome of a log whose identification raised ``exc``: its one-line reason."""
    from indicial.ingest.errors import IngestError

    if memory_limit_gib is not None and _out_of_memory(exc):  # under the worker's limit: a hostile or huge log
        detail = (exc.reason if isinstance(exc, IngestError) else str(exc)) or type(exc).__name__
        return TaskOutcome(path=path, sha256=sha, ok=False,
                           reason=f"{OVER_MEMORY} {memory_limit_gib:g} GiB: {detail}")
    if isinstance(exc, IngestError):
        return TaskOutcome(path=path, sha256=sha, ok=False, reason=exc.reason)
    if isinstance(exc, SettingsLogError):
        return TaskOutcome(path=path, sha256=sha, ok=False, reason=str(exc), usage_error=True)
    tb = traceback.extract_tb(exc.__traceback__)[-1]
    return TaskOutcome(path=path, sha256=sha, ok=False,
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


def _worker(conn: Any, parent: int, inherited: Sequence[Any], memory_limit_gib: float) -> None:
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
            args: tuple | None = conn.recv()  # (path, sha, aircraft, settings, digest, figures): run_batch's
            if args is None:
                return
            path, sha, aircraft, settings, digest, figures = args
            outcome = _run_task(path, sha, aircraft, settings, digest, memory_limit_gib)
            try:
                encoded = part_bytes(outcome)
            except Exception:  # noqa: BLE001 - the parent encodes it again and says what is wrong
                encoded = None
            outcome = _drawn(outcome, settings, figures, encoded[0] if encoded is not None else None)
            conn.send((outcome, encoded, outcome.reason.startswith(OVER_MEMORY)))
    except (EOFError, OSError):  # the parent's end closed
        return
    except KeyboardInterrupt:  # Ctrl-C reaches the whole group: the parent says what is kept
        sys.exit(130)
    finally:
        conn.close()


OnDone = Callable[[TaskOutcome, PartBytes], None]
#: Told of each log as it finishes (done earlier, failed or identified), with the number of logs the run
#: counts so far (distinct contents: a duplicate found lowers it).
OnProgress = Callable[[TaskOutcome, int], None]


@dataclass(slots=True)
class _Slot:
    """One local worker as the parent sees it: the task it runs (``None`` when idle) and since when."""

    proc: Any
    conn: Any
    served: int = 0
    task: tuple | None = None
    t0: float = 0.0


def _start(ctx: Any, slots: list[_Slot], memory_limit_gib: float) -> _Slot:
    """Fork a fresh worker; it closes the other workers' pipes it inherits and caps its memory (``_worker``)."""
    mine, theirs = ctx.Pipe()
    proc = ctx.Process(target=_worker, args=(theirs, os.getpid(), [s.conn for s in slots] + [mine], memory_limit_gib),
                       daemon=True)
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


def _died(slot: _Slot, args: tuple) -> TaskOutcome:
    slot.proc.join(5)
    return TaskOutcome(path=args[0], sha256=args[1], ok=False, reason=f"worker died (exit code {slot.proc.exitcode})")


def _hand_out(ctx: Any, slots: list[_Slot], pending: list[tuple], jobs: int, memory_limit_gib: float) -> None:
    """Retire the idle workers that are worn out or dead (all idle ones once nothing is pending), fork up
    to ``jobs`` workers, and send each idle worker the next pending task."""
    for slot in [s for s in slots if s.task is None]:
        if slot.served >= RECYCLE_AFTER or not slot.proc.is_alive() or not pending:
            _retire(slots, slot, kill=False)
    while pending and len(slots) < jobs:
        slots.append(_start(ctx, slots, memory_limit_gib))
    for slot in slots:
        if slot.task is None and pending:
            slot.task, slot.t0 = pending.pop(0), time.monotonic()
            try:
                slot.conn.send(slot.task)
            except OSError:  # died between the check and the send: _collect says so
                pass


def _collect(slot: _Slot, timeout_s: float) -> tuple[TaskOutcome | None, PartBytes, bool]:
    """What a busy worker's task came to: ``(outcome, encoded part, worker gone)``, or ``(None, None, False)``
    while it still runs within its time limit. A worker that died, ran past the limit or is spent (a log
    exceeded its memory limit) is gone."""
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
        timed_out = TaskOutcome(path=args[0], sha256=args[1], ok=False, reason=f"timed out after {timeout_s:.0f} s")
        return timed_out, None, True
    return None, None, False


def _wait(slots: list[_Slot], timeout_s: float) -> None:
    """Sleep until a busy worker sends a result or dies, or the next time limit (at most 1 s)."""
    busy = [s for s in slots if s.task is not None]
    if busy:
        left = min(s.t0 + timeout_s for s in busy) - time.monotonic()
        mp_wait([s.conn for s in busy] + [s.proc.sentinel for s in busy], timeout=max(0.0, min(left, 1.0)))


def _local(tasks: Sequence[tuple], jobs: int, timeout_s: float, memory_limit_gib: float, on_done: OnDone) -> None:
    """Run tasks on up to ``jobs`` long-lived child processes, each task with a time limit, each worker
    with a memory limit.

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
            _hand_out(ctx, slots, pending, jobs, memory_limit_gib)
            # Wait, then collect: a worker whose result is collected gets its next task at once (waiting after
            # the collection left it idle until another worker finished, and --jobs 2 ran about as --jobs 1).
            _wait(slots, timeout_s)
            for slot in [s for s in slots if s.task is not None]:
                outcome, encoded, gone = _collect(slot, timeout_s)
                if outcome is None:
                    continue
                slot.task = None
                slot.served += 1
                if gone:
                    _retire(slots, slot, kill=True)
                on_done(outcome, encoded)
    finally:
        for slot in list(slots):  # at the end, or on an error or Ctrl-C in the parent
            _retire(slots, slot, kill=slot.task is not None)


#: A Dask task's overhead is the scheduler's (it handles some 420 tasks a second, about 2.4 ms each,
#: against 0.1-1 s of identification per log); a chunk of logs per task keeps it a small share of the
#: wall time as a cluster grows, while ``CHUNKS_PER_THREAD`` chunks per worker thread keep the load
#: balanced and a lost worker costs at most one chunk (whose logs are then reported lost).
CHUNKS_PER_THREAD = 4
#: The most logs one Dask task carries: a chunk's outcomes reach the store only when it ends.
MAX_CHUNK = 16


def chunk_size(n_tasks: int, n_threads: int) -> int:
    """Logs per Dask task for ``n_tasks`` logs on ``n_threads`` worker threads: enough chunks for
    ``CHUNKS_PER_THREAD`` per thread, at most ``MAX_CHUNK`` logs each, at least one."""
    if n_tasks <= 0:
        return 1
    return max(1, min(MAX_CHUNK, n_tasks // max(1, CHUNKS_PER_THREAD * n_threads)))


def _run_chunk(chunk: Sequence[tuple]) -> list[TaskOutcome]:
    """Identify the logs of one Dask task, each as ``_run_task`` would alone, and draw their report figures."""
    return [_drawn(_run_task(path, sha, aircraft, settings, digest), settings, figures)
            for path, sha, aircraft, settings, digest, figures in chunk]


def _dask(tasks: Sequence[tuple], address: str, on_done: OnDone) -> None:
    """Run tasks on an existing Dask cluster, several logs per Dask task (``chunk_size``)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise SchedulerError("--scheduler needs the dask extra: pip install 'indicial[dask]'") from None
    try:
        client = Client(address, timeout="20s")
    except (ValueError, TypeError, OSError, TimeoutError) as exc:  # a malformed address, nobody listening there
        raise SchedulerError(f"cannot reach the scheduler at {address}: {' '.join(str(exc).split())}; "
                             "give the address of a running Dask scheduler, e.g. tcp://127.0.0.1:8786") from None
    with client:
        size = chunk_size(len(tasks), sum(client.nthreads().values()))
        chunks = [list(tasks[i:i + size]) for i in range(0, len(tasks), size)]
        futures = {client.submit(_run_chunk, chunk, pure=False): chunk for chunk in chunks}
        for fut in as_completed(futures):
            chunk = futures[fut]
            try:
                outcomes = fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker lost mid-task: every log of its chunk
                outcomes = [TaskOutcome(path=args[0], sha256=args[1], ok=False,
                                        reason=f"worker lost: {type(exc).__name__}: {exc}") for args in chunk]
            for outcome in outcomes:
                on_done(outcome, None)


def run_batch(paths: Sequence[Path], aircraft: Aircraft, out_dir: Path, *, settings: Settings | None = None,
              jobs: int = 1, scheduler: str | None = None, timeout_s: float = DEFAULT_TIMEOUT_S,
              memory_limit_gib: float = DEFAULT_MEMORY_LIMIT_GIB, progress: OnProgress | None = None,
              figures: int = 0) -> BatchResult:
    """Identify every log, keeping one part per finished log under ``out_dir/parts`` (``store.Store``).

    A part is keyed by the log's content hash and the digest of the whole settings tree
    with the aircraft and tool version: any change of an option recomputes. ``progress`` is
    called once per log as it finishes (``OnProgress``). Each local worker may map
    ``memory_limit_gib`` [GiB] beyond what it starts with and spend ``timeout_s`` [s] on a log
    (the limits are the run's, not the settings': they change no result that is kept, so they
    are not in the digest; on a Dask cluster its own workers' limits hold). With ``figures`` the workers also
    draw the report's per-maneuver figures (``report_logs.log_figures``) of the first ``figures`` logs (in the
    order given, duplicates not counted), at most ``figures`` each, kept beside each part: the report's
    first ``figures`` maneuvers lie among them wherever every log has one.
    """
    if not (math.isfinite(memory_limit_gib) and memory_limit_gib > 0):
        raise ValueError(f"memory_limit_gib={memory_limit_gib!r} must be a positive number of GiB")
    settings = settings or Settings()
    digest = settings.digest(aircraft)
    parts = out_dir / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    store = Store(parts, digest)
    sweep_stale_temps(out_dir)  # a run SIGKILLed mid-write leaves its temporary files behind
    t0 = time.monotonic()
    outcomes: list[TaskOutcome] = []
    todo: list[tuple] = []
    total = len(paths)

    def done(o: TaskOutcome) -> None:
        outcomes.append(o)
        if progress is not None:
            progress(o, total)

    first_with: dict[str, str] = {}  # content hash -> first path with it
    duplicates: list[tuple[str, str]] = []
    for p in paths:
        try:
            sha = file_sha256(p)
        except OSError as exc:
            done(TaskOutcome(path=str(p), sha256="", ok=False, reason=f"cannot be read ({exc.strerror or exc})"))
            continue
        if sha in first_with:  # the same log under another name: counted once, under its first path
            duplicates.append((str(p), first_with[sha]))
            total -= 1
            continue
        first_with[sha] = str(p)
        earlier = store.earlier(str(p), sha)
        if earlier is not None:
            done(earlier)
            continue
        todo.append((str(p), sha, aircraft, settings, digest, figures if len(first_with) <= figures else 0))

    def on_done(o: TaskOutcome, encoded: PartBytes) -> None:
        store.record(o, encoded)
        done(o)

    if scheduler:
        _dask(todo, scheduler, on_done)
    else:
        _local(todo, max(1, jobs), timeout_s, memory_limit_gib, on_done)
    order = {str(p): i for i, p in enumerate(paths)}
    outcomes.sort(key=lambda o: order.get(o.path, 0))
    return BatchResult(outcomes=tuple(outcomes), settings_sha=digest, parts_dir=parts, elapsed_s=time.monotonic() - t0,
                       duplicates=tuple(duplicates))
