"""Format sniffing and the one factory that opens any supported log.

The format is found from the content (magic bytes), never from the file name; the suffix
only breaks a tie in the error message. Every format is a package of ``ingest/formats/``
whose ``ADAPTER`` satisfies ``LogAdapter`` (``ingest.adapter``), so nothing here knows one
format from another. Adapters (and their upstream libraries) are imported lazily.

``find_logs`` finds the logs below folders given (by suffix, or by content for a file without
one) and says which files it did not read (``Skipped``).
"""

from __future__ import annotations

import dataclasses
import importlib
import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from .adapter import LogAdapter, ReadOptions, TopicMap
from .elevator import ElevatorSetup
from .errors import IngestError, UnknownFormat
from .flightlog import Channel, FlightLog, FormatName

#: the formats (each ``formats/<name>/``), in sniffing order: strongest magic first
ADAPTERS: Final[tuple[FormatName, ...]] = ("mcap", "ulog", "dataflash", "tlog")
#: suffix -> format, for `simulate --format` and for messages (the one home of the suffixes).
SUFFIXES: Final[dict[str, FormatName]] = {".bin": "dataflash", ".tlog": "tlog", ".ulg": "ulog", ".mcap": "mcap"}
FORMAT_SUFFIX: Final[dict[str, str]] = {fmt: suffix for suffix, fmt in SUFFIXES.items()}
HEAD_BYTES: Final = 64
#: The suffixes a log in a folder is known by (``find_logs``): the formats' own and ".log", a name
#: ArduPilot's DataFlash logs also carry; a file without one is read by its content.
LOG_SUFFIXES: Final = (*SUFFIXES, ".log")


def adapter(fmt: str) -> LogAdapter:
    """The adapter of a format name."""
    if fmt not in ADAPTERS:
        raise ValueError(f"format={fmt!r}; formats are {', '.join(ADAPTERS)}")
    found: LogAdapter = importlib.import_module(f".formats.{fmt}", __package__).ADAPTER
    return found


def sniff(path: str | Path) -> FormatName:
    """The format of a file from its first bytes; UnknownFormat says why not."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            head = fh.read(HEAD_BYTES)
    except IsADirectoryError:
        raise IngestError(p, "is a directory, not a log file") from None
    except FileNotFoundError:
        raise IngestError(p, "no such file") from None
    except OSError as exc:
        raise IngestError(p, f"cannot be read ({exc.strerror or exc})") from None
    if not head:
        raise UnknownFormat(p, "is empty (0 bytes)")
    for fmt in ADAPTERS:
        if adapter(fmt).sniff(head):
            return fmt
    hint = f" although its name ends in {p.suffix}" if p.suffix.lower() in SUFFIXES else ""
    raise UnknownFormat(p, f"is not a DataFlash, tlog, ULog or MCAP log{hint} "
                           f"(first bytes {head[:8].hex(' ')})")


def _options(options: ReadOptions | None, topic_map: TopicMap | None) -> ReadOptions:
    base = options or ReadOptions()
    return dataclasses.replace(base, topic_map=topic_map) if topic_map is not None else base


def open_log(path: str | Path, *, topic_map: TopicMap | None = None, options: ReadOptions | None = None) -> FlightLog:
    """Read any supported log into a FlightLog (the format found from its content).

    ``topic_map`` (canonical name -> {topic, field, scale}) names where an MCAP recording
    keeps a channel the presets do not know (shorthand for ``options.topic_map``); the other
    formats have fixed message types and ignore it, as each adapter ignores the options it
    has no use for.
    """
    return adapter(sniff(path)).read(path, options=_options(options, topic_map))


def canonical_channels(log: FlightLog, elevator: ElevatorSetup, *, topic_map: TopicMap | None = None,
                       options: ReadOptions | None = None) -> dict[str, Channel]:
    """Canonical channels (SI, with provenance) of a log read by ``open_log``."""
    return adapter(log.format).canonical(log, elevator, options=_options(options, topic_map))


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """System-identification intervals [s] marked in the log (ArduPilot SIDS/SIDD)."""
    return list(adapter(log.format).sysid_windows(log))


@dataclass(frozen=True, kw_only=True)
class Skipped:
    """A file in a folder given that is not read as a log, and why."""

    folder: str  # the folder given
    file: str  # the file, as found below it
    reason: str


#: why a file in a folder with another suffix is not read (a file named by itself is read by its content)
NOT_A_LOG_NAME = (f"not a log format indicial reads by name: {', '.join(LOG_SUFFIXES)}; "
                  "name the file itself to have it read by its content")


def find_logs(paths: Iterable[str | Path], skipped: list[Skipped] | None = None) -> list[Path]:
    """Files given, and log files found below folders given, sorted, unique.

    In a folder a log is known by its suffix or, for a file without one, by its content
    (``sniff``); every other file (hidden ones aside) is appended to ``skipped``
    with the reason, so that the command can say so rather than skip it silently.
    """
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            for q in sorted(q for q in p.rglob("*") if q.is_file() and not q.name.startswith(".")):
                if q.suffix.lower() in LOG_SUFFIXES:
                    found.append(q)
                elif not q.suffix:
                    try:
                        sniff(q)
                        found.append(q)
                    except IngestError as exc:
                        if skipped is not None:
                            skipped.append(Skipped(folder=str(p), file=str(q), reason=exc.reason))
                elif skipped is not None:
                    skipped.append(Skipped(folder=str(p), file=str(q), reason=NOT_A_LOG_NAME))
        else:
            found.append(p)
    seen, out = set(), []
    for p in found:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            out.append(p)
    return out


def skipped_by_folder(skipped: Iterable[Skipped]) -> list[dict[str, Any]]:
    """The skipped files grouped per folder and reason: [{"folder", "reason", "files" (below the folder)}]."""
    groups: dict[tuple[str, str], list[str]] = {}
    for s in skipped:
        rel = os.path.relpath(s.file, s.folder)
        groups.setdefault((s.folder, s.reason), []).append(rel)
    return [{"folder": f, "reason": r, "files": files} for (f, r), files in groups.items()]
