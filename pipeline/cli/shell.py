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
import warnings
from collections.abc import Sequence
from typing import Any, Final, NoReturn

from . import design, diagnose, ensemble, identify, inspect, live, replay, reproduce, simulate
from .command import Command
from .errors import EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, UsageError

#: Every subcommand, in the order ``--help`` lists them.
COMMANDS: Final[tuple[Command, ...]] = (reproduce.COMMAND, simulate.SIMULATE, simulate.CAMPAIGN, inspect.COMMAND,
                                        identify.COMMAND, ensemble.COMMAND, diagnose.COMMAND, design.COMMAND,
                                        live.COMMAND, replay.COMMAND)


class OneLineParser(argparse.ArgumentParser):
    """argparse's usage errors as one line naming the command, the option and the problem (exit 2),
    without the usage block; ``--help`` still prints the whole of it."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (`{self.prog} --help` lists the options)\n")


def build_parser(commands: Sequence[Command] = COMMANDS) -> argparse.ArgumentParser:
    p = OneLineParser(prog="indicial", description="Aerodynamic parameters with honest error bars from "
                                "flight logs, with quasi-steady and unsteady (indicial) aerodynamics.")
    from indicial import __version__

    p.add_argument("--version", action="version", version=f"indicial {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for c in commands:
        c.add_arguments(sub.add_parser(c.name, help=c.help))
    return p


#: What an interrupted command leaves, said instead of a traceback: only the batch keeps work.
INTERRUPTED: Final = {
    "ensemble": "interrupted; finished logs are kept under --out/parts and a rerun skips them",
    "campaign": "interrupted; the logs written so far are kept, manifest.json is not written",
}


def one_line_warnings(command: str) -> None:
    """Python warnings (a reader's UserWarning) as one clean line each on stderr, without source paths.

    They are shown, never raised, whatever filter the caller set: a warning is not a failure.
    Call inside ``warnings.catch_warnings()``, which puts the caller's hooks back.
    """
    warnings.simplefilter("default")

    def show(message: Any, category: type[Warning], filename: str, lineno: int, file: Any = None,
             line: str | None = None) -> None:
        text = " ".join(str(message).split())
        print(f"indicial {command}: warning: {text}", file=file or sys.stderr)

    warnings.showwarning = show


def command_list(commands: Sequence[Command] = COMMANDS) -> str:
    """The commands, one a line with its help, for a missing or unknown command."""
    width = max(len(c.name) for c in commands)
    return "commands:\n" + "\n".join(f"  {c.name:<{width}}  {c.help}" for c in commands)


def no_such_command(argv: Sequence[str], commands: Sequence[Command] = COMMANDS) -> str | None:
    """The one line of error for a missing or unknown command (a near miss gets "did you mean"), or None."""
    import difflib

    if not argv:
        return "a command is needed (`indicial COMMAND --help` for its options)"
    first = argv[0]
    names = [c.name for c in commands]
    if first.startswith("-") or first in names:
        return None  # options (--version, --help) and known commands are argparse's
    if first == "help":
        return "'help' is not a command; `indicial --help` or `indicial COMMAND --help` shows the options"
    near = difflib.get_close_matches(first, names, n=1)
    hint = f"; did you mean {near[0]}?" if near else ""
    return f"unknown command {first!r}{hint}"


#: Options whose value may start with "-" ("--band -1:2", "--window -2:5"): argparse would take the value
#: for an option and answer "expected one argument"; joined as "--band=-1:2", the option's own check answers.
DASH_VALUES: Final = ("--band", "--window", "--fix", "--effect", "--free")


def join_dash_values(argv: Sequence[str]) -> list[str]:
    """``--band -1:2`` as ``--band=-1:2`` (see ``DASH_VALUES``); everything else as given."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else ""
        if a in DASH_VALUES and nxt.startswith("-") and not nxt.startswith("--") and nxt != "-h":
            out.append(f"{a}={nxt}")
            i += 2
            continue
        out.append(a)
        i += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code."""
    argv = join_dash_values(list(sys.argv[1:] if argv is None else argv))
    error = no_such_command(argv)
    if error:
        print(f"indicial: {error}\n{command_list()}", file=sys.stderr)
        return EXIT_USAGE
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return EXIT_OK if exc.code == 0 else EXIT_USAGE
    run = {c.name: c.run for c in COMMANDS}[args.command]
    with warnings.catch_warnings():
        one_line_warnings(args.command)
        return _run(run, args)


def _run(run: Any, args: argparse.Namespace) -> int:
    """One command, its failures turned into exit codes and one line each."""
    from indicial.ingest.errors import IngestError
    from indicial.model.aircraft import AircraftConfigError

    from ..outputs import OutputError

    try:
        return int(run(args))
    except BrokenPipeError:  # the reader (e.g. `| head`) stopped: stop quietly, and say nothing more on stdout
        try:  # the interpreter's last flush would fail again at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):  # stdout is no file (captured in a test)
            pass
        return EXIT_OK
    except (UsageError, IngestError, AircraftConfigError, OutputError, FileNotFoundError, IsADirectoryError) as exc:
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
        print(f"indicial {args.command}: {INTERRUPTED.get(args.command, 'interrupted')}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - the one place that turns a bug into exit code 1
        if os.environ.get("INDICIAL_DEBUG"):
            raise
        print(f"indicial {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(set INDICIAL_DEBUG=1 for a traceback)", file=sys.stderr)
        return EXIT_INTERNAL
