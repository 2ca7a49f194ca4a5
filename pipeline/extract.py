"""From a log file to its maneuver records: the one front end of inspect, identify, ensemble and diagnose.

log file -> canonical channels -> common grid -> detected maneuvers -> analysis records
(each widened into the quiet trim before the input and, for short inputs, after it) with
the record's samples, ready for the Fourier transforms.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import cast

import numpy as np
from indicial.ingest import REQUIRED, Channel, ElevatorSetup, FlightLog, IngestError, MissingChannel, ReadOptions
from indicial.ingest.registry import canonical_channels, open_log, sysid_windows
from indicial.ingest.signals import DetectionOptions, Maneuver, classify_input, detect_maneuvers, resample
from indicial.ingest.signals.classify import InputKind
from indicial.ingest.signals.resample import Resampled, usable_samples
from indicial.ingest.signals.steps import Step, find_steps
from indicial.ingest.signals.vetting import split_reasons
from indicial.model import Aircraft
from indicial.model.derived import derive
from indicial.model.response import full_parameters

from .record_spans import filled_masks, filled_warning, record_cuts, record_spans
from .settings import Settings, SettingsLogError
from .usable import (
    RATE_PER_BAND_TOP,
    RATE_SLACK,
    drop_slow_outputs,
    slow_streams,
    usable_channels,
    usable_windows,
)
from .windows import HandWindow, check_inside, windows_for

#: Channels brought onto the common grid; the others are listed by inspect but not used.
GRID_CHANNELS = ("alpha", "q", "de", "airspeed", "rho", "altitude", "phi", "nz")
#: Fewest grid samples ``detect_maneuvers`` takes.
MIN_DETECT_SAMPLES = 8


def file_sha256(path: str | Path) -> str:
    """Content hash of a file (streams; never loads it whole)."""
    import hashlib

    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass(frozen=True, kw_only=True, eq=False)
class ManeuverRecord:
    """One detected maneuver and the analysis record around it.

    Parameters
    ----------
    index : int
        Position among the log's detected maneuvers (rejected ones counted).
    detected : ingest.signals.Maneuver
        As detection found it: from just before the input until the response settled (on the
        log's own clock).
    t_start_s, t_end_s : float
        The analysis record [s from the log's first sample, the clock ``inspect`` prints]:
        ``RecordOptions.lead_s`` of quiet trim before the input, then the log's data until the
        next maneuver, a gap in alpha, q or de, or ``max_record_s`` (``record_spans``).
    time_s : (n,) array
        The record's samples on the common grid [s, the log's clock; ``time_s[0]`` is
        ``t_start_s`` on the clock from the log's first sample].
    values : mapping of str to (n,) arrays
        The grid channels over the record, in their SI units.
    warnings : tuple of str
        What the results must carry about this maneuver: the vetting reasons that
        ``force`` overruled (``kept by force: ...``).
    by_hand : bool
        Whether the maneuver is a hand window (``pipeline.windows``) rather than detected.
    filled : mapping of str to (n,) bool arrays
        Per channel, the samples the resampler bridged across a gap (a straight line, not data).
    steps : tuple of ingest.signals.steps.Step
        The held elevator's steps inside the record, found on its own samples (``find_steps``; times
        on ``time_s``'s clock): each known to within half its sample interval, which the fit refines.
    """

    index: int
    detected: Maneuver
    t_start_s: float
    t_end_s: float
    time_s: np.ndarray = field(repr=False)
    values: Mapping[str, np.ndarray] = field(repr=False)
    warnings: tuple[str, ...] = ()
    by_hand: bool = False
    filled: Mapping[str, np.ndarray] = field(default_factory=lambda: MappingProxyType({}), repr=False)
    steps: tuple[Step, ...] = field(default=(), repr=False)

    def __repr__(self) -> str:
        state = "accepted" if self.accepted else f"rejected: {self.reason}"
        return (f"ManeuverRecord(#{self.index} {self.input}, {self.t_start_s:.2f}-{self.t_end_s:.2f} s, "
                f"{self.time_s.size} samples, {state})")

    @property
    def input(self) -> str:
        return self.detected.input

    @property
    def accepted(self) -> bool:
        return self.detected.accepted

    @property
    def reason(self) -> str:
        return self.detected.reason

    @property
    def amplitude_rad(self) -> float:
        return float(self.detected.amplitude_rad)

    @property
    def filled_fraction(self) -> float:
        """Share of the record's samples bridged across a gap in alpha, q or de [-]."""
        masks = [self.filled[k] for k in REQUIRED if k in self.filled]
        return float(np.mean(np.logical_or.reduce(masks))) if masks and self.time_s.size else 0.0

    def mean(self, channel: str) -> float | None:
        """Mean of a channel over the record's measured samples, the bridged ones left out (None when
        the log lacks it or has no sample here) [its SI unit]: a straight line drawn across a gap is
        not an airspeed."""
        v = self.values.get(channel)
        if v is None:
            return None
        mask = self.filled.get(channel)
        v = v[~mask] if mask is not None else v
        v = v[np.isfinite(v)]
        return float(np.mean(v)) if v.size else None


@dataclass(frozen=True, kw_only=True, eq=False)
class ExtractedLog:
    """A log's canonical channels, common grid and maneuver records.

    Parameters
    ----------
    path, sha256, format : str
        The file, its content hash (empty from ``extract_log(..., digest=False)``) and its format.
    partial : bool
        Whether the log was cut short (the adapter read what it could).
    channels : mapping of str to Channel
        Every canonical channel found, with its provenance.
    grid : Resampled
        ``GRID_CHANNELS`` (those present) on the common grid.
    records : tuple of ManeuverRecord
        Every detected maneuver in time order, rejected ones included.
    issues : tuple of str
        The adapter's notes about the log (``kind: message``).
    checks : tuple of str
        What was left out or cut so that the log could be used (``pipeline.usable``).
    missing : mapping of str to str
        Each required channel (alpha, q, de) that did not resolve, and why; only ever
        non-empty from ``extract_log(..., require=False)``.
    t0_s : float
        First usable sample of any channel [s, grid clock]: inspect's time origin.
    clock_origin_s : float
        Whole seconds the grid's clock lags the log's (``grid, records, t0_s`` are on the log's clock
        less this; ``channels`` on the log's own): 0 unless the log's stamps are far from zero
        (``clock_origin``: an epoch, 2^63 ns), where float64 could not hold a uniform grid.
    streams : mapping of str to (float, int)
        Each topic of the log: the rate it was sent at [Hz] (0 with fewer than two samples) and
        sample count.
    """

    path: str
    sha256: str
    format: str
    partial: bool
    channels: Mapping[str, Channel] = field(repr=False)
    grid: Resampled = field(repr=False)
    records: tuple[ManeuverRecord, ...]
    issues: tuple[str, ...] = ()
    checks: tuple[str, ...] = ()
    missing: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))
    t0_s: float = 0.0
    clock_origin_s: float = 0.0
    streams: Mapping[str, tuple[float, int]] = field(default_factory=lambda: MappingProxyType({}))

    def __repr__(self) -> str:
        accepted = sum(r.accepted for r in self.records)
        return (f"ExtractedLog({Path(self.path).name!r}, {self.format}, {len(self.channels)} channels, "
                f"{len(self.records)} maneuvers ({accepted} accepted), {len(self.issues)} issues)")

    @property
    def warnings(self) -> tuple[str, ...]:
        """The log's issues, what was left out, and the grid channels that are estimates rather than measurements."""
        return self.issues + self.checks + tuple(f"{k} is {c.source}" for k, c in self.channels.items()
                                                 if c.estimated and k in self.grid.values)


def _empty_grid(rate_hz: float) -> Resampled:
    return Resampled(time_s=np.zeros(0), values={}, sources={}, rate_hz=rate_hz)


def _why_missing(log: FlightLog, elevator: ElevatorSetup, name: str, settings: Settings) -> str:
    """The adapter's own reason why required channel ``name`` did not resolve."""
    try:
        canonical_channels(log, elevator, topic_map=settings.topic_map_dict, options=ReadOptions(required=(name,)))
    except MissingChannel as exc:
        return exc.reason
    return "no source"  # pragma: no cover - it resolved a moment ago with required=()


def stream_rates(log: FlightLog) -> dict[str, tuple[float, int]]:
    """Each topic of the log: the rate it was sent at [Hz] (``Topic.rate_hz``; 0 with fewer than two
    samples) and its sample count."""
    return {name: (round(topic.rate_hz, 2), int(topic.time_s.size)) for name, topic in sorted(log.topics.items())}


#: Detection's durations in seconds (``DetectionOptions``) hold as given up to this short period [s]:
#: they were set on aircraft whose periods run to 1.56 s (paper-table3). A slower aircraft stretches
#: them by its period over this one; a faster one keeps them (the sampling, not the dynamics, bounds
#: them there).
DETECTION_PERIOD_S = 1.6


def short_period_hz(aircraft: Aircraft) -> float:
    """The aircraft's short-period natural frequency [Hz] from its file's nominal (quasi-steady)
    derivatives: sqrt(|det A|) of the two-state system, defined for real roots too."""
    d = derive(aircraft, "steady", full_parameters(aircraft, "steady"), (), np.zeros((0, 0)), np.zeros((0, 0)))
    return float(np.sqrt(abs(np.linalg.det(d.A)))) / (2.0 * np.pi)


def detection_for(aircraft: Aircraft, settings: Settings) -> tuple[DetectionOptions, str]:
    """Detection's options for this aircraft, and what was changed (empty when nothing)."""
    opts = settings.detection
    f_sp = short_period_hz(aircraft)
    if not opts.scale_to_aircraft or not (np.isfinite(f_sp) and f_sp > 0):  # no short period to scale by
        return opts, ""
    period = 1.0 / f_sp
    if period <= DETECTION_PERIOD_S:
        return opts, ""
    factor = period / DETECTION_PERIOD_S
    return opts.slowed(factor), (f"detection's durations stretched {factor:.2g}x for {aircraft.name}'s "
                                 f"{period:.2g} s short period ([detection] scale_to_aircraft)")


#: Below this many seconds a clock is used as it is: float64 spaces its stamps at most 2.3e-10 s
#: apart there, under 1e-6 of a step of any grid up to 4 kHz (the uniformity the detector checks).
CLOCK_AS_IS_S = 2.0**20


def clock_origin(t: float) -> float:
    """Whole seconds to subtract from a clock reading ``t`` [s] so that a grid starting there stays
    uniform: 0 for a clock near zero (``CLOCK_AS_IS_S``), else ``floor(t)``. The subtraction is exact
    for every stamp within a factor two of ``t`` (Sterbenz), so the samples keep every bit they had."""
    return float(np.floor(t)) if np.isfinite(t) and abs(t) >= CLOCK_AS_IS_S else 0.0


def _shifted(ch: Channel, origin: float) -> Channel:
    return ch if origin == 0.0 else replace(ch, time_s=np.asarray(ch.time_s, dtype=np.float64) - origin)


def _first_sample(chans: Mapping[str, Channel]) -> float:
    firsts = [float(t[0]) for t in (usable_samples(c)[0] for c in chans.values()) if t.size]
    return min(firsts) if firsts else 0.0


def _hand_maneuvers(t: np.ndarray, grid: Resampled, windows: Sequence[HandWindow], t0: float,
                    settings: Settings, *, origin: float = 0.0) -> tuple[tuple[Maneuver, ...], tuple[Maneuver, ...]]:
    """The hand windows as detection vets them: each given to ``detect_maneuvers`` as a marked input
    window (the way a log's SYSID markers are), the activity it finds elsewhere dropped.

    Detection types a marked window as a chirp; the window's own type is its label or,
    without one, ``classify_input`` of the elevator about its trim: the median over the
    window widened by half detection's trim window on each side (mostly trim, as detection's
    running median is; the median of an input alone is not its trim, e.g. for a 3-2-1-1).
    Returns the windows' maneuvers and the activity found elsewhere, which no record may reach into.
    """
    marks = [(a - origin, b - origin) for a, b in (w.on_log_clock(t0) for w in windows)]  # on the grid's clock
    found = detect_maneuvers(t, grid["de"], grid["q"], airspeed=grid.values.get("airspeed"),
                             phi=grid.values.get("phi"), sysid_windows=tuple(marks), options=settings.detection)
    dt = float(t[1] - t[0])
    out = []
    mine = []
    for w, (a, b) in zip(windows, marks):
        m = min(found, key=lambda m: abs(m.input_start_s - a) + abs(m.input_end_s - b))  # type: ignore[operator]
        mine.append(m)
        sel = (t >= a) & (t <= b)
        half = settings.detection.trim_window_s / 2
        trim = float(np.median(grid["de"][(t >= a - half) & (t <= b + half)]))
        de = grid["de"][sel]
        kind = w.label or (classify_input(de - trim, dt) if de.size > 2 else "other")
        out.append(replace(m, input=cast(InputKind, kind)))  # a label is one of windows.LABELS
    return tuple(out), tuple(m for m in found if not any(m is k for k in mine))


#: Vetting's reasons that the 4-state model explains (``--with phugoid``): a speed that moves and a
#: pitch rate off trim before the input are the phugoid it fits, with the record's own transient.
#: (Patterns, as ``ingest.signals.vetting`` words them: the pitch-rate reason holds a "; " itself.)
PHUGOID_EXPLAINS = (re.compile(r"airspeed changed by [^;]*"),
                    re.compile(r"pitch rate not at trim before the input \([^)]*\)"))


def _explained(m: Maneuver, phugoid: bool) -> tuple[Maneuver, tuple[str, ...]]:
    """With the phugoid in the model, a maneuver rejected only for what it explains is kept, the
    reasons said as warnings; any other reason still rejects it (with all of them)."""
    if not phugoid or m.accepted:
        return m, ()
    found = [hit.group(0) for pattern in PHUGOID_EXPLAINS for hit in pattern.finditer(m.reason)]
    rest = m.reason
    for r in found:
        rest = rest.replace(r, "")
    if not found or rest.replace(";", "").strip():
        return m, ()
    return replace(m, accepted=True, reason=""), tuple(f"{r}: kept, the phugoid model explains it" for r in found)


def _forced(m: Maneuver, force: bool) -> tuple[Maneuver, tuple[str, ...]]:
    """A rejected maneuver kept by ``force``: accepted, its reasons as warnings."""
    if not force or m.accepted:
        return m, ()
    return replace(m, accepted=True, reason=""), tuple(f"kept by force: {r}" for r in split_reasons(m.reason))


def _nyquist_check(path: str | Path, chans: Mapping[str, Channel], settings: Settings) -> None:
    """A fixed band must end where the slowest channel the fit uses still resolves it: the rule of
    ``usable.slow_streams`` (rate >= RATE_PER_BAND_TOP x the band's top), said as a limit on HI."""
    band = settings.band.fixed_hz
    rates = {k: chans[k].rate_hz for k in REQUIRED if k in chans and chans[k].rate_hz > 0}
    if band is None or not rates:
        return
    slow = min(rates, key=lambda k: rates[k])
    quarter = rates[slow] / RATE_PER_BAND_TOP
    top = quarter / (1.0 - RATE_SLACK)  # the slack a drifting stream rate is allowed (usable.RATE_SLACK)
    if band[1] > top:
        raise SettingsLogError(f"--band {band[0]:g}:{band[1]:g}: HI must be at most {quarter:.3g} Hz for {path} "
                               f"({top:.3g} Hz with the {RATE_SLACK:.0%} a stream's rate may fall short): "
                               f"{slow} is sampled at {rates[slow]:.3g} Hz and identification needs "
                               f"{RATE_PER_BAND_TOP:g} x the band's top (the Nyquist frequency well above the band)")


def _topic_map_check(path: str | Path, log: FlightLog, chans: Mapping[str, Channel], settings: Settings,
                     require: bool) -> list[str]:
    """Warnings for topic-map entries whose topic the log lacks; IngestError if a required channel needed it."""
    said = []
    for name, spec in settings.topic_map_dict.items():
        topic = str(spec.get("topic", ""))
        keys = {topic, topic.strip("/"), topic.rsplit("/", 1)[-1]}
        if not keys & set(log.topics):
            if require and name in REQUIRED and name not in chans:
                raise IngestError(path, f"topic map: {name} is mapped to topic {topic!r}, which is not in this log "
                                        f"(topics: {', '.join(sorted(log.topics)) or 'none'})")
            said.append(f"topic map: {name} is mapped to topic {topic!r}, which is not in this log; "
                        f"{name} {'comes from ' + chans[name].source if name in chans else 'is not resolved'}")
    return said


def extract_log(path: str | Path, aircraft: Aircraft, settings: Settings | None = None, *,
                require: bool = True, grid_phase_s: float | None = None, digest: bool = True) -> ExtractedLog:
    """Open a log and cut it into maneuver records (see the module notes).

    With ``require`` (identify, ensemble, diagnose) a log without alpha, q or de, or whose
    channels share no time, raises an IngestError; without it (inspect) such a log gives
    no records, the reasons in ``missing`` and ``checks``. ``grid_phase_s`` [s, the log's clock]:
    a time the grid falls on (``grid_start``), for a log that is a later stretch of a longer one
    (``live``'s ring) to be sampled at the longer one's grid points. Without ``digest`` (inspect, which
    shows no hash) the file is not hashed and ``sha256`` is empty: 10-25 ms of a 20 MB log.
    """
    settings = settings or Settings()
    opts = settings.records
    log = open_log(path, topic_map=settings.topic_map_dict)
    if not log.topics:  # a header or definitions only: say so, not which channel is missing first
        raise IngestError(path, "the log holds no data records (only its header or format definitions)")
    elevator = ElevatorSetup(throw_rad=aircraft.elevator_throw_rad, sign=aircraft.elevator_sign)
    chans = canonical_channels(log, elevator, topic_map=settings.topic_map_dict, options=ReadOptions(required=()))
    checks = _topic_map_check(path, log, chans, settings, require)
    if require and any(k not in chans for k in REQUIRED):  # the adapter's own error for what did not resolve
        canonical_channels(log, elevator, topic_map=settings.topic_map_dict)
    if require:
        _nyquist_check(path, chans, settings)
    missing = {k: _why_missing(log, elevator, k, settings) for k in REQUIRED if k not in chans}
    t0 = _first_sample(chans)
    # nz (the accelerometer) only where the fits use it, and fast enough for the band (alpha and q's rule).
    # The attitude only where the phugoid's fit uses it (``--with phugoid``).
    grid_names = [k for k in (*GRID_CHANNELS, "theta") if k not in ("nz", "theta") or k in settings.estimator.outputs]
    usable = usable_channels({k: chans[k] for k in grid_names if k in chans}, t0)
    checks += list(usable.warnings)
    usable, said = drop_slow_outputs(usable, settings.band)
    checks += said
    if usable.span_s is None and require:
        raise IngestError(path, checks[-1] if checks else "no usable channel")
    slow = slow_streams(usable.channels, settings.band)  # too slow for the short period: a reason, not a fit
    if slow and require:
        raise IngestError(path, f"cannot be identified: {slow}")
    checks += [slow] if slow else []
    # The grid's clock: the log's, less whole seconds where its stamps are far from zero (an epoch, 2^63 ns),
    # so that the grid, built there as start + k / rate, is uniform to float precision (issue 27).
    origin = clock_origin(usable.span_s[0]) if usable.span_s is not None else 0.0
    shifted = {k: _shifted(c, origin) for k, c in usable.channels.items()}
    grid = _empty_grid(opts.rate_hz) if usable.span_s is None else resample(
        shifted, opts.rate_hz, max_gap_s=opts.max_gap_s, interpolation=opts.interpolation,
        t_start=grid_start(shifted, opts.rate_hz, _phase(shifted) if grid_phase_s is None else grid_phase_s - origin))
    t0_log, t0 = t0, t0 - origin  # the log's first sample on its own clock, and on the grid's
    t = grid.time_s
    detection, stretched = detection_for(aircraft, settings)
    settings = replace(settings, detection=detection)
    checks += [stretched] if stretched else []
    found: tuple[Maneuver, ...] = ()
    others: tuple[Maneuver, ...] = ()  # activity that is no record (outside hand windows): records stop short of it
    hand = windows_for(path, settings.hand.windows)
    if hand and t.size:
        check_inside(hand, (float(t[0]) - t0, float(t[-1]) - t0), path, t0_log)
    if "de" in grid.values and "q" in grid.values and t.size < MIN_DETECT_SAMPLES:
        checks.append(f"only {t.size} samples of de and q on the grid; too short to look for maneuvers")
    elif hand and "de" in grid.values and "q" in grid.values:
        found, others = _hand_maneuvers(t, grid, hand, t0_log, settings, origin=origin)
    elif "de" in grid.values and "q" in grid.values:
        windows, said = usable_windows([(a - origin, b - origin) for a, b in sysid_windows(log)],
                                       (float(t[0]), float(t[-1])), t0)
        checks += said
        found = detect_maneuvers(t, grid["de"], grid["q"], airspeed=grid.values.get("airspeed"),
                                 phi=grid.values.get("phi"), sysid_windows=tuple(windows),
                                 options=settings.detection)
    de_samples = usable_samples(shifted["de"]) if "de" in shifted else None
    records = _records(found, others, grid, usable.channels, t0, bool(hand), settings, de_samples)
    return ExtractedLog(path=str(path), sha256=file_sha256(path) if digest else "", format=log.format,
                        partial=log.partial, channels=MappingProxyType(dict(chans)), grid=grid, records=tuple(records),
                        issues=tuple(f"{i.kind}: {i.message}" for i in log.issues), checks=tuple(checks),
                        missing=MappingProxyType(missing), t0_s=t0, clock_origin_s=origin,
                        streams=MappingProxyType(stream_rates(log)))


def _phase(channels: Mapping[str, Channel]) -> float | None:
    """Where the grid's points fall by default [s]: on the pitch rate's first sample, stamped by the
    autopilot's own clock in every format (ATTITUDE's time_boot_ms, IMU's TimeUS), never on a stream
    placed from receive times (a tlog's VFR_HUD), whose start moves with the link's delays."""
    q = channels.get("q")
    if q is None:
        return None
    t = usable_samples(q)[0]
    return float(t[0]) if t.size else None


def grid_start(channels: Mapping[str, Channel], rate_hz: float, phase_s: float | None) -> float | None:
    """The first point of the grid through ``phase_s`` inside the channels' common span (where ``resample``
    would start its own), or None when there is none (the default grid then)."""
    spans = [usable_samples(c)[0] for c in channels.values()]
    if phase_s is None or not spans or any(t.size < 2 for t in spans):
        return None
    first, last = max(float(t[0]) for t in spans), min(float(t[-1]) for t in spans)
    start = phase_s + np.ceil((first - phase_s) * rate_hz - 1e-9) / rate_hz
    start = start if start >= first else start + 1.0 / rate_hz  # rounding must not start before the data
    return float(start) if start < last else None


def _records(found: Sequence[Maneuver], others: Sequence[Maneuver], grid: Resampled, channels: Mapping[str, Channel],
             t0: float, by_hand: bool, settings: Settings,
             de_samples: tuple[np.ndarray, np.ndarray] | None = None) -> list[ManeuverRecord]:
    """Each maneuver's record on the grid: its span (``record_spans``), samples, filled masks, warnings
    and the elevator's steps on its own samples (``de_samples``, the grid's clock)."""
    opts, t = settings.records, grid.time_s
    filled = filled_masks(grid)
    spans = record_spans(found, float(t[0]), float(t[-1]), opts, cuts=record_cuts(grid, channels, opts), t0=t0,
                         others=others, min_lead_s=settings.detection.min_quiet_before_s) if found else []
    records = []
    for i, (m, span) in enumerate(zip(found, spans)):
        sel = (t >= span.start) & (t <= span.end)
        values = MappingProxyType({k: v[sel] for k, v in grid.values.items()})
        if span.reason:  # a gap where the record needs data: rejected, as vetting rejects
            m = replace(m, accepted=False, reason="; ".join(r for r in (m.reason, span.reason) if r))
        m, explained = _explained(m, "k_phugoid" in settings.estimator.fitted)
        kept, warned = _forced(m, settings.hand.force)
        warned = explained + warned
        record_filled = MappingProxyType({k: v[sel] for k, v in filled.items()})
        # One clock for every output: seconds from the log's first sample, as inspect prints them and
        # --window takes them (a log whose clock starts at 600 s must not print 606 s in identify and 6 s
        # in inspect). The samples stay on the grid itself: subtracting a far-off first sample (a
        # corrupted stamp) would round the grid out of uniformity.
        records.append(ManeuverRecord(index=i, detected=kept, t_start_s=span.start - t0, t_end_s=span.end - t0,
                                      time_s=t[sel], values=values,
                                      warnings=kept.warnings + warned + filled_warning(record_filled, grid.rate_hz),
                                      by_hand=by_hand, filled=record_filled,
                                      steps=_steps(de_samples, span.start, span.end)))
    return records


def _steps(de_samples: tuple[np.ndarray, np.ndarray] | None, start: float, end: float) -> tuple[Step, ...]:
    """The elevator's steps between ``start`` and ``end`` [s, the grid's clock], whole intervals only."""
    if de_samples is None:
        return ()
    t, v = de_samples
    sel = (t >= start) & (t <= end)
    return find_steps(t[sel], v[sel])
