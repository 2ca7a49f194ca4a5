"""`indicial ensemble`: identify a campaign of logs and test the ensemble's consistency."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .command import Command
from .errors import EXIT_OK, EXIT_PARTIAL, UsageError
from .options import add_aircraft, add_fit_options, add_settings, add_topic_map, aircraft, found_logs, settings
from .output import count, print_json

# Imported at start-up to build the parser (`--version` too): the library is imported by run().

MAX_JOBS = 256  # local worker processes; more is a typo, not a machine
MEMORY_LIMIT_GIB = 8.0  # batch.DEFAULT_MEMORY_LIMIT_GIB, written here so the parser imports no library


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", nargs="+", help="log files or folders")
    add_aircraft(p)
    p.add_argument("--out", required=True, help="folder for results.parquet, summary.json, report.html")
    p.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--json", action="store_true", help="print summary.json on stdout (and nothing else there)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--memory-limit", type=float, default=MEMORY_LIMIT_GIB, metavar="GIB",
                   help=f"memory each local worker may map beyond what it starts with [GiB] (default "
                        f"{MEMORY_LIMIT_GIB:g}); a log that needs more fails alone and the rest go on")
    add_topic_map(p)
    add_settings(p)
    add_fit_options(p)
    p.add_argument("--keep-flagged", action="store_true",
                   help="keep flagged fits (on a bound, not converged, percent fit below the settings' "
                        "estimator.min_fit_percent) in the statistics; by default they are left out and counted")


def run(args: argparse.Namespace) -> int:
    from ..batch import SchedulerError
    from ..ensemble import run_ensemble
    from ..settings import SettingsError
    from .progress import Progress

    if not 1 <= args.jobs <= MAX_JOBS:
        raise UsageError(f"--jobs {args.jobs}: allowed 1-{MAX_JOBS} local worker processes")
    if not 0 < args.memory_limit < float("inf"):  # also NaN
        raise UsageError(f"--memory-limit {args.memory_limit:g}: allowed a positive number of GiB")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out}: is a file; give a folder for results.parquet, summary.json, report.html")
    paths, skipped = found_logs("ensemble", args.path)
    try:
        result = run_ensemble(paths or args.path, aircraft(args), out, jobs=args.jobs, scheduler=args.scheduler,
                              settings=settings(args, paths), skipped=skipped, progress=Progress(),
                              memory_limit_gib=args.memory_limit)
    except (SettingsError, SchedulerError) as exc:  # a hand window outside its log, a band above a log's
        raise UsageError(str(exc)) from None  # Nyquist frequency, no Dask or no scheduler at --scheduler
    made = (f"report: {out / 'report.html'}" if result.n_maneuvers else
            f"no report (no maneuver to report on); summary: {out / 'summary.json'}")
    print(f"{count(result.n_logs, 'log')}, {count(result.n_maneuvers, 'maneuver')}; {made}", file=sys.stderr)
    if args.json:
        print_json(result.to_dict())
    else:
        for line in result.verdicts.get("reading", []):
            print(line)
    for log, first in result.duplicates:
        print(f"duplicate: {log} has the same content as {first}; identified and counted once", file=sys.stderr)
    for log in result.partial_logs:
        print(f"partial: {log} is truncated or damaged; its maneuvers are used up to the damage", file=sys.stderr)
    for f in result.failed:
        print(f"failed: {f.log}: {f.reason}", file=sys.stderr)
    print_flagged(result.flagged)
    return EXIT_PARTIAL if result.failed else EXIT_OK


def print_flagged(flagged: Mapping[str, Any]) -> None:
    """On stderr: how many fits were flagged, why, and whether the statistics left them out; then how many
    of those the statistics use are model-inadequate (kept: problem 2 measures their error bars)."""
    from ..ensemble_stats import inadequate_counts

    each = inadequate_counts(flagged)
    if each:
        print(f"model inadequate: {each} fits used (their residual is above the noise the data hold, so their "
              "error bars do not hold; kept in the statistics, where problem 2 measures by how much)", file=sys.stderr)
    if not flagged.get("n"):
        return
    models = ", ".join(f"{m} {n}" for m, n in flagged["by_model"].items())
    why = ", ".join(f"{k} {n}" for k, n in flagged["by_reason"].items())
    if flagged["excluded"]:
        print(f"flagged: {count(flagged['n'], 'fit')} ({models}) left out of the statistics: {why}; "
              "--keep-flagged keeps them", file=sys.stderr)
    else:
        print(f"flagged: {count(flagged['n'], 'fit')} ({models}) kept in the statistics (--keep-flagged): {why}",
              file=sys.stderr)


COMMAND = Command(name="ensemble", help="identify a campaign of logs and test the ensemble's consistency",
                  add_arguments=add_arguments, run=run)
