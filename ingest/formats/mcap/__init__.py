"""MCAP ``.mcap``: the adapter (``ingest.adapter.LogAdapter``).

Modules: ``topics`` (topic names, the user's topic map), ``chunks`` (bounded record and chunk reading),
``decode`` (numpy CDR/JSON and the library decoders), ``read`` (the fast path), ``reference`` (the plain
``iter_decoded_messages`` loop), ``canonical`` (topic map, PX4's table, MAVROS).
"""

from __future__ import annotations

from pathlib import Path
from typing import Final, Literal

from ...adapter import DEFAULT_OPTIONS, ReadOptions
from ...elevator import ElevatorSetup
from ...flightlog import Channel, FlightLog
from . import canonical as _canonical
from . import read as _read
from . import reference as _reference


class McapAdapter:
    """MCAP ``.mcap`` behind the one adapter shape; it uses every field of ``ReadOptions``."""

    name: Final[Literal["mcap"]] = "mcap"

    def __repr__(self) -> str:
        return "<LogAdapter mcap>"

    def sniff(self, head: bytes) -> bool:
        """True when ``head`` (the first bytes of a file) is the MCAP magic (``89 4D 43 41 50 30 0D 0A``)."""
        return _read.sniff(head)

    def read(self, path: str | Path, *, options: ReadOptions | None = None) -> FlightLog:
        """The fast path (``read.read``); uses ``options.topic_map``, ``topics``, ``validate_crcs``,
        ``strict`` and ``max_chunk_bytes``."""
        o = options or DEFAULT_OPTIONS
        return _read.read(path, mapping=o.topic_map, topics=o.topics, validate_crcs=o.validate_crcs, strict=o.strict,
                          max_chunk_bytes=o.max_chunk_bytes)

    def read_reference(self, path: str | Path, *, options: ReadOptions | None = None) -> FlightLog:
        """The plain ``iter_decoded_messages`` loop (``reference.read_reference``); uses
        ``options.topic_map`` and ``topics``."""
        o = options or DEFAULT_OPTIONS
        return _reference.read_reference(path, mapping=o.topic_map, topics=o.topics)

    def canonical(self, log: FlightLog, elevator: ElevatorSetup, *,
                  options: ReadOptions | None = None) -> dict[str, Channel]:
        """Canonical channels (``canonical.canonical``): ``options.topic_map`` is tried first, and
        ``options.required`` must resolve."""
        o = options or DEFAULT_OPTIONS
        return _canonical.canonical(log, elevator, mapping=o.topic_map, required=o.required)

    def sysid_windows(self, log: FlightLog) -> list[tuple[float, float]]:
        """System-ID intervals [s] (``canonical.sysid_windows``)."""
        return _canonical.sysid_windows(log)


ADAPTER: Final = McapAdapter()
