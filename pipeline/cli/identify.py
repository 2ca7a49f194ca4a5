"""`indicial identify`: estimate the parameters of every maneuver in the logs."""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

from ..batch import atomic_write_bytes, find_logs
from ..identify import identify_log
from ..results import LogResult
from .command import Command
from .errors import EXIT_OK, EXIT_PARTIAL, EXIT_USAGE
from .options import add_aircraft, add_settings, add_topic_map, aircraft, settings
from .output import print_json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", nargs="+", help="log files or folders")
    add_aircraft(p)
    p.add_argument("--model", choices=["steady", "unsteady", "both"], default=None,
                   help="which models to fit (default: the settings', both)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", help="Parquet file for the results table")
    add_topic_map(p)
    add_settings(p)


def run(args: argparse.Namespace) -> int:
    import pandas as pd
    from indicial.ingest.errors import IngestError

    ac = aircraft(args)
    opts = settings(args)
    if args.model:
        opts = opts.with_models(("steady", "unsteady") if args.model == "both" else (args.model,))
    digest = opts.digest(ac)
    maneuvers, rows, failed = [], [], []
    paths = [str(p) for p in find_logs(args.log)]
    for path in paths:
        try:
            res = identify_log(path, ac, opts)
        except IngestError as exc:
            failed.append({"log": path, "reason": exc.reason})
            print(f"indicial identify: {exc}", file=sys.stderr)
            continue
        for w in res.warnings:
            print(f"indicial identify: {path}: warning: {w}", file=sys.stderr)
        maneuvers += [m.to_dict(path) for m in res.maneuvers]
        rows += res.rows(digest)
        if not args.json:
            print_result(path, res)
    if args.out and rows:
        buf = io.BytesIO()
        pd.DataFrame(rows).to_parquet(buf, index=False)
        atomic_write_bytes(Path(args.out), buf.getvalue())
    if args.json:
        print_json({"maneuvers": maneuvers, "failed": failed, "settings_sha": digest})
    if failed and len(failed) == len(paths):
        return EXIT_USAGE
    return EXIT_PARTIAL if failed else EXIT_OK


def print_result(path: str, res: LogResult) -> None:
    rejected = f", {len(res.rejected)} rejected" if res.rejected else ""
    print(f"{path}: {len(res.maneuvers)} maneuvers identified{rejected}")
    for m in res.maneuvers:
        print(f"  #{m.index} {m.input:<9} {m.t_start_s:7.1f}-{m.t_end_s:7.1f} s  "
              f"band {m.band_hz[0]:.2f}-{m.band_hz[1]:.2f} Hz  U {m.flight['airspeed_mps']:.1f} m/s")
        for model, e in m.estimates.items():
            vals = "  ".join(f"{k} {v:8.3f} ±{e.std_corrected[k]:.3f}" for k, v in e.params.items())
            flag = "" if e.converged else f"  [{e.message}]"
            print(f"     {model:<8} {vals}  fit a {e.fit_percent['alpha']:.0f}% q {e.fit_percent['q']:.0f}%{flag}")
    for r in res.rejected:
        print(f"  rejected {r.t_start_s:.1f}-{r.t_end_s:.1f} s ({r.input}): {r.reason}")


COMMAND = Command(name="identify", help="estimate the parameters of every maneuver in the logs",
                  add_arguments=add_arguments, run=run)
