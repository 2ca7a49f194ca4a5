"""ArduPilot DataFlash ``.bin``: the adapter (``ingest.adapter.LogAdapter``).

Modules: ``layout`` (FMT records), ``walk`` (finding the records), ``read`` (the numpy fast path),
``reference`` (pymavlink's ``recv_match`` loop), ``canonical`` (channels, SIDS/SIDD windows).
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


class DataFlashAdapter:
    """ArduPilot DataFlash ``.bin`` behind the one adapter shape; of the options only ``required`` applies."""

    name: Final[Literal["dataflash"]] = "dataflash"

    def __repr__(self) -> str:
        return "<LogAdapter dataflash>"

    def sniff(self, head: bytes) -> bool:
        """True when ``head`` (the first bytes of a file) starts like a DataFlash log (``A3 95``)."""
        return _read.sniff(head)

    def read(self, path: str | Path, *, options: ReadOptions | None = None) -> FlightLog:
        """The fast path (``read.read``): one record walk, numpy decoding per message type."""
        return _read.read(path)

    def read_reference(self, path: str | Path, *, options: ReadOptions | None = None) -> FlightLog:
        """pymavlink's ``DFReader_binary.recv_match`` loop (``reference.read_reference``)."""
        return _reference.read_reference(path)

    def canonical(self, log: FlightLog, elevator: ElevatorSetup, *,
                  options: ReadOptions | None = None) -> dict[str, Channel]:
        """Canonical channels (``canonical.canonical``); ``options.required`` must resolve."""
        o = options or DEFAULT_OPTIONS
        return _canonical.canonical(log, elevator, required=o.required)

    def sysid_windows(self, log: FlightLog) -> list[tuple[float, float]]:
        """System-ID intervals [s] (``canonical.sysid_windows``)."""
        return _canonical.sysid_windows(log)


ADAPTER: Final = DataFlashAdapter()
