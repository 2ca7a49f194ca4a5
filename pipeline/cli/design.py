"""`indicial design`: the flight that would tell the model with an effect from the model without it."""

from __future__ import annotations

import argparse
from pathlib import Path

from .command import Command
from .errors import EXIT_OK, UsageError
from .options import DEFAULT_AIRCRAFT, add_aircraft, add_settings, aircraft, settings
from .output import print_json

# Imported at start-up to build the parser (`--version` too): the library is imported by run().


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_aircraft(p)
    p.add_argument("--discriminate", required=True, metavar="EFFECT",
                   help="the effect to tell apart (e.g. unsteady, unsteady_lift, downwash_lag, CLq)")
    p.add_argument("--logs", nargs="+", default=[], metavar="LOG",
                   help="logs whose noise (and maneuvers) the design builds on; default: a stated noise level")
    p.add_argument("--json", action="store_true",
                   help="print the design as one JSON document on stdout (what inspect --design reads)")
    p.add_argument("--out", metavar="FILE",
                   help="write the design as the autopilot's parameter file: FILE.parm (ArduPilot, Mission Planner) "
                        "or FILE.params (PX4, QGroundControl)")
    p.add_argument("--chirp", action="store_true",
                   help="design a chirp only (what the autopilots fly; implied by --out)")
    add_settings(p)


def run(args: argparse.Namespace) -> int:
    import sys

    from ..autopilot_params import px4_params, write_design_params
    from ..design import design_flight

    ac = aircraft(args)
    try:
        d = design_flight(ac, args.discriminate, logs=[Path(p) for p in args.logs], settings=settings(args),
                          aircraft_arg=getattr(args, "aircraft", None) or DEFAULT_AIRCRAFT,
                          kinds=("chirp",) if args.chirp or args.out else ("chirp", "multisine"))
        written = write_design_params(Path(args.out), d.input, ac, d.summary()) if args.out else None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"--out {args.out}: cannot write ({exc.strerror or exc})") from None
    doc = d.to_dict(ac.elevator_throw_rad)
    if doc["px4_params"] is not None:
        doc["px4_params"] = px4_params(d.input, ac.elevator_throw_rad, ac)
    if args.json:
        print_json(doc)
    else:
        print(d.summary())
        print("  simulate it: " + doc["simulate_command"])
        if doc["sysid_params"] is not None:
            print("  ArduPlane (system-ID chirp, mixer pitch): "
                  + ", ".join(f"{k}={v:g}" for k, v in doc["sysid_params"].items()))
            print("  PX4 (fixed-wing autotune sweep): " + ", ".join(f"{k}={v:g}" for k, v in doc["px4_params"].items()))
    if written is not None:
        print(f"wrote {args.out}: " + ", ".join(f"{k}={v:g}" for k, v in written.items()), file=sys.stderr)
    return EXIT_OK


COMMAND = Command(name="design", help="propose the flight that would detect a missing effect",
                  add_arguments=add_arguments, run=run)
