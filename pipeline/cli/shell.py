"""The parser built from the command table, and ``main``: exit codes and one-line errors.

Exit codes: 0 success; 2 bad usage or unreadable input (one line naming the file and the
reason); 3 a batch finished with some inputs failed (each listed); 1 an internal error.
With ``--json`` stdout carries one JSON document and nothing else; progress and warnings go
to stderr.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
from collections.abc import Sequence
from typing import Final

from . import diagnose, ensemble, identify, inspect, reproduce, simulate
from .command import Command
from .errors import EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, UsageError

#: Every subcommand, in the order ``--help`` lists them.
COMMANDS: Final[tuple[Command, ...]] = (reproduce.COMMAND, simulate.SIMULATE, simulate.CAMPAIGN, inspect.COMMAND,
                                        identify.COMMAND, ensemble.COMMAND, diagnose.COMMAND)


def build_parser(commands: Sequence[Command] = COMMANDS) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="indicial", description="Aerodynamic parameters with honest error bars from "
                                "flight logs, with quasi-steady and unsteady (indicial) aerodynamics.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for c in commands:
        c.add_arguments(sub.add_parser(c.name, help=c.help))
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return EXIT_OK if exc.code == 0 else EXIT_USAGE
    run = {c.name: c.run for c in COMMANDS}[args.command]
    from indicial.ingest.errors import IngestError
    from indicial.model.aircraft import AircraftConfigError

    try:
        return int(run(args))
    except (UsageError, IngestError, AircraftConfigError, FileNotFoundError, IsADirectoryError) as exc:
        print(f"indicial {args.command}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            where = f" writing {exc.filename}" if exc.filename else ""
            print(f"indicial {args.command}: disk full{where}; nothing half-written was left, "
                  "and finished logs are kept for the rerun", file=sys.stderr)
            return EXIT_USAGE
        if os.environ.get("INDICIAL_DEBUG"):
            raise
        print(f"indicial {args.command}: {exc.strerror or exc}{f': {exc.filename}' if exc.filename else ''}",
              file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"indicial {args.command}: interrupted; finished work is kept", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - the one place that turns a bug into exit code 1
        if os.environ.get("INDICIAL_DEBUG"):
            raise
        print(f"indicial {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(set INDICIAL_DEBUG=1 for a traceback)", file=sys.stderr)
        return EXIT_INTERNAL
