"""`indicial simulate` and `indicial campaign`: synthetic flights written as real log files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from . import progress
from .command import Command
from .errors import EXIT_OK, UsageError
from .options import DEFAULT_AIRCRAFT, parse_band
from .output import count

# Imported at start-up to build the parser (`--version` too): the library is imported by run().
if TYPE_CHECKING:
    from indicial.model import Aircraft


def add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--aircraft", default=DEFAULT_AIRCRAFT, help="preset name or TOML file (default paper-table3)")
    p.add_argument("--maneuver", required=True, choices=["doublet", "3211", "pulse", "chirp", "multisine"],
                   help="the elevator input flown, repeated --repeats times")
    p.add_argument("--format", required=True, choices=["tlog", "bin", "ulg", "mcap"],
                   help="the log format written (tlog MAVLink telemetry, bin DataFlash, ulg PX4 ULog, mcap ROS 2)")
    p.add_argument("--out", required=True, help="log file to write")
    p.add_argument("--seed", type=int, default=0,
                   help="random seed of the turbulence and sensor noise, a whole number >= 0 (default 0)")
    p.add_argument("--repeats", type=int, default=4, help="maneuvers in the log (default 4)")
    p.add_argument("--turbulence", type=float, default=0.5, metavar="SIGMA_W",
                   help="RMS vertical gust velocity [m/s] (default 0.5, light turbulence; 0 for still air)")
    p.add_argument("--effect", action="append", metavar="NAME=VALUE",
                   help="add an effect to the truth (repeatable), e.g. unsteady=1, input_delay=0.04")
    p.add_argument("--encoding", choices=["ros2", "json"], default=None,
                   help="message encoding of an MCAP log: ros2 (CDR, PX4's bridge; default) or json")
    # A designed flight (`indicial design`'s simulate_args): these replace the aircraft-sized defaults.
    p.add_argument("--band", metavar="LO:HI", help="chirp/multisine band [Hz], e.g. 0.3:1.2")
    p.add_argument("--duration", type=float, metavar="S", help="chirp/multisine length [s]")
    p.add_argument("--amplitude", type=float, metavar="DEG", help="peak elevator deflection from trim [deg]")


def designed_inputs(args: argparse.Namespace, aircraft: Aircraft) -> dict[str, object]:
    """InputDesign fields from --band, --duration and --amplitude, each checked (one-line errors)."""
    import math

    out: dict[str, object] = {}
    if args.band is not None:
        lo, hi = parse_band(args.band)  # the one --band parser (identify's, ensemble's, diagnose's)
        if hi > 50:  # simulate's own ceiling on a designed input's band, as before
            raise UsageError(f"--band {args.band}: HI at most 50 Hz for simulate")
        out["band_hz"] = (lo, hi)
    if args.duration is not None:
        if not (math.isfinite(args.duration) and 2.0 <= args.duration <= 600.0):
            raise UsageError(f"--duration {args.duration!r}: a chirp/multisine length in [2, 600] s")
        out["duration_s"] = float(args.duration)
    if args.amplitude is not None:
        throw = math.degrees(aircraft.elevator_throw_rad)
        if not (math.isfinite(args.amplitude) and 0 < args.amplitude <= throw):
            raise UsageError(f"--amplitude {args.amplitude!r}: a peak deflection in (0, {throw:g}] deg "
                             "(the aircraft's elevator throw)")
        out["amplitude"] = math.radians(args.amplitude)
    if out and args.maneuver in ("doublet", "3211", "pulse") and set(out) - {"amplitude"}:
        raise UsageError(f"--band and --duration apply to chirp and multisine maneuvers (got {args.maneuver})")
    return out


def run_simulate(args: argparse.Namespace) -> int:
    from indicial.model import Aircraft
    from indicial.synth import parse_effects, simulate_one

    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: must be a whole number >= 0")
    if args.encoding and args.format != "mcap":
        raise UsageError(f"--encoding {args.encoding}: applies to --format mcap only (got --format {args.format})")
    try:
        effects = parse_effects(args.effect or [])
        ac = Aircraft.load(args.aircraft or DEFAULT_AIRCRAFT)
        inputs = designed_inputs(args, ac)
        fmt = {"bin": "dataflash", "ulg": "ulog"}.get(args.format, args.format)
        with progress.heartbeat("simulate", f"simulating {count(args.repeats, args.maneuver + ' maneuver')}"):
            entry = simulate_one(ac, args.maneuver, fmt,
                                 Path(args.out), seed=args.seed, effects=effects, repeats=args.repeats,
                                 sigma_w=args.turbulence,
                                 options={"encoding": args.encoding} if args.encoding else None, inputs=inputs)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    made = count(len(entry["maneuvers"]), f"{args.maneuver} maneuver")
    print(f"wrote {Path(args.out).parent / entry['file']}: {made}, "
          f"{entry['bytes'] / 1e6:.2f} MB, truth {', '.join(f'{k}={v:g}' for k, v in entry['truth'].items() if v)}",
          file=sys.stderr)
    return EXIT_OK


def add_campaign_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("campaign", help="campaign TOML file")
    p.add_argument("--out", required=True, help="folder for the logs and manifest.json")


def run_campaign(args: argparse.Namespace) -> int:
    from indicial.synth import run_campaign as write_campaign

    try:
        manifest = write_campaign(Path(args.campaign), Path(args.out),
                                  command=f"indicial campaign {args.campaign} --out {args.out}")
    except ValueError as exc:  # the campaign file's checks: one line naming the file, the key and the value
        raise UsageError(str(exc)) from None
    print(f"wrote the campaign's logs and {manifest}", file=sys.stderr)
    return EXIT_OK


SIMULATE = Command(name="simulate", help="write a synthetic flight as a real log file",
                   add_arguments=add_simulate_arguments, run=run_simulate)
CAMPAIGN = Command(name="campaign", help="write the logs of a campaign TOML (many maneuvers over several logs)",
                   add_arguments=add_campaign_arguments, run=run_campaign)
