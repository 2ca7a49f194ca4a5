"""Identify every maneuver of a log with both models.

log file -> canonical channels -> common grid -> maneuvers -> Fourier transforms on the
maneuver's own grid (multiples of 1/T inside the band) -> output-error fits at the
maneuver's flight condition.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from indicial.ingest import ElevatorSetup
from indicial.ingest.registry import canonical_channels, open_log, sysid_windows
from indicial.ingest.signals.maneuvers import detect_maneuvers
from indicial.ingest.signals.resample import resample
from indicial.ingest.signals.spectra import auto_band, maneuver_spectra
from indicial.model import PAPER_FOUR, Aircraft, Estimate, FlightCondition, ManeuverData, OutputErrorEstimator

from indicial import __version__

TOOL_VERSION = __version__


@dataclass(frozen=True, kw_only=True)
class IdentifySettings:
    """Choices of the identification, hashed into every result's provenance.

    Parameters
    ----------
    rate_hz : float
        Common grid the channels are resampled to [Hz].
    band_hz : (float, float) or None
        Fixed frequency band [Hz]; None picks it per maneuver from the input power.
    max_band_hz : float
        Upper limit of an automatic band [Hz]: above about 2.5 Hz the autopilots' alpha
        (10-20 Hz) and the short period's response carry little.
    min_record_s : float
        Shortest analysis record [s]: a short pulse input is analysed together with the
        quiet trim after it (up to the next maneuver), so that the Fourier grid 1/T is fine
        enough to resolve the short period.
    models : tuple of str
        Which models to fit.
    free : tuple of str
        Parameters to estimate.
    topic_map : tuple
        Where an MCAP recording keeps channels the presets do not know, as sorted
        ``(canonical, ((key, value), ...))`` pairs (``load_topic_map`` makes it from TOML).
    """

    rate_hz: float = 50.0
    band_hz: tuple[float, float] | None = None
    max_band_hz: float = 2.5
    min_record_s: float = 10.0
    models: tuple[str, ...] = ("steady", "unsteady")
    free: tuple[str, ...] = PAPER_FOUR
    topic_map: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()

    @property
    def topic_map_dict(self) -> dict[str, dict[str, Any]]:
        return {name: dict(items) for name, items in self.topic_map}

    def digest(self, aircraft: Aircraft) -> str:
        """Hash of these settings and the aircraft (provenance and resume key)."""
        doc = {"settings": asdict(self), "aircraft": aircraft.to_dict(), "version": TOOL_VERSION}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass(frozen=True, kw_only=True, eq=False)
class ManeuverResult:
    """One maneuver's identification with every model."""

    index: int
    t_start_s: float
    t_end_s: float
    input: str
    amplitude_rad: float
    flight: Mapping[str, float]
    band_hz: tuple[float, float]
    estimates: Mapping[str, Estimate]
    data: ManeuverData

    def to_dict(self, log: str) -> dict[str, Any]:
        """The JSON record of the CLI contract."""
        return {
            "log": log, "index": self.index, "t_start_s": self.t_start_s, "t_end_s": self.t_end_s,
            "input": self.input, "amplitude_rad": self.amplitude_rad, "flight": dict(self.flight),
            "band_hz": list(self.band_hz),
            "models": {m: {"params": {k: {"value": e.params[k], "std": e.std[k], "std_corrected": e.std_corrected[k]}
                                      for k in e.params},
                           "cost": e.cost, "converged": e.converged, "fit_percent": dict(e.fit_percent),
                           "cifer_cost": e.cifer_cost, "message": e.message}
                       for m, e in self.estimates.items()},
        }


@dataclass(frozen=True, kw_only=True, eq=False)
class LogResult:
    """Everything identified in one log, with provenance."""

    path: str
    sha256: str
    format: str
    maneuvers: tuple[ManeuverResult, ...]
    rejected: tuple[Mapping[str, Any], ...] = ()
    warnings: tuple[str, ...] = ()
    channel_sources: Mapping[str, str] = field(default_factory=dict)


def file_sha256(path: str | Path) -> str:
    """Content hash of a file (streams; never loads it whole)."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def load_topic_map(path: str | Path) -> tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]:
    """A topic-map TOML: one table per canonical channel with ``topic``, ``field`` and ``scale``::

        [q]
        topic = "/my_robot/imu"
        field = "angular_velocity.y"
        scale = -1.0          # FLU to FRD
    """
    import tomllib

    from indicial.ingest.mcap_file import parse_mapping

    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{p}: topic map not found") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{p}: topic map is not valid TOML ({exc})") from None
    try:
        parse_mapping(data)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{p}: {exc}") from None
    return tuple(sorted((k, tuple(sorted(v.items()))) for k, v in data.items()))


def maneuver_grid(duration_s: float, band_hz: tuple[float, float]) -> np.ndarray:
    """Multiples of 1/T inside the band [Hz]: the grid on which the transforms are independent."""
    df = 1.0 / duration_s
    k = np.arange(np.ceil(band_hz[0] / df), np.floor(band_hz[1] / df) + 1)
    return k * df


def identify_log(path: str | Path, aircraft: Aircraft, settings: IdentifySettings | None = None) -> LogResult:
    """Identify every accepted maneuver of one log with the settings' models."""
    settings = settings or IdentifySettings()
    log = open_log(path, topic_map=settings.topic_map_dict)
    elevator = ElevatorSetup(throw_rad=aircraft.elevator_throw_rad, sign=aircraft.elevator_sign)
    chans = canonical_channels(log, elevator, topic_map=settings.topic_map_dict)
    wanted = {k: chans[k] for k in ("alpha", "q", "de", "airspeed", "rho", "altitude", "phi") if k in chans}
    grid = resample(wanted, settings.rate_hz)
    t = grid.time_s
    found = detect_maneuvers(t, grid["de"], grid["q"], airspeed=grid.values.get("airspeed"),
                             phi=grid.values.get("phi"), sysid_windows=tuple(sysid_windows(log)))
    warnings = [f"{i.kind}: {i.message}" for i in log.issues]
    warnings += [f"{k} is {c.source}" for k, c in chans.items() if c.estimated and k in wanted]
    results, rejected = [], []
    found = _extend_records(found, float(t[0]), float(t[-1]), settings.min_record_s)
    for i, m in enumerate(found):
        if not m.accepted:
            rejected.append({"index": i, "t_start_s": m.t_start_s, "t_end_s": m.t_end_s, "input": m.input,
                             "reason": m.reason})
            continue
        res = _identify_maneuver(i, m, t, grid.values, aircraft, settings)
        if isinstance(res, str):
            rejected.append({"index": i, "t_start_s": m.t_start_s, "t_end_s": m.t_end_s, "input": m.input, "reason": res})
        else:
            results.append(res)
    return LogResult(path=str(path), sha256=file_sha256(path), format=log.format, maneuvers=tuple(results),
                     rejected=tuple(rejected), warnings=tuple(warnings),
                     channel_sources={k: c.source for k, c in chans.items()})


#: Quiet trim kept before the input [s]: the trim removal averages the first and last 0.5 s
#: of the record, which must not reach into the input.
LEAD_S = 1.5


def _extend_records(found: Sequence[Any], t_first: float, t_last: float, min_record_s: float) -> list[Any]:
    """Records with quiet trim before the input and, for short inputs, after it (up to the neighbours)."""
    from dataclasses import replace

    out = []
    for i, m in enumerate(found):
        prev_end = found[i - 1].t_end_s if i > 0 else t_first
        nxt = found[i + 1].t_start_s - 0.25 if i + 1 < len(found) else t_last
        start = max(min(m.t_start_s, m.input_start_s - LEAD_S), prev_end, t_first)
        end = min(max(m.t_end_s, start + min_record_s), nxt)
        out.append(replace(m, t_start_s=start, t_end_s=max(end, m.t_end_s)))
    return out


def _identify_maneuver(index: int, m: Any, t: np.ndarray, values: Mapping[str, np.ndarray], aircraft: Aircraft,
                       settings: IdentifySettings) -> ManeuverResult | str:
    sel = (t >= m.t_start_s) & (t <= m.t_end_s)
    if sel.sum() < 20:
        return "too short to identify"
    ts = t[sel]
    spec_full = maneuver_spectra(ts, {"de": values["de"][sel]}, np.linspace(0.02, settings.max_band_hz, 400))
    duration = float(ts[-1] - ts[0])
    if settings.band_hz is not None:
        band = settings.band_hz
    else:
        lo, hi = auto_band(spec_full.freq_hz, spec_full["de"], duration_s=duration)
        band = (max(lo, 2.0 / duration), min(hi, settings.max_band_hz))
    f = maneuver_grid(duration, band)
    if f.size < 2 * len(settings.free):
        return f"band {band[0]:.2f}-{band[1]:.2f} Hz holds only {f.size} frequencies"
    spec = maneuver_spectra(ts, {k: values[k][sel] for k in ("de", "alpha", "q")}, f)
    data = ManeuverData(omega=2 * np.pi * f, de=spec["de"], Y=np.stack([spec["alpha"], spec["q"]]))
    flight = {"airspeed_mps": float(np.mean(values["airspeed"][sel])) if "airspeed" in values else aircraft.flight.airspeed,
              "rho_kgm3": float(np.mean(values["rho"][sel])) if "rho" in values else aircraft.flight.rho,
              "altitude_m": float(np.mean(values["altitude"][sel])) if "altitude" in values else float("nan")}
    ac = aircraft.with_flight(FlightCondition(airspeed=flight["airspeed_mps"], rho=flight["rho_kgm3"]))
    estimates = {mod: OutputErrorEstimator(ac, model=mod, free=settings.free).fit(data)  # type: ignore[arg-type]
                 for mod in settings.models}
    return ManeuverResult(index=index, t_start_s=float(m.t_start_s), t_end_s=float(m.t_end_s), input=m.input,
                          amplitude_rad=float(m.amplitude_rad), flight=flight, band_hz=(float(f[0]), float(f[-1])),
                          estimates=estimates, data=data)


def result_rows(res: LogResult, settings_digest: str) -> list[dict[str, Any]]:
    """One row per maneuver and model, flat, for Parquet."""
    rows = []
    for m in res.maneuvers:
        for model, e in m.estimates.items():
            row: dict[str, Any] = {
                "log": Path(res.path).name, "log_sha256": res.sha256, "format": res.format, "index": m.index,
                "t_start_s": m.t_start_s, "t_end_s": m.t_end_s, "input": m.input, "amplitude_rad": m.amplitude_rad,
                "airspeed_mps": m.flight["airspeed_mps"], "rho_kgm3": m.flight["rho_kgm3"],
                "altitude_m": m.flight["altitude_m"], "band_lo_hz": m.band_hz[0], "band_hi_hz": m.band_hz[1],
                "model": model, "converged": e.converged, "cost": e.cost, "cifer_cost": e.cifer_cost,
                "fit_alpha_pct": e.fit_percent["alpha"], "fit_q_pct": e.fit_percent["q"],
                "tool_version": TOOL_VERSION, "settings_sha": settings_digest,
            }
            for k in e.params:
                row[f"{k}_value"], row[f"{k}_std"], row[f"{k}_std_corrected"] = e.params[k], e.std[k], e.std_corrected[k]
            rows.append(row)
    return rows


def identify_many(paths: Sequence[str | Path], aircraft: Aircraft, settings: IdentifySettings | None = None) -> list[LogResult]:
    """Identify several logs in this process (the batch runner parallelises)."""
    return [identify_log(p, aircraft, settings) for p in paths]
