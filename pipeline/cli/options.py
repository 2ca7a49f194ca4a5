"""Options shared by several commands: the aircraft, the settings file, the topic map, and what a fit
may be told on the command line (free and fixed parameters, the band, hand windows, force)."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from .errors import UsageError

# The parser is built from these modules' add_* functions on every start, `--version` too: the
# library (numpy, scipy, pandas through model and settings) is imported by the functions that use it.
if TYPE_CHECKING:
    from indicial.model import Aircraft

    from ..settings import Settings
    from ..windows import HandWindow

DEFAULT_AIRCRAFT = "paper-table3"


def add_aircraft(p: argparse.ArgumentParser, help: str = "preset name or TOML file (default paper-table3)") -> None:
    p.add_argument("--aircraft", default=None, help=help)


def add_topic_map(p: argparse.ArgumentParser) -> None:
    p.add_argument("--topic-map", metavar="FILE.toml",
                   help="where an MCAP recording keeps channels the presets do not know ([q] topic/field/scale ...)")


def add_settings(p: argparse.ArgumentParser, *, fits: bool = True) -> None:
    p.add_argument("--settings", metavar="FILE.toml",
                   help="options of detection, records, band, estimator, ensemble and diagnose (see pipeline.settings)")
    # With the settings: every command that reads them fits the same model (identify, ensemble, diagnose);
    # inspect fits nothing (fits=False).
    if not fits:
        return
    p.add_argument("--with", dest="with_effects", action="append", metavar="EFFECT", default=None,
                   help="fit the base model plus this effect's terms (repeatable; e.g. --with CLq --with input_delay)")


def add_fit_options(p: argparse.ArgumentParser) -> None:
    """identify, ensemble and diagnose: what to fit, over which band, on which maneuvers."""
    p.add_argument("--free", action="append", metavar="NAME[,NAME]",
                   help="the parameters to estimate instead of the settings' (repeatable; e.g. --free CLa_t,Cmq)")
    p.add_argument("--fix", action="append", metavar="NAME=VALUE",
                   help="hold a parameter at a value in its unit (repeatable; e.g. --fix CLde=0.7)")
    p.add_argument("--band", metavar="LO:HI", help="fit every maneuver over this band [Hz] (e.g. 0.2:2.0)")
    p.add_argument("--window", action="append", metavar="START:END",
                   help="a maneuver by hand, in seconds from the log's first sample as inspect prints them; "
                        "replaces detection (repeatable; a single log only)")
    p.add_argument("--windows", metavar="FILE.csv",
                   help="maneuvers by hand for several logs: columns log, t_start_s, t_end_s and optional label")
    p.add_argument("--clock", choices=("first", "log"), default="first",
                   help="what --window and --windows times count from: 'first', the log's first sample (as "
                        "inspect prints maneuvers; the default), or 'log', the autopilot's own clock in seconds "
                        "(DataFlash TimeUS, tlog time_boot_ms, ULog/MCAP timestamp; inspect prints where t = 0 "
                        "is on it)")
    p.add_argument("--force", action="store_true",
                   help="keep maneuvers that fail vetting; their reasons become warnings on the results")


def aircraft(args: argparse.Namespace) -> Aircraft:
    from indicial.model import Aircraft

    return Aircraft.load(args.aircraft or DEFAULT_AIRCRAFT)


def log_paths(command: str, inputs: Sequence[str]) -> list[str]:
    """The logs the inputs name; the other files in a folder are said once per folder, not skipped silently."""
    return found_logs(command, inputs)[0]


def found_logs(command: str, inputs: Sequence[str]) -> tuple[list[str], list[dict[str, Any]]]:
    """The logs the inputs name, and the files skipped in their folders (``ingest.registry.skipped_by_folder``),
    each folder's said in one line on stderr."""
    from indicial.ingest.registry import Skipped, find_logs, skipped_by_folder

    skipped: list[Skipped] = []
    paths = [str(p) for p in find_logs(inputs, skipped)]
    groups = skipped_by_folder(skipped)
    for line in skipped_lines(groups):
        print(f"indicial {command}: {line}", file=sys.stderr)
    return paths, groups


def settings(args: argparse.Namespace, logs: Sequence[str] = ()) -> Settings:
    """The settings file's tree (or the defaults), with the command line on top of it.

    ``logs`` are the logs found (for the hand windows: ``--window`` needs exactly one).
    """
    from ..settings import Settings, SettingsError
    from ..topic_map import load_topic_map

    try:
        s = Settings.from_toml(args.settings) if getattr(args, "settings", None) else Settings()
        if getattr(args, "free", None):
            s = s.with_free(tuple(n.strip() for item in args.free for n in item.split(",") if n.strip()))
        if getattr(args, "with_effects", None):
            s = s.with_effects(tuple(args.with_effects))
        if getattr(args, "fix", None):
            s = s.with_fixed(_fixed(args.fix, s))
    except SettingsError as exc:
        raise UsageError(str(exc)) from None
    if getattr(args, "band", None):
        s = s.with_band(parse_band(args.band))
    windows = hand_windows(args, logs)
    if windows or getattr(args, "force", False):
        s = s.with_hand(windows=tuple(w.item() for w in windows) if windows else None,
                        force=True if getattr(args, "force", False) else None)
    if getattr(args, "keep_flagged", False):
        s = s.with_keep_flagged(True)
    if getattr(args, "topic_map", None):
        try:
            s = s.with_topic_map(load_topic_map(args.topic_map))
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    return s


def _fixed(items: Sequence[str], s: Settings) -> dict[str, float]:
    """``--fix NAME=VALUE`` items, each range-checked against the parameter's bounds."""
    from indicial.model.response import PARAMETERS

    bounds = s.estimator.bounds_dict
    out: dict[str, float] = {}
    for item in items:
        name, sep, text = (part.strip() for part in item.partition("="))
        if not sep or name not in PARAMETERS:
            raise UsageError(f"--fix {item}: expected NAME=VALUE with NAME one of {', '.join(PARAMETERS)}")
        if name in out:
            raise UsageError(f"--fix {item}: {name} is given twice; give each parameter once")
        unit = PARAMETERS[name][0]
        try:
            value = float(text)
        except ValueError:
            raise UsageError(f"--fix {item}: {text!r} is not a number ({unit})") from None
        lo, hi = bounds[name]
        if not (math.isfinite(value) and lo <= value <= hi):
            raise UsageError(f"--fix {item}: allowed {lo:g} to {hi:g} [{unit}] (the bounds of {name})")
        out[name] = value
    return out


def parse_band(text: str) -> tuple[float, float]:
    """``--band LO:HI`` [Hz] with 0 < LO < HI (HI is checked against each log's Nyquist frequency when read)."""
    lo_text, sep, hi_text = text.partition(":")
    try:
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        lo = hi = float("nan")
    if not sep or not (math.isfinite(lo) and math.isfinite(hi)):
        raise UsageError(f"--band {text}: expected LO:HI in Hz, e.g. 0.2:2.0")
    if not 0 < lo < hi:
        raise UsageError(f"--band {text}: allowed 0 < LO < HI [Hz], HI at most a quarter of the logs' sample rates")
    return (lo, hi)


def hand_windows(args: argparse.Namespace, logs: Sequence[str]) -> tuple[HandWindow, ...]:
    """``--window`` (one log only) or ``--windows FILE.csv``, checked; empty when neither is given."""
    from ..settings import SettingsError
    from ..windows import check_overlaps, parse_window, read_windows_csv

    given, csv_file = getattr(args, "window", None), getattr(args, "windows", None)
    if given and csv_file:
        raise UsageError("--window and --windows: give the windows one way (the CSV file can hold them all)")
    try:
        if given:
            if len(logs) != 1:
                raise UsageError(f"--window {given[0]}: applies to a single log, and {len(logs)} were given; "
                                 "use --windows FILE.csv for several")
            found = tuple(parse_window(w, logs[0], getattr(args, "clock", "first")) for w in given)
            check_overlaps(found)
            return found
        if csv_file:
            return read_windows_csv(csv_file, logs, getattr(args, "clock", "first"))
    except SettingsError as exc:
        raise UsageError(str(exc)) from None
    return ()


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
