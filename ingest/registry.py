"""Format sniffing and the one factory that opens any supported log.

The format is found from the content (magic bytes), never from the file name; the suffix
only breaks a tie in the error message. Every format is a package of ``ingest/formats/``
whose ``ADAPTER`` satisfies ``LogAdapter`` (``ingest.adapter``), so nothing here knows one
format from another. Adapters (and their upstream libraries) are imported lazily.
"""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path
from typing import Final

from .adapter import LogAdapter, ReadOptions, TopicMap
from .elevator import ElevatorSetup
from .errors import IngestError, UnknownFormat
from .flightlog import Channel, FlightLog, FormatName

#: the formats (each ``formats/<name>/``), in sniffing order: strongest magic first
ADAPTERS: Final[tuple[FormatName, ...]] = ("mcap", "ulog", "dataflash", "tlog")
#: suffix -> format, for `simulate --format` and for messages.
SUFFIXES: Final[dict[str, FormatName]] = {".mcap": "mcap", ".ulg": "ulog", ".bin": "dataflash", ".tlog": "tlog"}
FORMAT_SUFFIX: Final[dict[str, str]] = {"mcap": ".mcap", "ulog": ".ulg", "dataflash": ".bin", "tlog": ".tlog"}
HEAD_BYTES: Final = 64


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
