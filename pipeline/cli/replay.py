"""`indicial replay`: send a log as a MAVLink stream at its own pace times X, answering like an autopilot."""

from __future__ import annotations

import argparse
import sys

from .command import Command
from .errors import EXIT_INTERRUPTED, EXIT_OK, UsageError
from .options import add_aircraft, aircraft

# Imported at start-up to build the parser (`--version` too): the library is imported by run().


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", help="any log indicial reads (tlog, DataFlash, ULog, MCAP)")
    p.add_argument("--to", required=True, metavar="CONNECTION",
                   help="pymavlink connection string to send to (udpout:127.0.0.1:14550, tcp:HOST:PORT, a serial port)")
    p.add_argument("--speed", type=float, default=1.0, metavar="X", help="the log's pace times X (default 1)")
    p.add_argument("--loop", action="store_true",
                   help="start again at the end, the vehicle clock moved on (one long flight), until Ctrl-C")
    add_aircraft(p, help="preset or TOML file: the elevator's throw for a non-tlog log's PWM (default paper-table3)")
    spoil = p.add_argument_group("spoiling the stream (tests)")
    spoil.add_argument("--drop", type=float, default=0.0, metavar="P", help="drop this share of the packets at random")
    spoil.add_argument("--reorder", type=float, default=0.0, metavar="P",
                       help="send this share of the packets after their successor")
    spoil.add_argument("--stop-after", type=float, default=None, metavar="S",
                       help="stop after S seconds of the log's time (a stream that stops)")
    spoil.add_argument("--max-wall", type=float, default=None, metavar="S", help="stop after S seconds of wall time")
    spoil.add_argument("--seed", type=int, default=0, help="seed of --drop and --reorder (default 0)")


def run(args: argparse.Namespace) -> int:
    from ..replay import ReplayOptions, replay_log

    try:
        opts = ReplayOptions(speed=args.speed, loop=args.loop, drop=args.drop, reorder=args.reorder,
                             stop_after_s=args.stop_after, seed=args.seed, max_wall_s=args.max_wall)
    except ValueError as exc:
        raise UsageError(str(exc)) from None

    def started(rec: object) -> None:
        r = rec  # a replay_packets.Recording
        print(f"indicial replay: sending {args.log} ({getattr(r, 'format', '?')}, {len(getattr(r, 'packets', ()))} "
              f"packets, {getattr(r, 'duration_s', 0.0):.1f} s) to {args.to} at {args.speed:g}x"
              f"{' in a loop' if args.loop else ''}", file=sys.stderr, flush=True)

    try:
        res = replay_log(args.log, args.to, opts, on_start=started, aircraft=aircraft(args))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print(f"indicial replay: {res.summary()}", file=sys.stderr)
    return EXIT_INTERRUPTED if res.stopped == "interrupted" else EXIT_OK


COMMAND = Command(name="replay", help="send a log as a MAVLink stream (to test and show `live`)",
                  add_arguments=add_arguments, run=run)
