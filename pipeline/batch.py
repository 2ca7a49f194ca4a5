"""Batch runs: one log per task on local worker processes, or chunks of logs per task on a Dask cluster.

Locally each task runs on one of ``jobs`` long-lived worker processes, with a time limit and a
memory limit (the address space a worker may map beyond what it starts with, ``RLIMIT_AS``):
``pipeline.isolation``, the one isolation of an untrusted log, which identify, inspect and
diagnose read several logs through too. A crash or hang in one log kills only its worker, is
recorded, and a fresh worker goes on; a log that needs more memory than the limit fails alone
("exceeded the memory limit of N GiB: ..."), and its worker is replaced.
Finished work is kept in the results store (``store``: one part per log, written atomically),
so a rerun skips what is done and an interrupted run loses at most the logs in flight. A worker
also draws the report's per-maneuver figures of the logs it identifies (``figures``), kept beside
their parts, so that the report is not drawn figure by figure in the parent.
Progress reaches the caller through a callback (``OnProgress``); the CLI draws it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from indicial.model import Aircraft

from .extract import file_sha256
from .identify import identify_log
from .isolation import DEFAULT_MEMORY_LIMIT_GIB, DEFAULT_TIMEOUT_S, OVER_MEMORY, Failure, failed, run_local
from .settings import Settings
from .store import BatchResult, PartBytes, Store, TaskOutcome, part_bytes, results_parquet, sweep_stale_temps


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
    """Identify one log; every failure becomes a one-line reason (``isolation.failed``)."""
    try:
        res = identify_log(path, aircraft, settings)
    except Exception as exc:  # noqa: BLE001 - a bug in one log must not stop the batch
        return _outcome(failed(path, sha, exc, memory_limit_gib))
    name = Path(path).name
    return TaskOutcome(path=path, sha256=sha, ok=True, rows=tuple(res.rows(digest)),
                       maneuvers=tuple(m.to_dict(name) for m in res.maneuvers), rejected=res.rejected,
                       warnings=res.warnings, traces=tuple(m.trace() for m in res.maneuvers), partial=res.partial)


def _outcome(f: TaskOutcome | Failure) -> TaskOutcome:
    """A log's outcome as the store keeps it, a failure in its worker (``isolation.Failure``) included."""
    if isinstance(f, TaskOutcome):
        return f
    return TaskOutcome(path=f.path, sha256=f.sha256, ok=False, reason=f.reason, usage_error=f.usage_error)


def _in_worker(path: str, sha: str, aircraft: Aircraft, settings: Settings, digest: str, figures: int = 0, *,
               memory_limit_gib: float) -> tuple[TaskOutcome, PartBytes, bool]:
    """A batch task in its worker (``isolation.run_local``): the outcome with the report's figures of its first
    ``figures`` maneuvers (``_drawn``), its part encoded there (the parent encodes it again where that failed,
    and says what is wrong), whether the log spent the worker."""
    outcome = _run_task(path, sha, aircraft, settings, digest, memory_limit_gib)
    try:
        encoded = part_bytes(outcome)
    except Exception:  # noqa: BLE001 - the parent encodes it again and says what is wrong
        encoded = None
    outcome = _drawn(outcome, settings, figures, encoded[0] if encoded is not None else None)
    return outcome, encoded, outcome.reason.startswith(OVER_MEMORY)


OnDone = Callable[[TaskOutcome, PartBytes], None]
#: Told of each log as it finishes (done earlier, failed or identified), with the number of logs the run
#: counts so far (distinct contents: a duplicate found lowers it).
OnProgress = Callable[[TaskOutcome, int], None]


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

    def on_done(result: TaskOutcome | Failure, encoded: PartBytes) -> None:
        o = _outcome(result)
        store.record(o, encoded)
        done(o)

    if scheduler:
        _dask(todo, scheduler, on_done)
    else:
        run_local(todo, max(1, jobs), timeout_s, memory_limit_gib, on_done, _in_worker)
    order = {str(p): i for i, p in enumerate(paths)}
    outcomes.sort(key=lambda o: order.get(o.path, 0))
    return BatchResult(outcomes=tuple(outcomes), settings_sha=digest, parts_dir=parts, elapsed_s=time.monotonic() - t0,
                       duplicates=tuple(duplicates))
