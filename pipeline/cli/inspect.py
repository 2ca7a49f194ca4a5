"""`indicial inspect`: the channels and maneuvers of a log."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .command import Command
from .errors import EXIT_OK, EXIT_PARTIAL, EXIT_USAGE, UsageError
from .options import add_aircraft, add_settings, add_topic_map, aircraft, found_logs, settings
from .output import print_json

# Imported at start-up to build the parser (`--version` too): the library is imported by run().
if TYPE_CHECKING:
    from ..inspection import Inspection



def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", nargs="+", help="log files or folders (a single file: its document; else a list)")
    add_aircraft(p, help="for the elevator throw and sign (default paper-table3)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document on stdout (for a folder or several logs: {logs, failed, skipped})")
    p.add_argument("--design", metavar="DESIGN.json",
                   help="compare each maneuver's band, amplitude and duration with `indicial design --json`'s "
                        "document (one log)")
    add_topic_map(p)
    add_settings(p, fits=False)


def run(args: argparse.Namespace) -> int:
    from indicial.ingest.errors import IngestError

    from ..inspection import inspect_log
    from ..isolation import Reader

    ac, opts = aircraft(args), settings(args)
    if getattr(args, "design", None):
        return run_design_check(args, ac, opts)
    if len(args.log) == 1 and not Path(args.log[0]).is_dir():  # one file: its own document, as always
        found = inspect_log(Path(args.log[0]), ac, opts)
        if args.json:
            print_json(found.to_dict())
        else:
            print_listing(found)
        return EXIT_OK
    paths, skipped = found_logs("inspect", args.log)
    if not paths:
        raise UsageError(f"no log files found in {', '.join(args.log)}")
    docs, failed = [], []
    # Several logs are read in a worker with a time and a memory limit (``pipeline.isolation``): a log that
    # crashes, hangs or overruns the memory is one failed log.
    with Reader(inspect_log, ac, opts, isolated=len(paths) > 1) as inspect:
        for i, path in enumerate(paths):
            try:
                found = inspect(Path(path))
            except IngestError as exc:
                failed.append({"log": path, "reason": exc.reason})
                print(f"indicial inspect: {exc}", file=sys.stderr)
                continue
            docs.append(found.to_dict())
            if not args.json:
                if i:
                    print()
                print_listing(found)
    if args.json:  # one document: every log's, in order, and those that could not be read
        print_json({"logs": docs, "failed": failed, "skipped": skipped})
    if failed:
        return EXIT_USAGE if len(failed) == len(paths) else EXIT_PARTIAL
    return EXIT_OK


def run_design_check(args: argparse.Namespace, ac: object, opts: object) -> int:
    """inspect --design: the listing (or document) with each maneuver compared to the design."""
    import json

    from ..design import compare_flown
    from ..extract import extract_log
    from ..inspection import inspection

    if len(args.log) != 1 or Path(args.log[0]).is_dir():
        raise UsageError("--design compares one log file with the design")
    try:
        design = json.loads(Path(args.design).read_text(encoding="utf-8"))
        design["input"]["band_hz"], design["input"]["kind"]  # noqa: B018 - the keys the comparison needs
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UsageError(f"--design {args.design}: not a design document from `indicial design --json` ({exc})") \
            from None
    ext = extract_log(Path(args.log[0]), ac, opts, require=False, digest=False)  # type: ignore[arg-type]
    found = inspection(ext, str(args.log[0]))
    verdicts = compare_flown(design, found.maneuvers, ext.grid)
    if args.json:
        doc = found.to_dict()
        for m, v in zip(doc["maneuvers"], verdicts):
            m["design"] = v
        print_json(doc)
    else:
        print_listing(found)
        print(f"against the design ({args.design}):")
        for i, v in enumerate(verdicts):
            print(f"  {i:2d} {v}")
    return EXIT_OK if verdicts and all(v.startswith("matches") for v in verdicts) else EXIT_PARTIAL


def print_listing(found: Inspection) -> None:
    print(f"{found.file}: {found.format}{' (PARTIAL)' if found.partial else ''}")
    print(f"time: {found.clock_text()}")
    print("channels:")
    for k, c in found.channels.items():
        print(f"  {k:<9} {c.rate_hz:7.1f} Hz  [{c.unit}]  {c.source}")
    if found.missing:
        print("not resolved:")
        for k, why in found.missing.items():
            print(f"  {k:<9} {why}")
    print(f"streams ({len(found.streams)}):")
    for name, (rate, n) in found.streams.items():
        print(f"  {name:<32} {rate:8.1f} Hz  {n:>8} sample{'s' * (n != 1)}")
    print(f"maneuvers ({sum(m.accepted for m in found.maneuvers)} accepted of {len(found.maneuvers)}):")
    for i, m in enumerate(found.maneuvers):
        fl = m.flight
        # Either may be missing (a log without an airspeed sensor or a barometer): say what there is.
        cond = []
        if fl.get("airspeed_mps") is not None:
            cond.append(f"U {fl['airspeed_mps']:.1f} m/s")
        if fl.get("rho_kgm3") is not None:
            cond.append(f"rho {fl['rho_kgm3']:.3f}")
        status = "" if m.accepted else f"  REJECTED: {m.reason}"
        print(f"  {i:2d} {m.t_start_s:8.2f}-{m.t_end_s:8.2f} s  {m.input:<9} "
              f"{math.degrees(m.amplitude_rad):5.2f} deg  {', '.join(cond)}{status}")
    for w in found.warnings:
        print(f"warning: {w}")


COMMAND = Command(name="inspect", help="the channels and maneuvers of a log", add_arguments=add_arguments, run=run)
