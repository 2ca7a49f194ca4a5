"""The `indicial` command line: thin subcommands over pure functions.

Exit codes: 0 success; 2 bad usage or unreadable input (one line naming the file and the
reason); 3 a batch finished with some inputs failed (each listed); 1 an internal error.
With ``--json`` stdout carries one JSON document and nothing else; progress and warnings go
to stderr.
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_INTERNAL, EXIT_USAGE, EXIT_PARTIAL = 0, 1, 2, 3


class UsageError(Exception):
    """Bad usage or unreadable input: printed as one line, exit code 2."""


def _print_json(doc: Any) -> None:
    sys.stdout.write(json.dumps(doc, indent=2, default=_jsonable) + "\n")


def _jsonable(x: Any) -> Any:
    import numpy as np

    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def cmd_reproduce(args: argparse.Namespace) -> int:
    from . import reproduce

    out = Path(args.out) if args.out else Path("out")
    if args.what == "fig2":
        png, csv_path = reproduce.fig2(out)
        if args.json:
            _print_json({"figure": str(png), "csv": str(csv_path)})
        else:
            print(f"Fig. 2 written: {png} (numbers in {csv_path})")
        return EXIT_OK
    doc = reproduce.table(args.what.removeprefix("table"))
    if args.out:
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{args.what}.json").write_text(json.dumps(doc, indent=2, default=_jsonable))
    if args.json:
        _print_json(doc)
    else:
        print(reproduce.format_table(doc))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="indicial", description="Aerodynamic parameters with honest error bars from "
                                "flight logs, with quasi-steady and unsteady (indicial) aerodynamics.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    r = sub.add_parser("reproduce", help="the paper's Fig. 2, Table 2 and Table 4")
    r.add_argument("what", choices=["fig2", "table2", "table4"])
    r.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    r.add_argument("--out", help="directory for figures and files (default ./out for fig2)")
    r.set_defaults(func=cmd_reproduce)
    for register in _EXTRA_COMMANDS:
        register(sub)
    return p


#: Other modules add their subcommands here (keeps this file free of their imports).
_EXTRA_COMMANDS: list[Callable[[Any], None]] = []


def _register_optional() -> None:
    from . import commands

    _EXTRA_COMMANDS.extend(commands.REGISTRARS)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    if not _EXTRA_COMMANDS:
        _register_optional()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return EXIT_OK if exc.code == 0 else EXIT_USAGE
    from indicial.ingest.errors import IngestError
    from indicial.model.aircraft import AircraftConfigError

    try:
        return int(args.func(args))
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
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place that turns a bug into exit code 1
        if os.environ.get("INDICIAL_DEBUG"):
            raise
        print(f"indicial {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(set INDICIAL_DEBUG=1 for a traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
