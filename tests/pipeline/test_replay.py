"""`indicial replay` over the loopback (issue 28): a log as a MAVLink stream, answered like an autopilot.

- A tlog goes out byte for byte, every packet, at its own pace times the speed.
- The stream-rate and parameter requests get COMMAND_ACK and the log's PARAM_VALUEs.
- A looped replay moves the vehicle clock on (a valid packet, its CRC recomputed).
- A DataFlash log goes out as its canonical channels, and live identifies its maneuvers from them.
- Bad input: one line naming the file, connection or option, exit 2.
"""

from __future__ import annotations

import socket
import time

import pytest

from testbed.live_loopback import SAMPLES, LiveThread, free_udp_port, replay_thread
from tests.conftest import one_line_exit_2

LOG = SAMPLES / "cruise_b.tlog"


def test_a_tlog_goes_out_byte_for_byte_at_its_pace():
    from indicial.pipeline.replay_packets import load_recording

    rec = load_recording(LOG)
    port = free_udp_port()
    got: list[bytes] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        sock.bind(("127.0.0.1", port))
        sock.settimeout(0.5)
        t0 = time.monotonic()
        rep = replay_thread(LOG, port, speed=100)
        try:
            while True:
                got.append(sock.recv(65536))
        except TimeoutError:
            pass
        wall = time.monotonic() - t0 - 0.5  # the timeout that ended it
        rep.join(10)
    assert got == list(rec.packets)
    assert 0.9 * rec.duration_s / 100 < wall < 1.3 * rec.duration_s / 100 + 0.3


def test_requests_are_answered_like_an_autopilot():
    from indicial.ingest.ardupilot import import_mavutil

    mavutil = import_mavutil()
    port = free_udp_port()
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        rep = replay_thread(LOG, port, speed=10, max_wall_s=1.2)
        assert conn.recv_match(blocking=True, timeout=5) is not None  # the stream, and the replayer's address
        drained = time.monotonic() + 0.5  # past the log's own PARAM_VALUEs (its first second)
        while time.monotonic() < drained:
            conn.recv_match(blocking=True, timeout=0.1)
        conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # arm: not a replay's to do
        conn.mav.command_long_send(1, 1, 511, 0, 30, 20000, 0, 0, 0, 0, 0)
        conn.mav.param_request_read_send(1, 1, b"SERVO2_FUNCTION", -1)
        conn.mav.param_request_read_send(1, 1, b"NO_SUCH_PARAM", -1)
        ack = value = None
        deadline = time.monotonic() + 3
        while (ack is None or value is None) and time.monotonic() < deadline:
            m = conn.recv_match(type=["COMMAND_ACK", "PARAM_VALUE"], blocking=True, timeout=0.5)
            if m is not None and m.get_type() == "COMMAND_ACK":
                if m.command == 400:
                    assert m.result == 3  # MAV_RESULT_UNSUPPORTED
                else:
                    ack = m
            elif m is not None and m.get_type() == "PARAM_VALUE":
                assert m.param_id == "SERVO2_FUNCTION"  # the one asked for; an unknown name is not answered
                value = m
        assert ack is not None and ack.command == 511 and ack.result == 0
        assert value is not None and value.param_value == 19.0
        rep.join(10)
    finally:
        conn.close()


def test_a_looped_replay_moves_the_vehicle_clock_on():
    from indicial.ingest.formats.tlog.layout import dialect
    from indicial.pipeline.replay_packets import load_recording

    rec = load_recording(LOG)
    mav = dialect().MAVLink(None)
    for raw in rec.packets[:200]:
        before = mav.decode(bytearray(raw))
        after = mav.decode(bytearray(rec.shifted(raw, 100.0)))  # decode checks the CRC
        assert after.get_type() == before.get_type() and after.get_seq() == before.get_seq()
        if hasattr(before, "time_boot_ms"):
            assert after.time_boot_ms == before.time_boot_ms + 100_000
        if before.get_type() == "HIGHRES_IMU":
            assert after.time_usec == before.time_usec + 100_000_000


def test_a_dataflash_log_goes_out_as_its_channels_and_live_identifies_it(tmp_path):
    from indicial.model import Aircraft
    from indicial.pipeline import identify_log

    log = SAMPLES / "cruise_a.bin"
    ref = identify_log(log, Aircraft.load("paper-table3"))
    port = free_udp_port()
    # idle_exit 2 s: with 0.5 s a replay thread starved for half a second on a loaded machine ended live
    # before the last doublet
    with LiveThread(port, tmp_path, idle_exit_s=2.0) as live:
        replay_thread(log, port, speed=50).join(30)
        summary = live.wait()
    got = [m.result for m in summary.maneuvers]
    assert [m.input for m in got] == [m.input for m in ref.maneuvers]
    for m, r in zip(got, ref.maneuvers):
        e, f = m.estimates["unsteady"], r.estimates["unsteady"]
        for k in ("CLa_t", "Cmq", "Cmde", "CLde"):  # the same flight through PWM and MAVLink's float32
            assert abs(e.params[k] - f.params[k]) < 0.5 * f.std_corrected[k], (m.index, k)


@pytest.mark.parametrize("argv, needles", [
    (["replay", "nope.tlog", "--to", "udpout:127.0.0.1:14999"], ("nope.tlog", "no such file")),
    (["replay", str(LOG), "--to", "nonsense"], ("nonsense", "not a connection")),
    (["replay", str(LOG), "--to", "udpout:127.0.0.1"], ("udpout:127.0.0.1", "HOST:PORT")),
    (["replay", str(LOG), "--to", "udpout:127.0.0.1:14999", "--speed", "0"], ("--speed 0",)),
    (["replay", str(LOG), "--to", "udpout:127.0.0.1:14999", "--drop", "1.5"], ("--drop 1.5",)),
    (["live", "nonsense"], ("nonsense", "not a connection")),
    (["live", "udpin:127.0.0.1:14999", "--target", "Cmq"], ("--target Cmq", "PARAM:PCT")),
    (["live", "udpin:127.0.0.1:14999", "--target", "Nope:5"], ("--target Nope:5",)),
    (["live", "--target", "Cmq:5", "udpin:127.0.0.1:14999"], ("required: CONNECTION",)),  # --target took it
    (["live", "udpin:127.0.0.1:14999", "--idle-exit", "0"], ("--idle-exit 0",)),
    (["live", "udpin:127.0.0.1:14999", "--discriminate", "nope"], ("--discriminate 'nope'", "unknown effect")),
])
def test_bad_input_is_one_line(argv, needles, capsys):
    one_line_exit_2(argv, capsys, *needles)


def test_live_on_a_port_in_use_says_so(tmp_path):
    from indicial.model import Aircraft
    from indicial.pipeline.live import LiveOptions, LiveSession

    port = free_udp_port()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", port))
        with pytest.raises(ValueError, match=f"udpin:127.0.0.1:{port}: cannot open"):
            LiveSession(f"udpin:127.0.0.1:{port}", LiveOptions(aircraft=Aircraft.load("paper-table3"),
                                                                out_dir=tmp_path), lambda k, p: None)


@pytest.mark.parametrize("log, has_nz", [("cruise_a.bin", True), ("cruise_c.ulg", False)])
def test_a_log_without_an_accelerometer_sends_no_made_up_one(log, has_nz):
    """q goes in HIGHRES_IMU with nz where the log has nz, else in ATTITUDE.pitchspeed at q's own times: a
    constant zacc would be read as nz and fitted."""
    from indicial.ingest.formats.tlog.layout import dialect
    from indicial.pipeline.replay_packets import load_recording

    rec = load_recording(SAMPLES / log)
    mav = dialect().MAVLink(None)
    kinds = [mav.decode(bytearray(raw)).get_type() for raw in rec.packets]
    assert ("HIGHRES_IMU" in kinds) is has_nz
    sent = {"ATTITUDE", "AOA_SSA", "SERVO_OUTPUT_RAW", "VFR_HUD", "SCALED_PRESSURE", "HEARTBEAT", "PARAM_VALUE"}
    assert sent <= set(kinds)
