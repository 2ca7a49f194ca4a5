"""Batch runs: one log per task, on local worker processes or a Dask cluster.

Locally each task runs on one of ``jobs`` long-lived worker processes, with a time limit; a
crash or hang in one log kills only its worker, is recorded, and a fresh worker goes on.
Finished work is kept as one Parquet part per log, keyed by the log's content hash and the
settings' hash and written atomically, so a rerun skips what is done and an interrupted run
loses at most the logs in flight. A log that fails
``QUARANTINE_AFTER`` times is quarantined and skipped.
"""

from __future__ import annotations

import io
import json
import multiprocessing as mp
import os
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import wait as mp_wait
from pathlib import Path
from typing import Any

import numpy as np
from indicial.model import Aircraft

from .extract import file_sha256
from .identify import identify_log
from .results import FitTrace, Rejected
from .settings import Settings, SettingsLogError

QUARANTINE_AFTER = 3
DEFAULT_TIMEOUT_S = 600.0
#: A local worker is replaced by a fresh fork after this many logs, to bound what a library leaks.
RECYCLE_AFTER = 200
LOG_SUFFIXES = (".bin", ".tlog", ".ulg", ".mcap", ".log")


class SchedulerError(RuntimeError):
    """``--scheduler`` cannot be used: Dask is not installed, or no scheduler answers at the address."""


@dataclass(frozen=True, kw_only=True)
class TaskOutcome:
    """What one log gave: rows for the results table, or the reason it failed."""

    path: str
    sha256: str
    ok: bool
    reason: str = ""
    rows: tuple[dict[str, Any], ...] = field(default=(), repr=False)
    maneuvers: tuple[dict[str, Any], ...] = field(default=(), repr=False)  # the JSON records of the CLI contract
    rejected: tuple[Rejected, ...] = field(default=(), repr=False)
    warnings: tuple[str, ...] = field(default=(), repr=False)
    # Empty when skipped: they stay in the part until a report asks for one.
    traces: tuple[FitTrace, ...] = field(default=(), repr=False)
    skipped: bool = False  # done in an earlier run
    partial: bool = False  # the log was truncated or damaged: read up to the damage
    usage_error: bool = False  # a setting this log cannot honour (SettingsLogError): the run's usage is wrong


@dataclass(frozen=True, kw_only=True)
class BatchResult:
    outcomes: tuple[TaskOutcome, ...]
    settings_sha: str
    parts_dir: Path
    elapsed_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)
    #: (path, path of the first log with the same content): identified once, under the first path.
    duplicates: tuple[tuple[str, str], ...] = ()

    def __repr__(self) -> str:
        skipped = sum(o.skipped for o in self.outcomes)
        return (f"BatchResult({len(self.outcomes)} logs, {len(self.failed)} failed, {skipped} done earlier, "
                f"settings {self.settings_sha}, {self.elapsed_s:.1f} s)")

    @property
    def failed(self) -> list[TaskOutcome]:
        return [o for o in self.outcomes if not o.ok]


@dataclass(frozen=True, kw_only=True)
class Skipped:
    """A file in a folder given that is not read as a log, and why."""

    folder: str  # the folder given
    file: str  # the file, as found below it
    reason: str


#: why a file in a folder with another suffix is not read (a file named by itself is read by its content)
NOT_A_LOG_NAME = (f"not a log format indicial reads by name: {', '.join(LOG_SUFFIXES)}; "
                  "name the file itself to have it read by its content")


def find_logs(paths: Iterable[str | Path], skipped: list[Skipped] | None = None) -> list[Path]:
    """Files given, and log files found below folders given, sorted, unique.

    In a folder a log is known by its suffix or, for a file without one, by its content
    (``ingest.registry.sniff``); every other file (hidden ones aside) is appended to ``skipped``
    with the reason, so that the command can say so rather than skip it silently.
    """
    from indicial.ingest.errors import IngestError
    from indicial.ingest.registry import sniff

    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            for q in sorted(q for q in p.rglob("*") if q.is_file() and not q.name.startswith(".")):
                if q.suffix.lower() in LOG_SUFFIXES:
                    found.append(q)
                elif not q.suffix:
                    try:
                        sniff(q)
                        found.append(q)
                    except IngestError as exc:
                        if skipped is not None:
                            skipped.append(Skipped(folder=str(p), file=str(q), reason=exc.reason))
                elif skipped is not None:
                    skipped.append(Skipped(folder=str(p), file=str(q), reason=NOT_A_LOG_NAME))
        else:
            found.append(p)
    seen, out = set(), []
    for p in found:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            out.append(p)
    return out


def skipped_by_folder(skipped: Iterable[Skipped]) -> list[dict[str, Any]]:
    """The skipped files grouped per folder and reason: [{"folder", "reason", "files" (below the folder)}]."""
    groups: dict[tuple[str, str], list[str]] = {}
    for s in skipped:
        rel = os.path.relpath(s.file, s.folder)
        groups.setdefault((s.folder, s.reason), []).append(rel)
    return [{"folder": f, "reason": r, "files": files} for (f, r), files in groups.items()]


def skipped_lines(groups: Sequence[dict[str, Any]], most: int = 10) -> list[str]:
    """One line per folder: "skipped 3 files in DIR: a.txt, b.tlog.bak, notes.md (REASON)"."""
    by_folder: dict[str, list[dict[str, Any]]] = {}
    for g in groups:
        by_folder.setdefault(g["folder"], []).append(g)
    lines = []
    for folder, gs in by_folder.items():
        n = sum(len(g["files"]) for g in gs)
        parts = []
        for g in gs:
            names = ", ".join(g["files"][:most])
            more = len(g["files"]) - most
            parts.append(f"{names}{f' and {more} more' if more > 0 else ''} ({g['reason']})")
        lines.append(f"skipped {n} file{'s' * (n != 1)} in {folder}: " + "; ".join(parts))
    return lines


def _writer_gone(pid_text: str) -> bool:
    """True when the process that named a temporary file after its id no longer runs."""
    if not pid_text.isdigit():
        return False
    try:
        os.kill(int(pid_text), 0)
    except ProcessLookupError:
        return True
    except OSError:  # alive, another user's
        return False
    return False


def sweep_stale_temps(out_dir: Path) -> None:
    """Remove what a killed run left half-written: ``.NAME.PID.tmp`` files under ``out_dir`` and
    its ``parts/``, and ``.staging-PID`` folders, whose PID is gone (a live run's are kept)."""
    for folder in (out_dir, out_dir / "parts"):
        for tmp in folder.glob(".*.tmp"):
            if _writer_gone(tmp.name.rsplit(".", 2)[-2]):
                tmp.unlink(missing_ok=True)
    for stage in out_dir.glob(".staging-*"):
        if stage.is_dir() and _writer_gone(stage.name.removeprefix(".staging-")):
            shutil.rmtree(stage, ignore_errors=True)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write via a temporary file in the same folder and rename: never a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with tmp.open("wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        if exc.filename is None:  # say which file, e.g. for a full disk
            exc.filename = str(path)
        raise
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_set(folder: Path, files: dict[str, bytes | None]) -> None:
    """Swap a set of outputs into ``folder`` together: the previous set or the new one, never a mix.

    Each file is written and synced under a staging folder first; the renames that swap them
    in (and the removal of a member the new set lacks, ``None``) then run with SIGINT and
    SIGTERM blocked, so Ctrl-C at any moment leaves one set whole. Only a power cut between
    two renames could mix them.
    """
    import signal

    stage = folder / f".staging-{os.getpid()}"
    stage.mkdir(parents=True, exist_ok=True)
    try:
        for name, data in files.items():
            if data is not None:
                atomic_write_bytes(stage / name, data)
        blocked = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
        try:
            for name, data in files.items():
                if data is None:
                    (folder / name).unlink(missing_ok=True)
                else:
                    os.replace(stage / name, folder / name)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)  # a Ctrl-C held back is raised here
    finally:
        for leftover in stage.glob("*"):
            leftover.unlink()
        stage.rmdir()


def _run_task(path: str, sha: str, aircraft: Aircraft, settings: Settings, digest: str) -> TaskOutcome:
    """Identify one log; every failure becomes a one-line reason."""
    from indicial.ingest.errors import IngestError

    try:
        res = identify_log(path, aircraft, settings)
    except IngestError as exc:
        return TaskOutcome(path=path, sha256=sha, ok=False, reason=exc.reason)
    except SettingsLogError as exc:
        return TaskOutcome(path=path, sha256=sha, ok=False, reason=str(exc), usage_error=True)
    except Exception as exc:  # noqa: BLE001 - a bug in one log must not stop the batch
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        return TaskOutcome(path=path, sha256=sha, ok=False,
                           reason=f"internal error {type(exc).__name__}: {exc} ({Path(tb.filename).name}:{tb.lineno})")
    name = Path(path).name
    return TaskOutcome(path=path, sha256=sha, ok=True, rows=tuple(res.rows(digest)),
                       maneuvers=tuple(m.to_dict(name) for m in res.maneuvers), rejected=res.rejected,
                       warnings=res.warnings, traces=tuple(m.trace() for m in res.maneuvers), partial=res.partial)


def _worker(conn: Any, parent: int, inherited: Sequence[Any]) -> None:
    """A long-lived worker: run the tasks the parent sends, one at a time, until it sends ``None``.

    One fork and one import of the format libraries then serve many logs. The parent kills a
    worker that crashes or hangs and forks a fresh one, so a bad log still costs only itself.
    """
    for other in inherited:  # the other workers' pipes, copied by the fork: without them closed
        other.close()        # a worker would not see its parent's end close
    try:
        while True:
            while not conn.poll(1.0):
                if os.getppid() != parent:  # the parent was SIGKILLed: no one will read a result
                    return
            args = conn.recv()
            if args is None:
                return
            outcome = _run_task(*args)
            try:
                encoded = _part_bytes(outcome)
            except Exception:  # noqa: BLE001 - the parent encodes it again and says what is wrong
                encoded = None
            conn.send((outcome, encoded))
    except (EOFError, OSError):  # the parent's end closed
        return
    except KeyboardInterrupt:  # Ctrl-C reaches the whole group: the parent says what is kept
        sys.exit(130)
    finally:
        conn.close()


class Progress:
    """A progress line on stderr: redrawn on a terminal, one line per log otherwise."""

    def __init__(self, total: int, *, enabled: bool = True, quiet_s: float = 0.0) -> None:
        self.total, self.done, self.failed, self.t0 = total, 0, 0, time.monotonic()
        self.enabled = enabled
        self.quiet_s = quiet_s  # say nothing until the work has taken this long [s]
        self.tty = sys.stderr.isatty()

    def update(self, outcome: TaskOutcome) -> None:
        self.done += 1
        self.failed += not outcome.ok
        el = time.monotonic() - self.t0
        if not self.enabled or el < self.quiet_s or outcome.usage_error:  # the command says a usage error once
            return
        eta = el / self.done * (self.total - self.done)
        state = "done earlier" if outcome.skipped else ("ok" if outcome.ok else f"FAILED: {outcome.reason}")
        if self.tty:
            bar = "#" * int(30 * self.done / max(self.total, 1))
            logs = f"log{'s' * (self.total != 1)}"
            sys.stderr.write(f"\r[{bar:<30}] {self.done}/{self.total} {logs}, {self.failed} failed, "
                             f"{el:.0f}s elapsed, ~{eta:.0f}s left ")
            if self.done == self.total:
                sys.stderr.write("\n")
        else:
            sys.stderr.write(f"indicial: {self.done}/{self.total} {Path(outcome.path).name}: {state}\n")
        sys.stderr.flush()


@dataclass(slots=True)
class _Slot:
    """One local worker as the parent sees it: the task it runs (``None`` when idle) and since when."""

    proc: Any
    conn: Any
    served: int = 0
    task: tuple | None = None
    t0: float = 0.0


#: A finished log's Parquet part and fit traces, encoded (``None``: the parent encodes them).
PartBytes = tuple[bytes, bytes] | None
OnDone = Callable[[TaskOutcome, PartBytes], None]


def _part_bytes(o: TaskOutcome) -> PartBytes:
    """Encode a finished log's part where it was identified, so that with several workers the
    parent, which writes every part, does not do the encoding of all of them in turn."""
    if not o.ok:
        return None
    import pandas as pd

    return _parquet_bytes(pd.DataFrame(list(o.rows))), _npz_bytes(o.traces)


def _local(tasks: Sequence[tuple], jobs: int, timeout_s: float, on_done: OnDone) -> None:
    """Run tasks on up to ``jobs`` long-lived child processes, each task with a time limit.

    A worker takes one task at a time over its pipe. One that dies (a segfault in a C
    extension, ``os._exit``) or runs past ``timeout_s`` fails only the task it had and is
    replaced by a fresh fork; one that has served ``RECYCLE_AFTER`` tasks is retired and
    replaced, so that memory a library leaks per log stays bounded.
    """
    ctx = mp.get_context("fork")
    pending = list(tasks)
    slots: list[_Slot] = []

    def start() -> _Slot:
        mine, theirs = ctx.Pipe()
        proc = ctx.Process(target=_worker, args=(theirs, os.getpid(), [s.conn for s in slots] + [mine]),
                           daemon=True)
        proc.start()
        theirs.close()
        return _Slot(proc=proc, conn=mine)

    def retire(slot: _Slot, *, kill: bool) -> None:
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

    def died(slot: _Slot, args: tuple) -> TaskOutcome:
        slot.proc.join(5)
        return TaskOutcome(path=args[0], sha256=args[1], ok=False,
                           reason=f"worker died (exit code {slot.proc.exitcode})")

    try:
        while pending or any(s.task is not None for s in slots):
            for slot in [s for s in slots if s.task is None]:  # idle: retire if worn out or dead
                if slot.served >= RECYCLE_AFTER or not slot.proc.is_alive() or not pending:
                    retire(slot, kill=False)
            while pending and len(slots) < jobs:
                slots.append(start())
            for slot in slots:
                if slot.task is None and pending:
                    slot.task, slot.t0 = pending.pop(0), time.monotonic()
                    try:
                        slot.conn.send(slot.task)
                    except OSError:  # died between the check and the send: the poll below says so
                        pass
            for slot in list(slots):
                args = slot.task
                if args is None:
                    continue
                outcome, encoded = None, None
                gone = False
                if slot.conn.poll():
                    try:
                        outcome, encoded = slot.conn.recv()
                    except (EOFError, OSError):  # the pipe closed without a result: the worker died
                        outcome, gone = died(slot, args), True
                elif not slot.proc.is_alive():
                    outcome, gone = died(slot, args), True
                elif time.monotonic() - slot.t0 > timeout_s:
                    slot.proc.kill()
                    slot.proc.join(5)
                    outcome, gone = TaskOutcome(path=args[0], sha256=args[1], ok=False,
                                                reason=f"timed out after {timeout_s:.0f} s"), True
                if outcome is None:
                    continue
                slot.task = None
                slot.served += 1
                if gone:
                    retire(slot, kill=True)
                on_done(outcome, encoded)
            busy = [s for s in slots if s.task is not None]
            if busy:  # until a result, a death or the next time limit
                left = min(s.t0 + timeout_s for s in busy) - time.monotonic()
                mp_wait([s.conn for s in busy] + [s.proc.sentinel for s in busy], timeout=max(0.0, min(left, 1.0)))
    finally:
        for slot in list(slots):  # at the end, or on an error or Ctrl-C in the parent
            retire(slot, kill=slot.task is not None)


def _dask(tasks: Sequence[tuple], address: str, on_done: OnDone) -> None:
    """Run tasks on an existing Dask cluster."""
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
        futures = {client.submit(_run_task, *args, pure=False): args for args in tasks}
        for fut in as_completed(futures):
            args = futures[fut]
            try:
                outcome = fut.result()
            except Exception as exc:  # noqa: BLE001 - a worker lost mid-task
                outcome = TaskOutcome(path=args[0], sha256=args[1], ok=False,
                                      reason=f"worker lost: {type(exc).__name__}: {exc}")
            on_done(outcome, None)


def run_batch(paths: Sequence[Path], aircraft: Aircraft, out_dir: Path, *, settings: Settings | None = None,
              jobs: int = 1, scheduler: str | None = None, timeout_s: float = DEFAULT_TIMEOUT_S,
              progress: bool = True) -> BatchResult:
    """Identify every log, keeping one part per finished log under ``out_dir/parts``.

    A part is keyed by the log's content hash and the digest of the whole settings tree
    with the aircraft and tool version: any change of an option recomputes.
    """
    import pandas as pd

    settings = settings or Settings()
    digest = settings.digest(aircraft)
    parts = out_dir / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    sweep_stale_temps(out_dir)  # a run SIGKILLed mid-write leaves its temporary files behind
    t0 = time.monotonic()
    outcomes: list[TaskOutcome] = []
    todo: list[tuple] = []
    bar = Progress(len(paths), enabled=progress)
    first_with: dict[str, str] = {}  # content hash -> first path with it
    duplicates: list[tuple[str, str]] = []
    for p in paths:
        try:
            sha = file_sha256(p)
        except OSError as exc:
            o = TaskOutcome(path=str(p), sha256="", ok=False, reason=f"cannot be read ({exc.strerror or exc})")
            outcomes.append(o)
            bar.update(o)
            continue
        if sha in first_with:  # the same log under another name: counted once, under its first path
            duplicates.append((str(p), first_with[sha]))
            bar.total -= 1
            continue
        first_with[sha] = str(p)
        key = f"{sha[:20]}-{digest}"
        done = parts / f"{key}.json"
        fail = parts / f"{key}.failed.json"
        if done.exists():
            rec = json.loads(done.read_text())
            o = TaskOutcome(path=str(p), sha256=sha, ok=True, maneuvers=tuple(rec["maneuvers"]),
                            rejected=tuple(map(Rejected.from_dict, rec.get("rejected", ()))),
                            warnings=tuple(rec.get("warnings", ())), skipped=True,
                            partial=bool(rec.get("partial", False)))
            outcomes.append(o)
            bar.update(o)
            continue
        if fail.exists() and json.loads(fail.read_text()).get("attempts", 0) >= QUARANTINE_AFTER:
            reason = json.loads(fail.read_text())["reason"]
            o = TaskOutcome(path=str(p), sha256=sha, ok=False,
                            reason=f"quarantined after {QUARANTINE_AFTER} failures: {reason}")
            outcomes.append(o)
            bar.update(o)
            continue
        todo.append((str(p), sha, aircraft, settings, digest))

    def on_done(o: TaskOutcome, encoded: PartBytes) -> None:
        key = f"{o.sha256[:20]}-{digest}"
        if o.ok:
            # The Parquet part and the fit traces first, then the JSON record that marks the log as done.
            table, traces = encoded or (_parquet_bytes(pd.DataFrame(list(o.rows))), _npz_bytes(o.traces))
            atomic_write_bytes(parts / f"{key}.parquet", table)
            atomic_write_bytes(parts / f"{key}.traces.npz", traces)
            atomic_write_text(parts / f"{key}.json", json.dumps(
                {"log": o.path, "sha256": o.sha256, "maneuvers": list(o.maneuvers),
                 "rejected": [r.to_dict() for r in o.rejected], "warnings": list(o.warnings),
                 "partial": o.partial}, default=float))
            (parts / f"{key}.failed.json").unlink(missing_ok=True)
        elif o.sha256 and not o.usage_error:  # a usage error is the command's, not the log's: no quarantine
            fail = parts / f"{key}.failed.json"
            attempts = json.loads(fail.read_text()).get("attempts", 0) + 1 if fail.exists() else 1
            atomic_write_text(fail, json.dumps({"log": o.path, "reason": o.reason, "attempts": attempts}))
        outcomes.append(o)
        bar.update(o)

    if scheduler:
        _dask(todo, scheduler, on_done)
    else:
        _local(todo, max(1, jobs), timeout_s, on_done)
    order = {str(p): i for i, p in enumerate(paths)}
    outcomes.sort(key=lambda o: order.get(o.path, 0))
    return BatchResult(outcomes=tuple(outcomes), settings_sha=digest, parts_dir=parts, elapsed_s=time.monotonic() - t0,
                       duplicates=tuple(duplicates))


def _parquet_bytes(df: Any) -> bytes:
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return buf.getvalue()


def _npz_bytes(traces: Sequence[FitTrace]) -> bytes:
    buf = io.BytesIO()
    arrays: dict[str, Any] = {k: v for t in traces for k, v in t.arrays().items()}
    np.savez(buf, **arrays)
    return buf.getvalue()


def part_path(result: BatchResult, outcome: TaskOutcome, suffix: str) -> Path:
    """A finished log's part file: ``.parquet`` (its rows), ``.json`` (its records), ``.traces.npz``."""
    return result.parts_dir / f"{outcome.sha256[:20]}-{result.settings_sha}{suffix}"


def load_trace(result: BatchResult, outcome: TaskOutcome, index: int) -> FitTrace:
    """One maneuver's fit trace, from the outcome or, for a log done in an earlier run, from its part."""
    for t in outcome.traces:
        if t.index == index:
            return t
    with np.load(part_path(result, outcome, ".traces.npz")) as arrays:
        return FitTrace.from_arrays({k: arrays[k] for k in arrays.files}, index)


def collect_rows(result: BatchResult) -> Any:
    """The results table of every successful log of the batch (from their parts)."""
    import pandas as pd

    frames = []
    for o in result.outcomes:
        if o.ok:
            df = pd.read_parquet(part_path(result, o, ".parquet"))
            if len(df):
                df["log"] = Path(o.path).name
                frames.append(df)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
