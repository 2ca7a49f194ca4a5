"""The one log type: per-topic numpy columns, each topic on its own time base.

``FlightLog`` is what every adapter's ``read`` returns. It is deliberately format-neutral: a
topic is a message type (DataFlash ``IMU``, MAVLink ``ATTITUDE``, ULog ``vehicle_attitude``, an
MCAP topic), its columns are the fields in the units the log stores them, and ``time_s`` is the
vehicle's own clock in seconds. Resolution to canonical ``Channel``s (SI units, provenance) is a
separate step, the adapter's ``canonical`` (``indicial.ingest.canonical_channels`` for any log).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

Float1D = npt.NDArray[np.float64]
FormatName = Literal["dataflash", "tlog", "ulog", "mcap"]


def frozen_array(a: npt.ArrayLike, dtype: type = np.float64) -> npt.NDArray:
    """A read-only copy of ``a`` as ``dtype``, for the arrays of frozen dataclasses."""
    # Always a copy: the caller's array stays theirs. A signalling NaN in a damaged log's
    # float32 column must not raise "invalid value" while being widened.
    with np.errstate(invalid="ignore"):
        arr: npt.NDArray = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, kw_only=True)
class Topic:
    """One message type: a time base and named columns of equal length.

    Parameters
    ----------
    time_s : (n,) array
        Vehicle time of each sample [s], non-decreasing.
    columns : mapping of str to (n,) arrays
        Field values in the units the log stores them (see the adapter).
    """

    time_s: Float1D
    columns: Mapping[str, npt.NDArray]

    def __repr__(self) -> str:  # columns of arrays would fill a notebook cell
        return f"Topic({len(self.time_s)} samples; {', '.join(self.columns)})"

    def __post_init__(self) -> None:
        t = frozen_array(self.time_s)
        cols = {k: frozen_array(v, np.asarray(v).dtype.type if np.asarray(v).dtype.kind in "iub" else np.float64)
                for k, v in self.columns.items()}
        for k, v in cols.items():
            if v.shape != t.shape:
                raise ValueError(f"column {k!r} has shape {v.shape}, time_s has {t.shape}")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "columns", MappingProxyType(cols))

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    @cached_property
    def rate_hz(self) -> float:
        """Sample rate [Hz]; 0 for fewer than two samples (``sample_rate_hz``). Computed once: the
        arrays are read-only, and a command asks a topic or channel for it several times."""
        return sample_rate_hz(self.time_s)


#: ``sample_rate_hz``: intervals this many times the mean interval are gaps, not samples' spacing.
_GAP_INTERVALS: Final = 5.0
#: ``sample_rate_hz``: a median interval this far below the mean one means samples arrive in bursts.
_BURST_RATIO: Final = 1.5


def sample_rate_hz(time_s: npt.ArrayLike) -> float:
    """The rate a stream was sent at [Hz]; 0 for fewer than two distinct samples.

    The median interval, which a dropped sample or a gap does not move, unless the samples
    arrive in bursts: times stamped on receipt (a tlog's, for messages without a clock of
    their own) bunch a telemetry radio's packets together, and the median interval is then
    that of a burst (4 Hz messages read as 111 Hz). A median interval well below the mean
    gives that away; the rate is then the samples per span, over the span without its gaps
    (intervals over ``_GAP_INTERVALS`` mean intervals).
    """
    t = np.asarray(time_s, dtype=np.float64)
    if t.size > 1 and not bool(np.all(t[1:] >= t[:-1])):  # a stream's stamps are in order already: no sort
        t = np.sort(t)
    dt = np.diff(t[np.isfinite(t)])
    dt = dt[dt > 0]
    if not dt.size:
        return 0.0
    median = float(np.median(dt))
    spacing = dt[dt <= _GAP_INTERVALS * float(np.mean(dt))]
    mean = float(np.mean(spacing)) if spacing.size else median
    return float(1.0 / mean) if mean > _BURST_RATIO * median else float(1.0 / median)


@dataclass(frozen=True, kw_only=True)
class LogIssue:
    """Something wrong with a log that did not stop it being read."""

    kind: str  # "truncated", "corrupt", "gap", "clock_jump", "unknown_message", ...
    message: str
    offset: int | None = None  # byte offset where it was found, when known


@dataclass(frozen=True, kw_only=True)
class FlightLog:
    """A parsed log: topics on their own time bases, parameters, text messages, issues.

    Parameters
    ----------
    format : {"dataflash", "tlog", "ulog", "mcap"}
        Which adapter read it.
    source : str
        The path it was read from.
    topics : mapping of str to Topic
        Keyed by message type / topic name as the log names it (instances of a
        multi-instance message get ``NAME[i]``, e.g. ``IMU[1]``).
    params : mapping of str to float
        The autopilot parameters in force at the start of the log.
    messages : tuple of (time_s, text)
        Text messages (STATUSTEXT, MSG, logged strings).
    issues : tuple of LogIssue
        Damage or oddities found while reading; empty for a clean log.
    partial : bool
        True when only part of the file could be read (truncated or corrupt tail).
    """

    format: FormatName
    source: str
    topics: Mapping[str, Topic]
    params: Mapping[str, float] = field(default_factory=dict)
    messages: tuple[tuple[float, str], ...] = ()
    issues: tuple[LogIssue, ...] = ()
    partial: bool = False

    def __repr__(self) -> str:
        state = ", partial" if self.partial else ""
        return (f"FlightLog({self.format} {self.source!r}{state}; {len(self.topics)} topics, "
                f"{len(self.params)} params, {len(self.issues)} issues)")

    def __post_init__(self) -> None:
        object.__setattr__(self, "topics", MappingProxyType(dict(self.topics)))
        object.__setattr__(self, "params", MappingProxyType({k: float(v) for k, v in self.params.items()}))
        object.__setattr__(self, "messages", tuple(self.messages))
        object.__setattr__(self, "issues", tuple(self.issues))

    def topic(self, name: str) -> Topic:
        """The topic called ``name``; KeyError lists the topics that exist."""
        try:
            return self.topics[name]
        except KeyError:
            raise KeyError(f"{self.source}: no topic {name!r}; topics: {', '.join(sorted(self.topics))}") from None


@dataclass(frozen=True, kw_only=True)
class Channel:
    """A canonical channel resolved from a log: SI values on their own time base.

    Parameters
    ----------
    name : str
        Canonical name (see ``ingest.channels.CANONICAL``).
    time_s : (n,) array
        Vehicle time [s].
    values : (n,) array
        Values in the canonical SI unit.
    unit : str
        The SI unit, for the record.
    source : str
        Where it came from, e.g. ``"IMU.GyrY"`` or ``"AOA.AOA (autopilot estimate)"``.
    estimated : bool
        True when the channel is an estimate or derived rather than measured (ArduPilot's
        AOA, alpha derived from attitude and velocity, ISA density).
    """

    name: str
    time_s: Float1D
    values: Float1D
    unit: str
    source: str
    estimated: bool = False

    def __repr__(self) -> str:
        est = ", estimated" if self.estimated else ""
        return f"Channel({self.name} [{self.unit}], {len(self.time_s)} samples from {self.source}{est})"

    def __post_init__(self) -> None:
        t, v = frozen_array(self.time_s), frozen_array(self.values)
        if t.shape != v.shape:
            raise ValueError(f"channel {self.name!r}: time_s {t.shape} and values {v.shape} differ")
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "values", v)

    @cached_property
    def rate_hz(self) -> float:
        """Sample rate [Hz], as ``Topic.rate_hz`` (computed once)."""
        return sample_rate_hz(self.time_s)
