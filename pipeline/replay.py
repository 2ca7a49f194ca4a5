"""A log sent as a MAVLink stream, at its own pace times ``speed``, answering like an autopilot.

This is how ``indicial live`` is tested and shown without an aircraft. A tlog's packets are sent
as they were recorded (the raw bytes; their receive times pace them), so that the stream is the
flight itself. Every other format (DataFlash, ULog, MCAP) goes out as the canonical channels
``identify`` reads from it, encoded as the messages a plane sends (``replay_packets``).

While it sends, the replayer answers what ``live`` asks: ``COMMAND_LONG`` (the stream-rate
requests) with ``COMMAND_ACK`` accepted, ``PARAM_REQUEST_READ``/``PARAM_REQUEST_LIST`` with the
log's own ``PARAM_VALUE``s. The rates asked for are acknowledged but not honoured: a log holds the
rates it was flown with, and ``live`` says what it measured.

For the tests the replayer can also spoil the stream as radios do: drop a share of the packets at
random, swap neighbours (reordering), or stop part-way (``ReplayOptions``).
"""

from __future__ import annotations

import random
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

from indicial.ingest.ardupilot import import_mavutil

from .replay_packets import Recording, load_recording

#: ArduPilot's own system and autopilot component: the replies come from the vehicle the log is of
VEHICLE_SYSID: Final = 1
VEHICLE_COMPID: Final = 1
#: commands acknowledged as accepted (MAV_RESULT 0): SET_MESSAGE_INTERVAL, REQUEST_MESSAGE; the others are
#: answered MAV_RESULT_UNSUPPORTED (3), as an autopilot answers a command it does not know
ANSWERED_COMMANDS: Final = (511, 512)
#: how often requests are looked for while waiting for the next packet [s]
POLL_S: Final = 0.005
#: gap between the end of a loop and the start of the next on the vehicle clock [s]
LOOP_GAP_S: Final = 1.0


@dataclass(frozen=True, kw_only=True)
class ReplayOptions:
    """How to send: ``speed`` x the log's pace, ``loop`` forever, and the test's spoilers."""

    speed: float = 1.0
    loop: bool = False
    #: share of the packets not sent, at random (a lossy radio)
    drop: float = 0.0
    #: share of the packets sent after their successor (a link that reorders)
    reorder: float = 0.0
    #: stop sending after this many seconds of the log's own time (a stream that stops)
    stop_after_s: float | None = None
    #: for the random spoilers: the same seed spoils the same packets
    seed: int = 0
    #: stop after this many seconds of wall time whatever is left (``--loop`` in tests)
    max_wall_s: float | None = None

    def __post_init__(self) -> None:
        if not (self.speed > 0 and self.speed < 1e6):
            raise ValueError(f"--speed {self.speed:g}: allowed above 0 (1 = the log's own pace)")
        for name in ("drop", "reorder"):
            v = getattr(self, name)
            if not 0 <= v < 1:
                raise ValueError(f"--{name} {v:g}: a share, allowed 0 to below 1")


@dataclass(frozen=True, kw_only=True)
class ReplayResult:
    """What was sent and answered."""

    path: str
    format: str
    sent: int
    dropped: int
    reordered: int
    loops: int
    commands_acked: int
    params_sent: int
    wall_s: float
    stopped: str = ""  # why it ended early ("stop_after", "interrupted", "max_wall"); empty: the log's end

    def summary(self) -> str:
        extra = f", {self.dropped} dropped" if self.dropped else ""
        extra += f", {self.reordered} reordered" if self.reordered else ""
        loops = f" over {self.loops} loops" if self.loops > 1 else ""
        why = f" (stopped: {self.stopped})" if self.stopped else ""
        return (f"replayed {self.path} ({self.format}): {self.sent} packets{loops}{extra} in {self.wall_s:.1f} s; "
                f"answered {self.commands_acked} commands and {self.params_sent} parameter values{why}")


@dataclass(kw_only=True)
class _Counts:
    sent: int = 0
    dropped: int = 0
    reordered: int = 0
    acked: int = 0
    params: int = 0
    stopped: str = ""
    held: list[bytes] = field(default_factory=list)  # a packet kept back to be sent after its successor
    last_seq: int = 0  # of the last packet of the log sent


def check_connection(connection: str) -> None:
    """ValueError naming the connection string and what is wrong with it, before anything is opened."""
    if connection.startswith(("udpin:", "udpout:", "udp:", "tcp:", "tcpin:", "udpbcast:")):
        host = connection.split(":", 1)[1]
        if ":" not in host or not host.rsplit(":", 1)[1].isdigit():
            raise ValueError(f"{connection}: expected HOST:PORT after the scheme (e.g. udpin:127.0.0.1:14550)")
    elif not Path(connection.split(",")[0]).exists():
        raise ValueError(f"{connection}: not a connection (udpin:, udpout:, udp:, tcp:) nor a serial device")


def _probe_bind(connection: str) -> None:
    """A port to listen on that cannot be bound, said before pymavlink tries (its socket would be left open)."""
    import socket

    host, _, port = connection.split(":", 1)[1].rpartition(":")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host or "0.0.0.0", int(port)))
        except OSError as exc:
            raise ValueError(f"{connection}: cannot open ({exc.strerror or exc})") from None


def open_connection(connection: str, *, source_system: int, source_component: int) -> Any:
    """A pymavlink connection, its failures as ValueError naming the connection and the reason."""
    check_connection(connection)
    if connection.startswith(("udpin:", "udp:")):
        _probe_bind(connection)
    mavutil = import_mavutil()
    try:
        return mavutil.mavlink_connection(connection, source_system=source_system,
                                          source_component=source_component, autoreconnect=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{connection}: cannot open ({getattr(exc, 'strerror', None) or exc})") from None


def _answer(conn: Any, rec: Recording, counts: _Counts) -> None:
    """Answer every request waiting on the connection, as an autopilot would.

    Each reply repeats the sequence number of the last packet of the log sent: the log's packets keep
    their own numbers, so a reply with a number of its own would read as packets lost on the far side."""
    mav = conn.mav
    while True:
        mav.seq = counts.last_seq
        try:
            msg = conn.recv_msg()
        except (OSError, ConnectionError):  # the other side went away (udp: port unreachable)
            return
        if msg is None:
            return
        kind = msg.get_type()
        if kind == "COMMAND_LONG":  # the stream requests accepted (not honoured: the log has its rates), others not
            mav.command_ack_send(msg.command, 0 if msg.command in ANSWERED_COMMANDS else 3)
            counts.acked += 1
        elif kind == "PARAM_REQUEST_READ":
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
            hit = rec.params.get(name.rstrip("\x00"))
            if hit is None and msg.param_index >= 0:
                hit = next((p for p in rec.params.values() if p.index == msg.param_index), None)
            if hit is not None:
                mav.param_value_send(hit.name.encode(), hit.value, hit.type, len(rec.params), hit.index)
                counts.params += 1
        elif kind == "PARAM_REQUEST_LIST":
            for p in rec.params.values():
                mav.param_value_send(p.name.encode(), p.value, p.type, len(rec.params), p.index)
                counts.params += 1


def _packets(rec: Recording, opts: ReplayOptions) -> Iterator[tuple[float, bytes, int]]:
    """(log time [s from the log's first packet], packet bytes, loop number), looping with the vehicle clock
    moved on by each loop's length so that the stream reads as one long flight."""
    length = rec.duration_s + LOOP_GAP_S
    loop = 0
    while True:
        shift = loop * length
        for t, raw in zip(rec.times_s, rec.packets):
            yield shift + t, (raw if loop == 0 else rec.shifted(raw, shift)), loop
        loop += 1
        if not opts.loop:
            return


def _send(conn: Any, raw: bytes, rng: random.Random, opts: ReplayOptions, counts: _Counts) -> None:
    """One packet through the spoilers: dropped, held back behind its successor, or sent."""
    if opts.drop and rng.random() < opts.drop:
        counts.dropped += 1
        return
    if opts.reorder and not counts.held and rng.random() < opts.reorder:
        counts.held.append(raw)
        return
    conn.write(raw)
    counts.sent += 1
    counts.last_seq = raw[4] if raw[0] == 0xFD else raw[2]
    if counts.held:
        conn.write(counts.held.pop())
        counts.sent += 1
        counts.reordered += 1


def replay_log(path: str | Path, to: str, options: ReplayOptions | None = None, *,
           stop: threading.Event | None = None, on_start: Callable[[Recording], None] | None = None,
           aircraft: Any = None) -> ReplayResult:
    """Send the log ``path`` to connection ``to`` (see the module notes); returns what was done.

    ``stop`` ends it early from another thread; Ctrl-C ends it too (``stopped`` says why).
    """
    opts = options or ReplayOptions()
    rec = load_recording(path, aircraft)
    conn = open_connection(to, source_system=VEHICLE_SYSID, source_component=VEHICLE_COMPID)
    if on_start is not None:
        on_start(rec)
    rng = random.Random(opts.seed)
    counts = _Counts()
    wall0 = time.monotonic()
    loops = 1
    try:
        for t, raw, loop in _packets(rec, opts):
            loops = loop + 1
            if opts.stop_after_s is not None and t > opts.stop_after_s:
                counts.stopped = f"stop_after {opts.stop_after_s:g} s"
                break
            due = wall0 + t / opts.speed
            while (now := time.monotonic()) < due:
                _answer(conn, rec, counts)
                if stop is not None and stop.is_set():
                    counts.stopped = "asked to stop"
                    break
                time.sleep(min(POLL_S, due - now))
            if counts.stopped:
                break
            if opts.max_wall_s is not None and now - wall0 > opts.max_wall_s:
                counts.stopped = f"max_wall {opts.max_wall_s:g} s"
                break
            _send(conn, raw, rng, opts, counts)
        for raw in counts.held:  # the last one held back still goes out
            conn.write(raw)
            counts.sent += 1
        _answer(conn, rec, counts)
    except KeyboardInterrupt:
        counts.stopped = "interrupted"
    finally:
        conn.close()
    return ReplayResult(path=str(path), format=rec.format, sent=counts.sent, dropped=counts.dropped,
                        reordered=counts.reordered, loops=loops, commands_acked=counts.acked,
                        params_sent=counts.params, wall_s=time.monotonic() - wall0, stopped=counts.stopped)


__all__ = ["ReplayOptions", "ReplayResult", "check_connection", "open_connection", "replay_log"]
