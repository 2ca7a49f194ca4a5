"""The one shape every log format has: ``LogAdapter``, and the options all of them accept.

Each package of ``ingest/formats/`` (dataflash, tlog, ulog, mcap) provides ``ADAPTER``, an
object satisfying ``LogAdapter`` with exactly these signatures, so that the registry and
the callers never ask which format they hold::

    sniff(head)                          -> bool        the magic bytes, never the suffix
    read(path, *, options)               -> FlightLog   the fast path, with damage handling
    read_reference(path, *, options)     -> FlightLog   the upstream library's plain loop
    canonical(log, elevator, *, options) -> {name: Channel}
    sysid_windows(log)                   -> [(t_start_s, t_end_s)]

Format-specific knobs live in one ``ReadOptions``; an adapter ignores the fields it has no
use for (only MCAP has a topic map, only MCAP and ULog can be strict).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal, Protocol, runtime_checkable

from .channels import REQUIRED
from .elevator import ElevatorSetup
from .flightlog import Channel, FlightLog, FormatName

#: canonical name -> {"topic": ..., "field": ..., "scale": ...}, as read from a TOML table
TopicMap = Mapping[str, Mapping[str, Any]]
MAX_CHUNK_BYTES: Final = 1 << 30


@dataclass(frozen=True, kw_only=True)
class ReadOptions:
    """How to read a log and resolve its channels; each adapter uses the fields that apply.

    Parameters
    ----------
    topics : collection of str or "all", optional
        ULog and MCAP: the topics to load instead of the canonical sources' (MCAP also takes
        FlightLog keys; its topic map's topics and the parameter topic are read in any case).
    topic_map : mapping, optional
        MCAP: where a recording keeps a channel the presets do not know,
        ``{canonical: {"topic", "field", "scale"}}``; read, and tried first by ``canonical``.
    strict : bool
        ULog and MCAP: raise DamagedLog on any damage instead of reading what can be read.
    validate_crcs : bool
        MCAP: check chunk CRCs; a chunk that fails is skipped and reported.
    max_chunk_bytes : int
        MCAP: the largest uncompressed chunk accepted [bytes].
    required : tuple of str
        ``canonical``: the channels that must resolve (MissingChannel otherwise).
    """

    topics: Collection[str] | Literal["all"] | None = None
    topic_map: TopicMap | None = None
    strict: bool = False
    validate_crcs: bool = True
    max_chunk_bytes: int = MAX_CHUNK_BYTES
    required: tuple[str, ...] = REQUIRED

    def __post_init__(self) -> None:
        if self.max_chunk_bytes <= 0:
            raise ValueError(f"{self.max_chunk_bytes=} must be a positive number of bytes")
        object.__setattr__(self, "required", tuple(self.required))


#: what ``options=None`` means
DEFAULT_OPTIONS: Final = ReadOptions()


@runtime_checkable
class LogAdapter(Protocol):
    """What every log format provides (module docstring); ``ingest.registry`` picks one."""

    @property
    def name(self) -> FormatName:
        """The format's name (``"dataflash"``, ``"tlog"``, ``"ulog"``, ``"mcap"``)."""
        ...

    def sniff(self, head: bytes) -> bool:
        """True when ``head``, the first bytes of a file, start like this format."""
        ...

    def read(self, path: str | Path, *, options: ReadOptions | None = None) -> FlightLog:
        """The log through the fast path; damage is reported as ``LogIssue`` and one warning."""
        ...

    def read_reference(self, path: str | Path, *, options: ReadOptions | None = None) -> FlightLog:
        """The log through the upstream library's plain loop: the baseline ``read`` is tested against."""
        ...

    def canonical(self, log: FlightLog, elevator: ElevatorSetup, *,
                  options: ReadOptions | None = None) -> dict[str, Channel]:
        """Canonical channels in SI, with provenance; MissingChannel for a required one."""
        ...

    def sysid_windows(self, log: FlightLog) -> list[tuple[float, float]]:
        """System-identification intervals marked in the log [s, vehicle time]."""
        ...
