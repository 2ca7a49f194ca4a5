"""Identification during the flight: each maneuver once it has settled, and whether the data are enough.

The link (``live_link``) records every packet in a tlog and keeps the last minutes in a bounded ring
(``live_record``). Here, each second of the vehicle's clock, the ring is written out as a tlog
snapshot and read by the very code ``identify`` runs (``extract_log``, ``transform_record``,
``fit_record``), so that a maneuver's estimates are those ``identify`` gives on the recorded log:

- A record is cut the way ``extract_log`` cuts it on the whole log only once nothing later can
  change it: its end is fixed by the next maneuver, ``max_record_s`` or a gap, and ``SETTLE_S`` of
  data follow it. That is "settled"; it is identified in the same pass.
- The snapshot's grid is laid on the whole stream's grid points (``grid_phase_s``): a grid shifted
  by a fraction of a step interpolates other values, which moves the fits by up to a tenth of their
  error bars.
- The ring holds ``max_record_s`` plus the lead and the settling (``ring_span_s``), so that a
  settled record always lies inside it; memory does not grow with flight time.

After each maneuver the running ensemble and the decision (``live_decision``) are said. When the
stream ends (``--idle-exit``, ``--duration``, Ctrl-C) a last pass identifies what had settled by
then, as ``identify`` would on the recording: the last maneuver runs to the end of the data.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Final

from indicial.ingest.errors import IngestError
from indicial.model import Aircraft

from .extract import ExtractedLog, ManeuverRecord, extract_log
from .identify import fit_record
from .live_decision import Decision, Targets, decide
from .live_link import LinkThread
from .live_record import Ring, RingStats, TlogRecorder
from .replay import open_connection
from .results import ManeuverResult, Rejected
from .settings import Settings
from .transform import transform_record

#: data after a record's end before it is taken as settled, beyond half detection's running trim window
#: (``trim_window_s``: the next maneuver's start moves until its trim is the median of a whole window)
#: [s of the vehicle's clock]
SETTLE_S: Final = 2.0
#: how often the ring is read [s of the vehicle's clock]
PASS_S: Final = 1.0
#: detection's context before a record (its running trim and noise) beyond the record's lead [s]
CONTEXT_S: Final = 20.0
#: most packets a second the ring is sized for (every stream at its rate, with room)
MAX_RATE: Final = 2000
#: a link that loses more than this share of packets is said [-]
LOSS_WARN: Final = 0.01
#: two detections of one maneuver start within this of each other are the same maneuver [s]
SAME_S: Final = 0.5
#: a record whose span still moves this long after it settled is said as it stands [s of the vehicle's
#: clock]: the later maneuvers wait for it (they are said in time order), so one that never holds still
#: must not hold them back, and it must be said before it leaves the ring (``CONTEXT_S`` after it)
OVERDUE_S: Final = 5.0


def ring_span_s(settings: Settings) -> float:
    """The ring's span: a whole record (lead and ``max_record_s``), detection's context and the settling."""
    r = settings.records
    return r.lead_s + r.max_record_s + CONTEXT_S + SETTLE_S + PASS_S


@dataclass(frozen=True, kw_only=True)
class LiveOptions:
    aircraft: Aircraft
    settings: Settings = field(default_factory=Settings)
    out_dir: Path = Path(".")
    targets: Targets = field(default_factory=dict)
    discriminate: str | None = None
    idle_exit_s: float | None = None
    duration_s: float | None = None
    #: a ``design.Design`` for "not yet", or a call that returns it (None: no flight to propose)
    design: Any = None


@dataclass(frozen=True, kw_only=True)
class Identified:
    """One maneuver as live said it: the result (times from the stream's first sample) and when."""

    result: ManeuverResult
    settled_after_s: float  # wall time from the pass that found it settled to its fit [s]


@dataclass(frozen=True, kw_only=True)
class LiveSummary:
    recording: Path
    maneuvers: tuple[Identified, ...]
    rejected: tuple[Rejected, ...]
    decision: Decision | None
    ring: RingStats
    ended: str
    packets: int
    lost: int
    counted: int
    warnings: tuple[str, ...]


class LiveSession:
    """One live run: ``run`` until the link ends; ``emit`` receives each event (kind, payload)."""

    def __init__(self, connection: str, options: LiveOptions, emit: Callable[[str, Any], None]) -> None:
        self.opts, self.emit = options, emit
        s = options.settings
        span = ring_span_s(s)
        self.ring = Ring(span, int(span * MAX_RATE))
        from .live_record import recording_path

        options.out_dir.mkdir(parents=True, exist_ok=True)
        self.recording = recording_path(options.out_dir)
        self.conn = open_connection(connection, source_system=255, source_component=190)
        self.recorder = TlogRecorder(self.recording)
        self.link = LinkThread(self.conn, self.recorder, self.ring, idle_exit_s=options.idle_exit_s,
                               duration_s=options.duration_s)
        self.done: list[Identified] = []
        self.rejected: list[Rejected] = []
        self._seen: list[float] = []  # input starts of the maneuvers said [s, vehicle clock]
        self._phase: float | None = None  # the stream's grid point [s, vehicle clock]
        self._t0: float | None = None  # the stream's first sample [s, vehicle clock]
        self._epoch = 0
        self._last_spans: dict[float, tuple[float, float]] = {}  # each unsaid record's span in the last pass
        self.warnings: list[str] = []
        self.decision: Decision | None = None
        self._snap = Path(tempfile.mkdtemp(prefix="indicial-live-")) / "ring.tlog"

    def run(self) -> LiveSummary:
        self.emit("start", {"recording": str(self.recording), "ring_s": self.ring.span_s})
        self.link.start()
        last = float("-inf")
        reported = False
        try:
            while self.link.is_alive():
                time.sleep(0.05)
                latest = self.ring.latest_s
                if not reported and self._streams_known():
                    reported = True
                    self.emit("streams", self.streams())
                    self._param_warnings()
                if latest - last >= PASS_S:
                    last = latest
                    self.identify_pass(final=False)
        except KeyboardInterrupt:
            self.link.state.ended = "interrupted (Ctrl-C or SIGTERM)"
            raise
        finally:
            self.link.stop.set()
            self.link.join(timeout=2.0)
            self.recorder.close()
            self.conn.close()
        if not reported:
            self.emit("streams", self.streams())
        return self._finish()

    def finish_interrupted(self) -> LiveSummary:
        """After Ctrl-C: the tlog is closed already; what settled is identified, and the summary said."""
        return self._finish()

    def _finish(self) -> LiveSummary:
        try:
            self.identify_pass(final=True)
            self._link_warnings()
        finally:
            import shutil

            shutil.rmtree(self._snap.parent, ignore_errors=True)  # the ring's snapshot; the recording stays
        return self.summary()

    def _param_warnings(self) -> None:
        """The elevator is found through SERVOn_FUNCTION (19, ArduPilot's): without it no record has a de."""
        params = self.link.state.params
        if not any(k.startswith("SERVO") and k.endswith("_FUNCTION") and v == 19 for k, v in params.items()):
            self.warn(f"no SERVOn_FUNCTION = 19 (elevator) among the {len(params)} parameters read: the elevator "
                      "cannot be read from this stream (ArduPilot sends SERVOn_*; PX4 has no such parameters)")

    def _link_warnings(self) -> None:
        st = self.link.state
        sent = st.counted + st.lost
        if sent and st.lost / sent > LOSS_WARN:
            self.warn(f"the link lost {st.lost} of {sent} packets ({100 * st.lost / sent:.1f} %)"
                      f"{f' and {st.late} came out of order' if st.late else ''}; the recording has the same gaps, "
                      "and each maneuver's warnings say where they cut a record")
        elif st.late:
            self.warn(f"{st.late} packets came out of order (recorded as received; the reader puts them in order)")

    def _streams_known(self) -> bool:
        st = self.link.state
        return st.first_vehicle_s is not None and self.ring.latest_s - st.first_vehicle_s > 5.0

    def streams(self) -> dict[str, Any]:
        from .live_link import STREAMS

        st = self.link.state
        rates = self.link.measured_rates()
        wall = (st.last_rx - st.first_rx) if st.first_rx is not None and st.last_rx is not None else 0.0
        flown = self.ring.latest_s - st.first_vehicle_s if st.first_vehicle_s is not None else 0.0
        return {"pace": flown / wall if wall > 0 and flown > 0 else None,
                "asked_hz": {k: r for k, (_, r) in STREAMS.items()}, "acks": dict(st.acks), "fallback": st.fallback,
                "measured_hz": {k: round(v, 1) for k, v in rates.items()}, "params": dict(sorted(st.params.items())),
                "target": list(st.target) if st.target else None}

    def summary(self) -> LiveSummary:
        st = self.link.state
        return LiveSummary(recording=self.recording, maneuvers=tuple(self.done), rejected=tuple(self.rejected),
                           decision=self.decision, ring=self.ring.stats(), ended=st.ended or "stopped",
                           packets=self.recorder.packets, lost=st.lost, counted=st.counted,
                           warnings=tuple(self.warnings))

    def _extract(self, final: bool) -> tuple[ExtractedLog, bool] | None:
        data, pruned, epoch = self.ring.snapshot()
        if not data:
            return None
        if epoch != self._epoch:  # the vehicle clock started again: another grid, another first sample
            self._epoch, self._phase, self._t0, self._seen = epoch, None, None, []
            self.warn("the vehicle's clock went back (a reboot or a looped replay): maneuvers from here are "
                      "timed from the new clock")
        self._snap.write_bytes(data)
        try:
            ext = extract_log(self._snap, self.opts.aircraft, self.opts.settings,
                              grid_phase_s=self._phase if pruned else None)
        except IngestError as exc:  # too little yet (no elevator, too short): said only if it stays so
            if final:
                self.warn(f"the stream could not be identified: {exc.reason}")
            return None
        except Exception as exc:  # noqa: BLE001 - a flight must not end on a pass that fails: said, and the next tries
            self.warn_once(f"a pass over the ring failed ({type(exc).__name__}: {exc}); the recording goes on")
            return None
        if not pruned or self._phase is None:  # the ring still starts where the stream did: its grid is the stream's
            if ext.grid.time_s.size:
                self._phase = float(ext.grid.time_s[0]) + ext.clock_origin_s
                self._t0 = ext.t0_s + ext.clock_origin_s
        return ext, pruned

    def identify_pass(self, *, final: bool) -> None:
        """Read the ring once; identify every record that has settled and was not said yet."""
        got = self._extract(final)
        if got is None:
            return
        ext, pruned = got
        t = ext.grid.time_s
        if not t.size:
            return
        data_end = float(t[-1])
        wait = SETTLE_S + self.opts.settings.detection.trim_window_s / 2
        seen_now: dict[float, tuple[float, float]] = {}
        held = False  # an earlier record is not settled: the later ones wait, so that maneuvers are said in order
        for rec in ext.records:
            start = float(rec.detected.input_start_s or rec.detected.t_start_s) + ext.clock_origin_s
            if any(abs(start - s) < SAME_S for s in self._seen):
                continue
            span = (rec.t_start_s + ext.t0_s + ext.clock_origin_s, rec.t_end_s + ext.t0_s + ext.clock_origin_s)
            seen_now[round(start, 1)] = span
            end_abs = rec.t_end_s + ext.t0_s
            if not final:
                after = data_end - end_abs
                # detection's running trim still reaches past the end, or the record moved since the last
                # pass (unless it has moved for OVERDUE_S already)
                held = held or after < wait or (self._last_spans.get(round(start, 1)) != span
                                                and after < wait + OVERDUE_S)
                if held:
                    continue
            if final and not rec.accepted and data_end - end_abs < wait:
                shift = self._shift(ext)
                self.warn(f"the stream stopped during the {rec.input} at {rec.t_start_s + shift:.1f} s; "
                          f"not identified ({_retimed(rec.reason, shift)})")
            if pruned and rec.t_start_s + ext.t0_s - float(t[0]) < 1e-6:
                continue  # cut by the ring's start: its start has left the ring, it was said before
            self._seen.append(start)
            self._said(ext, rec, time.monotonic())
        self._last_spans = seen_now

    def _shift(self, ext: ExtractedLog) -> float:
        """From the snapshot's clock (seconds from its first sample) to the stream's (from the stream's first)."""
        first = ext.t0_s + ext.clock_origin_s
        return first - (self._t0 if self._t0 is not None else first)

    def _said(self, ext: ExtractedLog, rec: ManeuverRecord, found: float) -> None:
        shift = self._shift(ext)
        index = len(self.done) + len(self.rejected)
        res = transform_record(rec, self.opts.aircraft, self.opts.settings) if rec.accepted else Rejected(
            index=rec.index, t_start_s=rec.t_start_s, t_end_s=rec.t_end_s, input=rec.input, reason=rec.reason)
        if isinstance(res, Rejected):
            rej = replace(res, index=index, t_start_s=res.t_start_s + shift, t_end_s=res.t_end_s + shift,
                          reason=_retimed(res.reason, shift))
            self.rejected.append(rej)
            self.emit("rejected", rej)
            return
        try:
            m = fit_record(res, self.opts.aircraft, self.opts.settings)
        except Exception as exc:  # noqa: BLE001 - one maneuver's failure is said; the flight goes on
            self.warn(f"the {rec.input} at {rec.t_start_s + shift:.1f} s could not be fitted "
                      f"({type(exc).__name__}: {exc}); `indicial identify` on the recording says more")
            return
        m = replace(m, index=index, t_start_s=m.t_start_s + shift, t_end_s=m.t_end_s + shift)
        item = Identified(result=m, settled_after_s=time.monotonic() - found)
        self.emit("maneuver", item)
        # kept for the ensemble without its time histories (the fits' figures): a flight of many maneuvers
        # then holds their estimates and transforms only
        self.done.append(replace(item, result=replace(m, history=None)))
        self.decision = decide([d.result for d in self.done], self.opts.targets, self.opts.settings,
                               discriminate=self.opts.discriminate, design=self.opts.design,
                               aircraft=self.opts.aircraft)
        self.emit("decision", self.decision)

    def warn(self, text: str) -> None:
        self.warnings.append(text)
        self.emit("warning", text)

    def warn_once(self, text: str) -> None:
        if text not in self.warnings:
            self.warn(text)


def _retimed(reason: str, shift: float) -> str:
    """A reason's times (``extract``'s gap texts, "from 6.10 s to 6.40 s") on the stream's clock rather than the
    ring's: ``extract`` prints them from the snapshot's first sample."""
    import re

    def moved(m: re.Match[str]) -> str:
        return f"from {float(m.group(1)) + shift:.2f} s to {float(m.group(2)) + shift:.2f} s"

    return re.sub(r"from (-?\d+\.\d+) s to (-?\d+\.\d+) s", moved, reason)


__all__ = ["Identified", "LiveOptions", "LiveSession", "LiveSummary", "ring_span_s"]
