"""The results store: one part per finished log under ``OUT/parts``, written atomically.

A part is keyed once (``part_key``): the log's content hash and the digest of the whole
settings tree with the aircraft and tool version, so a rerun skips what is done and any change
of an option recomputes. A finished log leaves ``KEY.parquet`` (its rows, ``schema``),
``KEY.traces.npz`` (its fit traces), ``KEY.mINDEX.png`` (the report's figure of each maneuver
drawn where it was identified, ``figures``) and then ``KEY.json`` (its records, the mark that it is
done); a failed one ``KEY.failed.json`` with its attempts, and after ``QUARANTINE_AFTER`` it is
quarantined and skipped. Every file is written through a temporary file and a rename
(``atomic_write_bytes``); ``sweep_stale_temps`` removes what a killed run left half-written.
"""

from __future__ import annotations

import io
import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from . import schema
from .results import FitTrace, Rejected

QUARANTINE_AFTER = 3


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
    #: The report's per-maneuver figures, drawn where the log was identified (a worker): (maneuver index, PNG).
    #: ``record`` keeps each as ``KEY.mINDEX.png`` beside the part.
    figures: tuple[tuple[int, bytes], ...] = field(default=(), repr=False)
    #: The maneuver indices whose figure an earlier run kept beside the part (``stored_figure`` reads them).
    figures_kept: tuple[int, ...] = ()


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


def part_key(sha256: str, settings_digest: str) -> str:
    """The stem of a log's part files: its content hash (20 hex digits) and the settings' digest."""
    return f"{sha256[:20]}-{settings_digest}"


# -- atomic writes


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


# -- encoding


#: A finished log's Parquet part and fit traces, encoded (``None``: the parent encodes them).
PartBytes = tuple[bytes, bytes] | None


def results_parquet(df: Any) -> bytes:
    """A results table (a part, ``results.parquet``, ``identify --out``) as Parquet: its columns in the
    schema's order, each of its declared type (``schema.arrow_schema``). Left to pandas, a column whose
    values are all missing would be written as Parquet's null type and read back as objects."""
    names = schema.table_order(df.columns)
    buf = io.BytesIO()
    df[names].to_parquet(buf, index=False, schema=schema.arrow_schema(names))
    return buf.getvalue()


def read_results(path: str | Path | IO[bytes]) -> Any:
    """A results table from Parquet, each column cast to its declared type, in the schema's order: a file
    an earlier version wrote with pandas' guessed types (a null-typed column) reads like a new one."""
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    names = schema.table_order(table.column_names)
    return table.select(names).cast(schema.arrow_schema(names)).to_pandas()


def _npz_bytes(traces: Sequence[FitTrace]) -> bytes:
    buf = io.BytesIO()
    arrays: dict[str, Any] = {k: v for t in traces for k, v in t.arrays().items()}
    np.savez(buf, **arrays)
    return buf.getvalue()


def _encode(o: TaskOutcome) -> tuple[bytes, bytes]:
    import pandas as pd

    return results_parquet(pd.DataFrame(list(o.rows))), _npz_bytes(o.traces)


def part_bytes(o: TaskOutcome) -> PartBytes:
    """A finished log's part, encoded (``None`` for a failed one): where it was identified, so that
    with several workers the parent, which writes every part, does not encode all of them in turn."""
    return _encode(o) if o.ok else None


# -- resume, record, quarantine


@dataclass(frozen=True)
class Store:
    """The parts of one settings digest under ``parts``."""

    parts: Path
    digest: str

    def path(self, sha256: str, suffix: str) -> Path:
        return self.parts / f"{part_key(sha256, self.digest)}{suffix}"

    def earlier(self, path: str, sha256: str) -> TaskOutcome | None:
        """The outcome a part holds from an earlier run: done (``skipped``) or quarantined; ``None``: to do."""
        done, fail = self.path(sha256, ".json"), self.path(sha256, ".failed.json")
        if done.exists():
            rec = json.loads(done.read_text())
            # A figure's title names its log: kept figures serve only a log under the name they were drawn for.
            same_name = Path(str(rec.get("log", ""))).name == Path(path).name
            return TaskOutcome(path=path, sha256=sha256, ok=True, maneuvers=tuple(rec["maneuvers"]),
                               rejected=tuple(map(Rejected.from_dict, rec.get("rejected", ()))),
                               warnings=tuple(rec.get("warnings", ())), skipped=True,
                               partial=bool(rec.get("partial", False)),
                               figures_kept=tuple(int(i) for i in rec.get("figures", ())) if same_name else ())
        if fail.exists() and json.loads(fail.read_text()).get("attempts", 0) >= QUARANTINE_AFTER:
            reason = json.loads(fail.read_text())["reason"]
            return TaskOutcome(path=path, sha256=sha256, ok=False,
                               reason=f"quarantined after {QUARANTINE_AFTER} failures: {reason}")
        return None

    def record(self, o: TaskOutcome, encoded: PartBytes = None) -> None:
        """Keep a finished log's part, or count a failed log's attempt (a usage error is the command's: not counted)."""
        if o.ok:
            # The Parquet part, the fit traces and the figures first, then the JSON record that marks the log as
            # done (and names the figures kept).
            table, traces = encoded if encoded is not None else _encode(o)
            atomic_write_bytes(self.path(o.sha256, ".parquet"), table)
            atomic_write_bytes(self.path(o.sha256, ".traces.npz"), traces)
            for index, png in o.figures:
                atomic_write_bytes(self.path(o.sha256, figure_suffix(index)), png)
            atomic_write_text(self.path(o.sha256, ".json"), json.dumps(
                {"log": o.path, "sha256": o.sha256, "maneuvers": list(o.maneuvers),
                 "rejected": [r.to_dict() for r in o.rejected], "warnings": list(o.warnings),
                 "partial": o.partial, "figures": [i for i, _ in o.figures]}, default=float))
            self.path(o.sha256, ".failed.json").unlink(missing_ok=True)
        elif o.sha256 and not o.usage_error:  # no quarantine for the run's usage
            fail = self.path(o.sha256, ".failed.json")
            attempts = json.loads(fail.read_text()).get("attempts", 0) + 1 if fail.exists() else 1
            atomic_write_text(fail, json.dumps({"log": o.path, "reason": o.reason, "attempts": attempts}))


# -- loading


def part_path(result: BatchResult, outcome: TaskOutcome, suffix: str) -> Path:
    """A finished log's part file: ``.parquet`` (its rows), ``.json`` (its records), ``.traces.npz``."""
    return Store(result.parts_dir, result.settings_sha).path(outcome.sha256, suffix)


def figure_suffix(index: int) -> str:
    """The suffix of maneuver ``index``'s report figure beside its log's part: ``.mINDEX.png``."""
    return f".m{int(index)}.png"


def stored_figure(result: BatchResult, outcome: TaskOutcome, index: int) -> bytes | None:
    """Maneuver ``index``'s report figure as drawn where its log was identified (this run's, or kept beside the
    part by an earlier one under the same log name); ``None`` where there is none (the report draws it)."""
    for i, png in outcome.figures:
        if i == index:
            return png
    if index in outcome.figures_kept:
        try:
            return part_path(result, outcome, figure_suffix(index)).read_bytes()
        except OSError:  # removed by hand since: drawn again
            return None
    return None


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
            df = read_results(part_path(result, o, ".parquet"))
            if len(df):
                df[schema.LOG] = Path(o.path).name
                frames.append(df)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
