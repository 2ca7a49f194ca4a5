"""Format sniffing and the one factory that opens any supported log.

The format is found from the content (magic bytes), never from the file name; the suffix
only breaks a tie in the error message. Each adapter module provides ``sniff(head)``,
``read(path)``, ``read_reference(path)``, ``write(flight, path)``, ``canonical(log, elevator)``
and ``sysid_windows(log)``; adapters (and their upstream libraries) are imported lazily.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Final

from .errors import IngestError, UnknownFormat
from .flightlog import Channel, FlightLog, FormatName
from .truth import ElevatorSetup, SimulatedFlight

#: format name -> adapter module; order is the sniffing order (strongest magic first).
ADAPTERS: Final[dict[str, str]] = {
    "mcap": "indicial.ingest.mcap_file",
    "ulog": "indicial.ingest.ulog",
    "dataflash": "indicial.ingest.dataflash",
    "tlog": "indicial.ingest.tlog",
}
#: suffix -> format, for `simulate --format` and for messages.
SUFFIXES: Final[dict[str, str]] = {".mcap": "mcap", ".ulg": "ulog", ".bin": "dataflash", ".tlog": "tlog"}
FORMAT_SUFFIX: Final[dict[str, str]] = {"mcap": ".mcap", "ulog": ".ulg", "dataflash": ".bin", "tlog": ".tlog"}
HEAD_BYTES: Final = 64


def adapter(fmt: str) -> ModuleType:
    """The adapter module of a format name."""
    try:
        return importlib.import_module(ADAPTERS[fmt])
    except KeyError:
        raise ValueError(f"format={fmt!r}; formats are {', '.join(ADAPTERS)}") from None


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
            return fmt  # type: ignore[return-value]
    hint = f" although its name ends in {p.suffix}" if p.suffix.lower() in SUFFIXES else ""
    raise UnknownFormat(p, f"is not a DataFlash, tlog, ULog or MCAP log{hint} "
                           f"(first bytes {head[:8].hex(' ')})")


TopicMap = Mapping[str, Mapping[str, object]]


def open_log(path: str | Path, *, topic_map: TopicMap | None = None) -> FlightLog:
    """Read any supported log into a FlightLog (the format found from its content).

    ``topic_map`` (canonical name -> {topic, field, scale}) names where an MCAP recording
    keeps a channel the presets do not know; the other formats have fixed message types and
    ignore it.
    """
    fmt = sniff(path)
    if fmt == "mcap" and topic_map:
        return adapter(fmt).read(path, mapping=topic_map)
    return adapter(fmt).read(path)


def canonical_channels(log: FlightLog, elevator: ElevatorSetup, *, topic_map: TopicMap | None = None) -> dict[str, Channel]:
    """Canonical channels (SI, with provenance) of a log read by ``open_log``."""
    if log.format == "mcap" and topic_map:
        return adapter(log.format).canonical(log, elevator, mapping=topic_map)
    return adapter(log.format).canonical(log, elevator)


def sysid_windows(log: FlightLog) -> list[tuple[float, float]]:
    """System-identification intervals [s] marked in the log (ArduPilot SIDS/SIDD)."""
    return list(adapter(log.format).sysid_windows(log))


def write_log(flight: SimulatedFlight, path: str | Path, fmt: str | None = None, **options: object) -> Path:
    """Write a simulated flight in ``fmt`` (default: from the suffix of ``path``), with writer options."""
    p = Path(path)
    fmt = fmt or SUFFIXES.get(p.suffix.lower())
    if fmt is None:
        raise ValueError(f"cannot tell the format of {p}; give fmt (one of {', '.join(ADAPTERS)}) "
                         f"or a suffix of {', '.join(SUFFIXES)}")
    adapter(fmt).write(flight, p, **options)
    return p
