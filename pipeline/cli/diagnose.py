"""`indicial diagnose`: find where model and data disagree and name the missing effect."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from . import progress
from .command import Command
from .errors import EXIT_OK, UsageError
from .options import add_aircraft, add_fit_options, add_settings, add_topic_map, aircraft, found_logs, settings
from .output import count, print_json

# Imported at start-up to build the parser (`--version` too): the library is imported by run().
if TYPE_CHECKING:
    from indicial.model import Aircraft


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", nargs="+", help="log files or folders")
    add_aircraft(p)
    p.add_argument("--base", choices=["steady", "unsteady"], default="steady",
                   help="the model the candidate effects are added to (default steady)")
    p.add_argument("--json", action="store_true", help="print the diagnosis (diagnose.json's document) on stdout")
    p.add_argument("--out", help="folder for diagnose.html, diagnose.json and the figures")
    add_topic_map(p)
    add_settings(p)
    add_fit_options(p)


def with_fixed(ac: Aircraft, fixed: dict[str, float]) -> Aircraft:
    """The aircraft with ``--fix`` values as its nominal ones: the workflow's fits hold what is not free
    at the aircraft's nominal values, so only those parameters can be fixed for diagnose."""
    where = {"CLa_w": ("wing", "CLa"), "CLa_t": ("tail", "CLa"), "deps_dalpha": (None, "deps_dalpha"),
             "Cmq": (None, "Cmq"), "Cmde": (None, "Cmde"), "CLde": (None, "CLde"), "Cmadot": (None, "Cmadot")}
    for name, value in fixed.items():
        if name not in where:
            raise UsageError(f"--fix {name}={value:g}: diagnose can hold only the aircraft's nominal parameters "
                             f"({', '.join(where)}); {name} can be fixed in identify and ensemble")
        surface, key = where[name]
        ac = replace(ac, **({surface: replace(getattr(ac, surface), **{key: value})} if surface else {key: value}))
    return ac


def run(args: argparse.Namespace) -> int:
    from .. import diagnose_text
    from ..diagnose import run_diagnose

    paths, skipped = found_logs("diagnose", args.log)
    opts = settings(args, paths)
    ac = with_fixed(aircraft(args), dict(opts.estimator.fixed))
    try:
        with progress.heartbeat("diagnose", f"fitting the maneuvers of {count(len(paths), 'log')}"):
            result = run_diagnose(paths or args.log, ac, base=args.base,
                                  out_dir=Path(args.out) if args.out else None, settings=opts)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    doc = result.to_dict()
    if args.json:
        print_json({**doc, "skipped": skipped})
        return EXIT_OK
    # The one renderer of a diagnosis's words (the HTML report uses it too); the verdict is last.
    print("\n".join(diagnose_text.text_lines(doc)))
    if args.out:
        print(f"report: {Path(args.out) / 'diagnose.html'}", file=sys.stderr)
    return EXIT_OK


COMMAND = Command(name="diagnose", help="find where model and data disagree and name the missing effect",
                  add_arguments=add_arguments, run=run)
