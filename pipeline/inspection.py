"""What is in a log: its channels with their provenance, and the maneuvers detection finds.

Built from ``extract.extract_log``, as identify is, so that what inspect shows is what
identify analyses. Maneuvers are shown as detected (from just before the input until the
response settled) on a clock that starts at the log's first sample.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np
from indicial.ingest import CANONICAL
from indicial.ingest.signals.resample import Gap
from indicial.model import Aircraft

from .extract import ExtractedLog, extract_log
from .settings import Settings


@dataclass(frozen=True, kw_only=True)
class ChannelSummary:
    """One canonical channel: its native rate [Hz], unit, source and whether it is an estimate."""

    rate_hz: float
    unit: str
    source: str
    estimated: bool

    def to_dict(self) -> dict[str, Any]:
        return {"rate_hz": self.rate_hz, "unit": self.unit, "source": self.source, "estimated": self.estimated}


@dataclass(frozen=True, kw_only=True)
class DetectedManeuver:
    """A maneuver as detection found it ([s] from the log's first sample).

    ``flight`` holds the mean ``airspeed_mps`` [m/s], ``rho_kgm3`` [kg/m^3] and
    ``altitude_m`` [m] over the maneuver, None where the log lacks the channel;
    ``input_start_s``/``input_end_s`` the elevator input inside the window [s];
    ``warnings`` what detection accepted short of the normal (``Maneuver.warnings``).
    """

    t_start_s: float
    t_end_s: float
    input: str
    amplitude_rad: float
    accepted: bool
    reason: str
    flight: Mapping[str, float | None]
    input_start_s: float | None = None
    input_end_s: float | None = None
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"t_start_s": self.t_start_s, "t_end_s": self.t_end_s, "input": self.input,
                "input_start_s": self.input_start_s, "input_end_s": self.input_end_s,
                "amplitude_rad": self.amplitude_rad, "accepted": self.accepted, "reason": self.reason,
                "warnings": list(self.warnings), "flight": dict(self.flight)}


@dataclass(frozen=True, kw_only=True)
class Inspection:
    """The ``inspect --json`` document as an object."""

    file: str
    format: str
    partial: bool
    channels: Mapping[str, ChannelSummary]
    maneuvers: tuple[DetectedManeuver, ...]
    warnings: tuple[str, ...]
    #: each canonical channel the log did not resolve, and why
    missing: Mapping[str, str] = field(default_factory=dict)
    #: each topic (message type, ULog/MCAP topic) of the log: the rate it was sent at [Hz] (``Topic.rate_hz``)
    #: and sample count
    streams: Mapping[str, tuple[float, int]] = field(default_factory=dict)
    #: where t = 0 (the first sample, the origin of every time above) is on the log's own clock [s]
    t0_log_s: float = 0.0

    @property
    def log_clock(self) -> str:
        """The log's own clock, as its format names it (``LOG_CLOCKS``)."""
        return LOG_CLOCKS.get(self.format, ("the log's timestamps", 0.0))[0]

    def clock_text(self) -> str:
        """Where t = 0 is on the log's own clock, in words ("t = 0 is TimeUS 12345678 (12.346 s)")."""
        name, per_s = LOG_CLOCKS.get(self.format, ("the log's timestamps", 0.0))
        count = f" {self.t0_log_s * per_s:.0f}" if per_s else ""
        return (f"t = 0 is {name}{count} ({self.t0_log_s:.3f} s on the log's clock); "
                "--clock log takes --window/--windows times on that clock")

    def __repr__(self) -> str:
        accepted = sum(m.accepted for m in self.maneuvers)
        return (f"Inspection({Path(self.file).name!r}, {self.format}, {len(self.channels)} channels, "
                f"{len(self.maneuvers)} maneuvers ({accepted} accepted), {len(self.warnings)} warnings)")

    def to_dict(self) -> dict[str, Any]:
        return {"file": self.file, "format": self.format, "partial": self.partial,
                "channels": {k: c.to_dict() for k, c in self.channels.items()},
                "missing": dict(self.missing),
                "streams": {k: {"rate_hz": r, "samples": n} for k, (r, n) in self.streams.items()},
                "maneuvers": [m.to_dict() for m in self.maneuvers], "warnings": list(self.warnings),
                "t0_log_s": self.t0_log_s, "log_clock": self.log_clock}


#: Each format's own clock, the one every ``time_s`` is on (``ingest.flightlog``): its field and counts per
#: second (0: no single count). DataFlash TimeUS [us since boot]; a tlog's vehicle messages carry
#: time_boot_ms [ms since boot] (others are placed on it); ULog and the PX4 bridge's MCAP the timestamp [us].
LOG_CLOCKS: Final[Mapping[str, tuple[str, float]]] = {
    "dataflash": ("TimeUS", 1e6), "tlog": ("time_boot_ms", 1e3), "ulog": ("timestamp", 1e6),
    "mcap": ("the messages' timestamp", 0.0)}


def inspect_log(path: str | Path, aircraft: Aircraft, settings: Settings | None = None) -> Inspection:
    """Channels, detected maneuvers and warnings of one log; a log lacking alpha, q or de is still listed."""
    return inspection(extract_log(path, aircraft, settings, require=False, digest=False), str(path))


def inspection(ext: ExtractedLog, file: str) -> Inspection:
    grid, t0 = ext.grid, ext.t0_s

    def mean(channel: str, sel: np.ndarray) -> float | None:
        return float(grid[channel][sel].mean()) if channel in grid.values and sel.any() else None

    maneuvers = []
    for r in ext.records:
        m = r.detected
        sel = (grid.time_s >= m.t_start_s) & (grid.time_s <= m.t_end_s)
        maneuvers.append(DetectedManeuver(
            t_start_s=m.t_start_s - t0, t_end_s=m.t_end_s - t0, input=m.input, amplitude_rad=m.amplitude_rad,
            accepted=m.accepted, reason=m.reason,
            input_start_s=None if m.input_start_s is None else m.input_start_s - t0,
            input_end_s=None if m.input_end_s is None else m.input_end_s - t0, warnings=m.warnings,
            flight={"airspeed_mps": mean("airspeed", sel), "rho_kgm3": mean("rho", sel),
                    "altitude_m": mean("altitude", sel)}))
    warnings = list(ext.issues) + list(ext.checks)
    warnings += [f"{k} is {c.source}" for k, c in ext.channels.items() if c.estimated]
    warnings += gap_summary(grid.gaps, t0)
    missing = {k: ext.missing.get(k, "no source in this log") for k in CANONICAL if k not in ext.channels}
    if ext.missing:
        warnings.append(f"no {', '.join(ext.missing)}: no maneuver can be identified in this log")
    channels = {k: ChannelSummary(rate_hz=round(c.rate_hz, 2), unit=c.unit, source=c.source, estimated=c.estimated)
                for k, c in ext.channels.items()}
    return Inspection(file=file, format=ext.format, partial=ext.partial, channels=channels,
                      maneuvers=tuple(maneuvers), warnings=tuple(warnings), missing=missing,
                      streams=dict(ext.streams), t0_log_s=t0)


def gap_summary(gaps: Sequence[Gap], t0: float) -> list[str]:
    """One line per channel: its gap, or how many there were, the longest and the time missing in all
    (a stream that drops a sample every second must not print a warning for each) [s from t0]."""
    lines = []
    for channel in dict.fromkeys(g.channel for g in gaps):
        mine = [g for g in gaps if g.channel == channel]
        longest = max(mine, key=lambda g: g.t1_s - g.t0_s)
        if len(mine) == 1:
            lines.append(f"gap in {channel} from {longest.t0_s - t0:.2f} s to {longest.t1_s - t0:.2f} s")
            continue
        total = sum(g.t1_s - g.t0_s for g in mine)
        lines.append(f"{len(mine)} gaps in {channel}, the longest {longest.t1_s - longest.t0_s:.2f} s "
                     f"(from {longest.t0_s - t0:.2f} s), {total:.2f} s in all")
    return lines
