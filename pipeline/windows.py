"""Maneuver windows given by hand: ``--window START:END`` and ``--windows FILE.csv``.

A hand window replaces detection for its log: the window is taken as the elevator input
(from its start to its end, in seconds from the log's first sample, as ``inspect`` prints
maneuvers), vetted as detection vets an input (quiet trim before it, time to settle after
it, bank, airspeed change) and analysed with the usual record around it. Its input type
comes from the ``label`` column or, without one, from ``ingest.signals.classify``.

The CSV file has a header row with the columns ``log``, ``t_start_s``, ``t_end_s`` and
optionally ``label``; ``log`` names a log given on the command line by its path or its file
name. Every problem (an unknown column, a number that is not one, end <= start, a log not
given, windows that overlap) is a ``WindowError`` naming the file, the row and the reason;
a window outside its log is found when the log is read (``extract.extract_log``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from .settings import SettingsLogError
from .settings_tables import WindowItem

#: The input types a label may name (``ingest.signals.classify.InputKind``).
LABELS: Final = ("doublet", "3211", "chirp", "multisine", "other")
COLUMNS: Final = ("log", "t_start_s", "t_end_s", "label")
#: What a window's times count from (``HandWindow.clock``, ``--clock``).
CLOCKS: Final = ("first", "log")
REQUIRED_COLUMNS: Final = ("log", "t_start_s", "t_end_s")


class WindowError(SettingsLogError):
    """A hand window that cannot be used: one line naming where it was given and why."""


@dataclass(frozen=True, kw_only=True)
class HandWindow:
    """One maneuver window given by hand.

    Parameters
    ----------
    log : str
        The log it belongs to, as the command found it (a path).
    t_start_s, t_end_s : float
        The input [s from the log's first sample, as ``inspect`` prints it].
    label : str or None
        Input type (one of ``LABELS``); None: classified from the elevator.
    origin : str
        Where it was given (``--window 3:8``, ``wins.csv row 2``), for messages.
    clock : {"first", "log"}
        What the times count from: "first", the log's first sample (as inspect prints times);
        "log", the log's own clock (``--clock log``: DataFlash TimeUS, tlog time_boot_ms, the
        ULog and MCAP timestamp, in seconds; inspect prints where its t = 0 is on it).
    """

    log: str
    t_start_s: float
    t_end_s: float
    label: str | None = None
    origin: str = ""
    clock: str = "first"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.t_start_s) and math.isfinite(self.t_end_s)):
            raise WindowError(f"{self.origin}: times must be finite numbers of seconds")
        if self.clock not in CLOCKS:
            raise WindowError(f"{self.origin}: clock {self.clock!r}; allowed: {', '.join(CLOCKS)}")
        if self.t_start_s < 0 and self.clock == "first":
            raise WindowError(f"{self.origin}: start {self.t_start_s:g} s is before the log's first sample (0 s)")
        if not self.t_end_s > self.t_start_s:
            raise WindowError(f"{self.origin}: end {self.t_end_s:g} s must be after start {self.t_start_s:g} s")
        if self.label is not None and self.label not in LABELS:
            raise WindowError(f"{self.origin}: label {self.label!r} is not an input type; "
                              f"allowed: {', '.join(LABELS)} or empty")

    def item(self) -> WindowItem:
        """As the settings keep it (hashed with them)."""
        return (self.log, self.t_start_s, self.t_end_s, self.label or "", self.origin, self.clock)

    @classmethod
    def from_item(cls, item: WindowItem) -> HandWindow:
        log, a, b, label, origin, clock = item
        return cls(log=log, t_start_s=a, t_end_s=b, label=label or None, origin=origin, clock=clock)

    def on_log_clock(self, t0: float) -> tuple[float, float]:
        """(start, end) on the log's own clock [s], ``t0`` its first sample there."""
        shift = 0.0 if self.clock == "log" else t0
        return (self.t_start_s + shift, self.t_end_s + shift)

    def matches(self, path: str | Path) -> bool:
        return _same(self.log, path)


def _same(a: str | Path, b: str | Path) -> bool:
    return str(a) == str(b) or Path(a).resolve() == Path(b).resolve()


def _number(text: str, what: str, origin: str) -> float:
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise WindowError(f"{origin}: {what} {text!r} is not a number of seconds") from None
    if not math.isfinite(v):
        raise WindowError(f"{origin}: {what} {text!r} is not a finite number of seconds")
    return v


def _counted(clock: str) -> str:
    return "on the log's own clock" if clock == "log" else "from the log's first sample"


def parse_window(text: str, log: str | Path, clock: str = "first") -> HandWindow:
    """``START:END`` [s from the log's first sample, or on its own clock with ``clock="log"``] for ``log``."""
    origin = f"--window {text}" + (" (--clock log)" if clock == "log" else "")
    start, sep, end = text.partition(":")
    if not sep:
        raise WindowError(f"{origin}: expected START:END in seconds {_counted(clock)}, e.g. 12.5:20")
    return HandWindow(log=str(log), t_start_s=_number(start.strip(), "start", origin),
                      t_end_s=_number(end.strip(), "end", origin), origin=origin, clock=clock)


def _log_of(name: str, logs: Sequence[str | Path], csv_dir: Path, origin: str) -> str:
    """The given log that ``name`` means: by path (as given, or beside the CSV file) or by file name."""
    by_path = [str(p) for p in logs if _same(name, p) or _same(csv_dir / name, p)]
    if by_path:
        return by_path[0]
    by_name = [str(p) for p in logs if Path(p).name == Path(name).name]
    if len(by_name) == 1:
        return by_name[0]
    if by_name:
        raise WindowError(f"{origin}: log {name!r} matches several logs given ({', '.join(by_name)}); "
                          "give its path")
    raise WindowError(f"{origin}: log {name!r} is not among the logs given")


def read_windows_csv(path: str | Path, logs: Sequence[str | Path], clock: str = "first") -> tuple[HandWindow, ...]:
    """Every window of a windows CSV file, each matched to one of ``logs`` (times on ``clock``)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise WindowError(f"--windows {p}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise WindowError(f"--windows {p}: cannot be read ({getattr(exc, 'strerror', None) or exc})") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise WindowError(f"--windows {p}: is empty; expected a header row {','.join(COLUMNS)}")
    header = [h.strip() for h in rows[0]]
    unknown = [h for h in header if h not in COLUMNS]
    missing = [h for h in REQUIRED_COLUMNS if h not in header]
    if unknown or missing:
        what = f"unknown column {unknown[0]!r}" if unknown else f"no column {missing[0]!r}"
        raise WindowError(f"{p} row 1: {what}; columns are log, t_start_s, t_end_s and optionally label")
    out: list[HandWindow] = []
    for n, row in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in row):
            continue  # a blank line
        origin = f"{p} row {n}"
        if len(row) != len(header):
            raise WindowError(f"{origin}: {len(row)} fields; the header has {len(header)}")
        cell = {h: c.strip() for h, c in zip(header, row)}
        log = _log_of(cell["log"], logs, p.parent, origin)
        out.append(HandWindow(log=log, t_start_s=_number(cell["t_start_s"], "t_start_s", origin),
                              t_end_s=_number(cell["t_end_s"], "t_end_s", origin),
                              label=cell.get("label") or None, origin=origin, clock=clock))
    if not out:
        raise WindowError(f"--windows {p}: no windows (only a header row)")
    check_overlaps(out)
    return tuple(out)


def check_overlaps(windows: Sequence[HandWindow]) -> None:
    """Windows of one log must not overlap: each is one maneuver with its own record."""
    by_log: dict[str, list[HandWindow]] = {}
    for w in windows:
        by_log.setdefault(str(Path(w.log).resolve()), []).append(w)
    for ws in by_log.values():
        ws.sort(key=lambda w: w.t_start_s)
        for a, b in zip(ws, ws[1:]):
            if b.t_start_s < a.t_end_s:
                raise WindowError(f"{b.origin}: window {b.t_start_s:g}-{b.t_end_s:g} s overlaps "
                                  f"{a.t_start_s:g}-{a.t_end_s:g} s ({a.origin})")


def windows_for(path: str | Path, items: Sequence[WindowItem]) -> tuple[HandWindow, ...]:
    """The hand windows of one log, in time order (empty: detection finds its maneuvers)."""
    found = [w for w in map(HandWindow.from_item, items) if w.matches(path)]
    return tuple(sorted(found, key=lambda w: w.t_start_s))


def check_inside(windows: Sequence[HandWindow], span_s: tuple[float, float], path: str | Path,
                 t0: float = 0.0) -> None:
    """Every window inside the log's common grid ``span_s`` [s from its first sample, ``t0`` on its clock]."""
    for w in windows:
        shift = t0 if w.clock == "log" else 0.0
        lo, hi = span_s[0] + shift, span_s[1] + shift
        if w.t_start_s < lo or w.t_end_s > hi:
            raise WindowError(f"{w.origin}: window {w.t_start_s:g}-{w.t_end_s:g} s lies outside {path}, whose "
                              f"channels run {lo:.2f}-{hi:.2f} s (seconds {_counted(w.clock)}"
                              + (", as inspect prints them)" if w.clock == "first" else
                                 f"; its first sample is at {t0:.3f} s there, as inspect says)"))
