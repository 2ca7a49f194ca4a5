"""The MAVLink side of ``live``: ask for the streams and parameters, receive, record, keep the ring.

Default telemetry (4 Hz or so) is too slow for the short period, so the link asks the autopilot
for each message identification reads at the rate it needs (``STREAMS``), with
``MAV_CMD_SET_MESSAGE_INTERVAL``; where that is refused or not answered within ``ACK_WAIT_S`` it
falls back to ``REQUEST_DATA_STREAM`` (the older stream groups, which every ArduPilot answers).
It reads the parameters the tlog reader needs (``SERVOn_*``: which output is the elevator and its
PWM mapping; ``SID_*``: the system-identification chirp) with ``PARAM_REQUEST_READ``.

Everything runs on one thread (``LinkThread``): pymavlink's connection is used from it alone, and
receiving never waits on identification, which runs on the caller's thread from ring snapshots.
"""

from __future__ import annotations

import socket
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any, Final

from .live_record import Ring, TlogRecorder

#: message -> (MAVLink id, rate asked [Hz]): fast enough for a band to 2.5 Hz at 4 samples per
#: cycle of its top with room (``usable.RATE_PER_BAND_TOP``); AOA_SSA at ArduPlane's most (20 Hz)
STREAMS: Final = {"ATTITUDE": (30, 50.0), "AOA_SSA": (11020, 20.0), "SERVO_OUTPUT_RAW": (36, 50.0),
                  "VFR_HUD": (74, 10.0), "SCALED_PRESSURE": (29, 10.0), "RAW_IMU": (27, 50.0),
                  "HIGHRES_IMU": (105, 50.0)}
#: REQUEST_DATA_STREAM's groups holding those messages (ArduPlane's GCS_Mavlink.cpp): id -> rate [Hz]:
#: RAW_SENSORS 1 (RAW_IMU, SCALED_PRESSURE), RC_CHANNELS 3 (SERVO_OUTPUT_RAW), EXTRA1 10 (ATTITUDE and, on
#: ArduPlane, AOA_SSA), EXTRA2 11 (VFR_HUD)
DATA_STREAMS: Final = {1: 50, 3: 50, 10: 50, 11: 10}
#: the parameters read at the start
PARAMS: Final = tuple(f"SERVO{n}_{k}" for n in range(1, 17) for k in ("FUNCTION", "MIN", "MAX", "TRIM", "REVERSED")) + (
    "SID_AXIS", "SID_MAGNITUDE", "SID_F_START_HZ", "SID_F_STOP_HZ", "SID_T_FADE_IN", "SID_T_REC", "SID_T_FADE_OUT")
#: how long a SET_MESSAGE_INTERVAL may go unanswered before the fallback [s]
ACK_WAIT_S: Final = 2.0
#: parameters not answered are asked once more after this [s]
PARAM_RETRY_S: Final = 3.0
#: receive buffer asked of the OS: identification's passes must not make the socket drop packets [bytes]
RCVBUF: Final = 8 << 20
#: the ground station's identity (MAV_TYPE_GCS's usual system id, MAV_COMP_ID_MISSIONPLANNER)
GCS_SYSID, GCS_COMPID = 255, 190
#: types with a 64-bit microsecond clock since boot (their ``time_usec``), besides those with ``time_boot_ms``
_US64: Final = ("HIGHRES_IMU", "RAW_IMU", "SCALED_IMU", "VIBRATION")


@dataclass(kw_only=True)
class LinkState:
    """What the link has seen, read by the session (counts only grow; the thread owns the writes)."""

    target: tuple[int, int] | None = None
    received: Counter[str] = field(default_factory=Counter)
    bad: int = 0
    acks: dict[str, int] = field(default_factory=dict)  # message -> MAV_RESULT
    fallback: bool = False
    params: dict[str, float] = field(default_factory=dict)
    first_rx: float | None = None
    last_rx: float | None = None
    first_vehicle_s: float | None = None
    ended: str = ""  # why the link stopped ("idle 5 s", "duration", "stopped", an error)
    lost: int = 0  # sequence numbers skipped, less those that came late
    counted: int = 0
    late: int = 0  # packets older than one already received (reordered)
    last_seq: dict[tuple[int, int], int] = field(default_factory=dict)

    def count(self, src: tuple[int, int], seq: int) -> None:
        """Loss and reordering from one source's sequence numbers (8 bits): a step forward of d skips d - 1
        packets; a step back is a packet that came late (counted lost when skipped); a repeat is neither
        (a reply that repeats the number, as ``replay`` sends)."""
        self.counted += 1
        last = self.last_seq.get(src)
        if last is None:
            self.last_seq[src] = seq
            return
        d = (seq - last) % 256
        if 0 < d < 128:
            self.lost += d - 1
            self.last_seq[src] = seq
        elif d >= 128:
            self.late += 1
            self.lost = max(0, self.lost - 1)


def vehicle_time(msg: Any) -> float | None:
    """The autopilot's time since boot a packet carries [s], or None (VFR_HUD, HEARTBEAT, 32-bit clocks)."""
    t = getattr(msg, "time_boot_ms", None)
    if t is not None:
        return float(t) * 1e-3
    if msg.get_type() in _US64:
        return float(msg.time_usec) * 1e-6
    return None


class LinkThread(threading.Thread):
    """Receives until ``stop`` is set, the stream has been idle ``idle_exit_s`` or ``duration_s`` has passed."""

    def __init__(self, conn: Any, recorder: TlogRecorder, ring: Ring, *, idle_exit_s: float | None,
                 duration_s: float | None) -> None:
        super().__init__(name="indicial-live-link", daemon=True)
        self.conn, self.recorder, self.ring = conn, recorder, ring
        self.idle_exit_s, self.duration_s = idle_exit_s, duration_s
        self.state = LinkState()
        self.stop = threading.Event()
        self._asked_at: float | None = None
        self._params_left: list[str] = []
        self._retried = False
        try:  # a larger buffer where the OS allows (a serial port has none)
            conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF)
        except (AttributeError, OSError):
            pass

    def run(self) -> None:
        start = time.monotonic()
        try:
            while not self.stop.is_set():
                self._receive_some()
                now = time.monotonic()
                self._requests(now)
                st = self.state
                # idle: the stream went quiet; before the first packet live waits (it is started before the aircraft)
                idle = st.last_rx is not None and now - st.last_rx >= (self.idle_exit_s or float("inf"))
                if self.idle_exit_s is not None and idle:
                    st.ended = f"no data for {self.idle_exit_s:g} s (--idle-exit)"
                    break
                if self.duration_s is not None and now - start >= self.duration_s:
                    st.ended = f"{self.duration_s:g} s (--duration)"
                    break
            else:
                self.state.ended = self.state.ended or "stopped"
        except Exception as exc:  # noqa: BLE001 - the link's failure ends the session with its reason
            self.state.ended = f"link failed: {type(exc).__name__}: {exc}"
        finally:
            self.recorder.flush()

    def _receive_some(self) -> None:
        """Everything waiting (up to a few hundred packets), then back to the requests and the clocks."""
        for _ in range(500):
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                self.recorder.flush()
                return
            self._take(msg)

    def _take(self, msg: Any) -> None:
        st = self.state
        kind = msg.get_type()
        if kind == "BAD_DATA":
            st.bad += 1
            return
        now_wall, now = time.time(), time.monotonic()
        raw = bytes(msg.get_msgbuf())
        stamp = int(now_wall * 1e6)
        self.recorder.write(stamp, raw)
        st.received[kind] += 1
        st.first_rx = now if st.first_rx is None else st.first_rx
        st.last_rx = now
        st.count((msg.get_srcSystem(), msg.get_srcComponent()), msg.get_seq())
        t = vehicle_time(msg)
        if t is not None and st.first_vehicle_s is None:
            st.first_vehicle_s = t
        if kind == "PARAM_VALUE":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
            name = name.rstrip("\x00")
            st.params[name] = float(msg.param_value)
            self.ring.add(None, stamp, raw, param=name)
            return
        self.ring.add(t, stamp, raw)
        if kind == "COMMAND_ACK" and msg.command == 511:
            pending = [k for k in STREAMS if k not in st.acks]
            if pending:
                st.acks[pending[0]] = int(msg.result)
        if st.target is None and kind != "COMMAND_ACK" and msg.get_srcSystem() != GCS_SYSID:
            st.target = (msg.get_srcSystem(), msg.get_srcComponent())

    def _requests(self, now: float) -> None:
        """Stream rates once a vehicle is heard, the fallback when they go unanswered, then the parameters."""
        st = self.state
        if st.target is None:
            return
        sysid, compid = st.target
        mav = self.conn.mav
        if self._asked_at is None:
            self._asked_at = now
            for mid, rate in STREAMS.values():
                mav.command_long_send(sysid, compid, 511, 0, mid, 1e6 / rate, 0, 0, 0, 0, 0)
            self._params_left = list(PARAMS)
            return
        refused = any(r != 0 for r in st.acks.values())
        if not st.fallback and (refused or (now - self._asked_at > ACK_WAIT_S and len(st.acks) < len(STREAMS))):
            st.fallback = True
            for sid, rate in DATA_STREAMS.items():
                mav.request_data_stream_send(sysid, compid, sid, rate, 1)
        batch, self._params_left = self._params_left[:20], self._params_left[20:]
        for name in batch:
            mav.param_request_read_send(sysid, compid, name.encode(), -1)
        if not self._retried and not self._params_left and now - self._asked_at > PARAM_RETRY_S:
            self._retried = True
            # once more: every output's function not heard, and the mapping of those whose function was
            self._params_left = [p for p in PARAMS if p not in st.params and p.startswith("SERVO")
                                 and (p.endswith("_FUNCTION") or p.split("_")[0] + "_FUNCTION" in st.params)]

    def measured_rates(self) -> dict[str, float]:
        """Each stream's mean rate since the first packet [Hz on the vehicle's clock: a replay at 20x reads
        as the flight's own rates]."""
        st = self.state
        if st.first_vehicle_s is None or not self.ring.latest_s > st.first_vehicle_s:
            return {}
        span = self.ring.latest_s - st.first_vehicle_s
        return {k: n / span for k, n in sorted(st.received.items())}


__all__ = ["DATA_STREAMS", "PARAMS", "STREAMS", "LinkState", "LinkThread", "vehicle_time"]
