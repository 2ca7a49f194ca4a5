"""`indicial simulate` and `indicial campaign`: synthetic flights written as real log files."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from indicial.model import Aircraft

from .command import Command
from .errors import EXIT_OK, UsageError
from .options import DEFAULT_AIRCRAFT


def add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--aircraft", default=DEFAULT_AIRCRAFT, help="preset name or TOML file (default paper-table3)")
    p.add_argument("--maneuver", required=True, choices=["doublet", "3211", "chirp", "multisine"])
    p.add_argument("--format", required=True, choices=["tlog", "bin", "ulg", "mcap"])
    p.add_argument("--out", required=True, help="log file to write")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=4, help="maneuvers in the log (default 4)")
    p.add_argument("--turbulence", type=float, default=0.5, metavar="SIGMA_W",
                   help="RMS vertical gust velocity [m/s] (default 0.5, light turbulence; 0 for still air)")
    p.add_argument("--effect", action="append", metavar="NAME=VALUE",
                   help="add an effect to the truth (repeatable), e.g. unsteady=1, input_delay=0.04")


def run_simulate(args: argparse.Namespace) -> int:
    from indicial.synth import parse_effects, simulate_one

    try:
        effects = parse_effects(args.effect or [])
        fmt = {"bin": "dataflash", "ulg": "ulog"}.get(args.format, args.format)
        entry = simulate_one(Aircraft.load(args.aircraft or DEFAULT_AIRCRAFT), args.maneuver, fmt, Path(args.out),
                             seed=args.seed, effects=effects, repeats=args.repeats, sigma_w=args.turbulence)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {Path(args.out).parent / entry['file']}: {len(entry['maneuvers'])} {args.maneuver} maneuvers, "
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
