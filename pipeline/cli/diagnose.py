"""`indicial diagnose`: find where model and data disagree and name the missing effect."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..diagnose import run_diagnose
from .command import Command
from .errors import EXIT_OK, UsageError
from .options import add_aircraft, add_settings, add_topic_map, aircraft, settings
from .output import print_json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", nargs="+", help="log files or folders")
    add_aircraft(p)
    p.add_argument("--base", choices=["steady", "unsteady"], default="steady")
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", help="folder for diagnose.html, diagnose.json and the figures")
    add_topic_map(p)
    add_settings(p)


def run(args: argparse.Namespace) -> int:
    try:
        result = run_diagnose(args.log, aircraft(args), base=args.base,
                              out_dir=Path(args.out) if args.out else None, settings=settings(args))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    doc = result.to_dict()
    if args.json:
        print_json(doc)
        return EXIT_OK
    print(result.diagnosis.conclusion())
    for w in doc["where"]:
        print(f"  misses: {w['output']} {w['band_rad_s'][0]:.2f}-{w['band_rad_s'][1]:.2f} rad/s ({w['kind']}, "
              f"{w['misfit']:.2f} x noise)")
    for s in doc["steps"]:
        vals = ", ".join(f"{k} = {v['value']:.4g} ± {v['std']:.2g}" for k, v in s["params"].items())
        print(f"  added {s['effect']}: {vals}; misfit {s['misfit_before']:.2f} -> {s['misfit_after']:.2f} "
              f"(p = {s['p_value']:.2g})")
    if args.out:
        print(f"report: {Path(args.out) / 'diagnose.html'}", file=sys.stderr)
    return EXIT_OK


COMMAND = Command(name="diagnose", help="find where model and data disagree and name the missing effect",
                  add_arguments=add_arguments, run=run)
