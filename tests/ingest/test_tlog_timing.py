"""tlog stream timing: messages without a time field (VFR_HUD, WIND, HEARTBEAT, STATUSTEXT) on
the vehicle clock when the telemetry link delivers in bursts (issue 22 item 3).

The logs are written by pymavlink's own encoder (as ``foreign_logs``), not by
``synth.writers.tlog``. The vehicle sends on a 400 Hz scheduler: ATTITUDE 50 Hz,
SERVO_OUTPUT_RAW 25 Hz, SCALED_PRESSURE 10 Hz, SYSTEM_TIME 2 Hz (timestamped), VFR_HUD and
WIND 4 Hz, HEARTBEAT 1 Hz and one STATUSTEXT (no time field), each carrying its sample number
so that its true send time can be looked up. The ground station's clock runs 100 ppm fast
with a slow wander. ``bursts``: a radio releases everything pending every 100-250 ms, after
5-40 ms of latency, and the ground station stamps a burst's packets 20 us apart.
``smooth``: each packet is stamped as it arrives, 3 ms plus an exponential 1.5 ms.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from indicial.ingest.formats.tlog import ADAPTER as tlog

from ..conftest import assert_same_topics

SPAN_S = 120.0
BOOT_S = 300.0  # vehicle time of the first packet [s since boot]
UNIX0_US = 1_767_225_600_000_000
TICK_S = 0.0025  # the scheduler's period
DRIFT = 100e-6  # the ground station's clock runs this much fast
SLOW_HZ = 4.0  # VFR_HUD and WIND
STREAMS = {"ATTITUDE": 50.0, "SERVO_OUTPUT_RAW": 25.0, "SCALED_PRESSURE": 10.0, "SYSTEM_TIME": 2.0,
           "VFR_HUD": SLOW_HZ, "WIND": SLOW_HZ, "HEARTBEAT": 1.0}
TEXT_AT_S = 61.0


def _message(m: Any, name: str, i: int, t: float) -> Any:
    """Packet ``i`` of stream ``name`` sent at vehicle time ``t`` [s since boot]; the untimestamped
    ones carry ``i`` in a field."""
    ms, us = int(t * 1e3), int(t * 1e6)  # truncated, as AP_HAL::millis()/micros()
    if name == "ATTITUDE":
        return m.MAVLink_attitude_message(ms, 0.01, 0.05, 1.0, 0.0, 0.0, 0.0)
    if name == "SERVO_OUTPUT_RAW":
        return m.MAVLink_servo_output_raw_message(us & 0xFFFFFFFF, 0, 1500, 1500, 1200, 1500, *[0] * 12)
    if name == "SCALED_PRESSURE":
        return m.MAVLink_scaled_pressure_message(ms, 870.0, 1.2, 1200)
    if name == "SYSTEM_TIME":
        return m.MAVLink_system_time_message(UNIX0_US + us, ms)
    if name == "VFR_HUD":
        return m.MAVLink_vfr_hud_message(25.0, 25.0, 90, 50, float(i), 0.0)
    if name == "WIND":
        return m.MAVLink_wind_message(float(i), 3.0, 0.0)
    if name == "HEARTBEAT":
        return m.MAVLink_heartbeat_message(1, 3, 129, i, 4, 3)  # FIXED_WING, ARDUPILOT; custom_mode = i
    return m.MAVLink_statustext_message(6, b"SystemID Starting: axis=5", 0, 0)


def _send_times(rng: np.random.Generator) -> list[tuple[float, int, str, int]]:
    """(send time [s since boot], stream rank, stream, sample number), in the order sent."""
    out = []
    for rank, (name, hz) in enumerate(STREAMS.items()):
        nominal = BOOT_S + rng.uniform(0, 1.0 / hz) + np.arange(0.0, SPAN_S, 1.0 / hz)
        # the scheduler sends at the first tick after a stream falls due, sometimes a tick late
        tick = np.ceil(nominal / TICK_S) + rng.integers(0, 2, nominal.size)
        out += [(float(k * TICK_S), rank, name, i) for i, k in enumerate(tick)]
    out.append((float(np.ceil((BOOT_S + TEXT_AT_S) / TICK_S) * TICK_S), len(STREAMS), "STATUSTEXT", 0))
    return sorted(out)


def _receive_s(send: np.ndarray, link: str, rng: np.random.Generator) -> np.ndarray:
    """Ground-station receive times [s after UNIX0, its own clock] of packets sent at ``send`` (in order)."""
    if link == "bursts":
        releases = send[0] + np.cumsum(rng.uniform(0.10, 0.25, int(SPAN_S / 0.1) + 10))
        k = np.searchsorted(releases, send)  # the first release after the packet was written
        latency = rng.uniform(0.005, 0.040, releases.size)
        first = np.concatenate([[True], np.diff(k) > 0])
        within = np.arange(send.size) - np.maximum.accumulate(np.where(first, np.arange(send.size), 0))
        arrive = releases[k] + latency[k] + 20e-6 * within
    else:
        arrive = np.maximum.accumulate(send + 0.003 + rng.exponential(0.0015, send.size))
    t = arrive - BOOT_S
    return t * (1 + DRIFT) + 0.002 * np.sin(2 * np.pi * t / 400.0)


def write_timing_tlog(path: Path, link: str, seed: int = 7) -> dict[str, np.ndarray]:
    """The tlog; returns each stream's true send times [s since boot], by sample number."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    rng = np.random.default_rng(seed)
    sent = _send_times(rng)
    rx = _receive_s(np.array([s for s, *_ in sent]), link, rng)
    truth: dict[str, list[float]] = {}
    with path.open("wb") as fh:
        mav = mavlink.MAVLink(fh, srcSystem=1, srcComponent=1)
        for (t, _, name, i), r in zip(sent, rx):
            fh.write(struct.pack(">Q", UNIX0_US + int(round(r * 1e6))))
            mav.send(_message(mavlink, name, i, t))  # the encoder writes the packet to the file itself
            truth.setdefault(name, []).append(t)
    return {k: np.array(v) for k, v in truth.items()}


@pytest.fixture(scope="module", params=["bursts", "smooth"])
def case(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, Path, dict]:
    path = tmp_path_factory.mktemp("timing") / f"{request.param}.tlog"
    return request.param, path, write_timing_tlog(path, request.param)


def _placed(log: Any, name: str, truth: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(placed, true) send times [s] of stream ``name``'s samples, matched by their sample number."""
    topic = log.topics[name]
    number = {"VFR_HUD": "alt", "WIND": "direction", "HEARTBEAT": "custom_mode"}[name]
    i = np.asarray(topic.columns[number]).astype(int)
    return topic.time_s, truth[name][i]


def test_the_bursts_are_real(case: tuple[str, Path, dict]) -> None:
    """Receive times alone give the symptom of the issue: intervals far from 0.25 s."""
    link, path, _ = case
    rx = np.diff(tlog.read(path).topics["VFR_HUD"].columns["rx_unix_time_s"])
    if link == "bursts":
        assert np.mean(np.abs(rx - 1 / SLOW_HZ) > 0.05) > 0.3 and rx.max() > 0.4 and rx.min() < 0.1
    else:
        assert np.abs(rx - 1 / SLOW_HZ).max() < 0.02


@pytest.mark.parametrize("name", ["VFR_HUD", "WIND"])
def test_slow_streams_on_the_vehicle_clock(case: tuple[str, Path, dict], name: str) -> None:
    link, path, truth = case
    log = tlog.read(path)
    placed, true = _placed(log, name, truth)
    err = placed - true
    interval = 1 / SLOW_HZ
    # bursts: within the spacing of the anchors (ATTITUDE: 20 ms), not the 100-250 ms of the bursts;
    # smooth: the packet's own excess delay (exponential, 1.5 ms mean)
    assert np.abs(err).max() < 0.1 * interval, (link, name, np.abs(err).max())
    assert np.mean(np.abs(err)) < 0.01, (link, name, np.mean(np.abs(err)))
    # the clock drift (100 ppm: 12 ms over the log) is tracked, not one offset for the log
    early, late = err[true < true[0] + 20], err[true > true[-1] - 20]
    assert abs(late.mean() - early.mean()) < 0.003, (link, name, late.mean() - early.mean())
    dt = np.diff(placed)
    assert (placed.size - 1) / (placed[-1] - placed[0]) == pytest.approx(SLOW_HZ, rel=0.01)
    assert np.median(dt) == pytest.approx(interval, rel=0.04)
    assert log.topics[name].rate_hz == pytest.approx(SLOW_HZ, rel=0.04)
    assert dt.min() > 0.5 * interval and dt.max() < 1.5 * interval  # no spurious gaps (> 3x), no bunching


def test_heartbeat_and_text_placed(case: tuple[str, Path, dict]) -> None:
    link, path, truth = case
    log = tlog.read(path)
    placed, true = _placed(log, "HEARTBEAT", truth)
    limit = 0.1 * 1 / SLOW_HZ  # as VFR_HUD and WIND
    assert np.abs(placed - true).max() < limit
    [(when, text)] = log.messages
    assert text.startswith("SystemID") and abs(when - truth["STATUSTEXT"][0]) < limit


def test_timestamped_types_keep_their_own_clock(case: tuple[str, Path, dict]) -> None:
    _, path, truth = case
    log = tlog.read(path)
    att = log.topics["ATTITUDE"]
    np.testing.assert_array_equal(att.time_s, att.columns["time_boot_ms"] * 1e-3)
    np.testing.assert_allclose(att.time_s, truth["ATTITUDE"], atol=1e-3)
    np.testing.assert_allclose(log.topics["SERVO_OUTPUT_RAW"].time_s, truth["SERVO_OUTPUT_RAW"], atol=1e-6)
    assert "SYSTEM_TIME" not in log.topics  # read only as a time anchor


def test_fast_read_equals_reference(case: tuple[str, Path, dict]) -> None:
    _, path, _ = case
    fast, ref = tlog.read(path), tlog.read_reference(path)
    assert_same_topics(fast, ref)
    assert fast.messages == ref.messages and fast.issues == ref.issues == ()


def test_aoa_ssa_clock_wraps_as_arduplane_sends_it(tmp_path: Path) -> None:
    """ArduPlane's AOA_SSA.time_usec is the 32-bit ``micros()`` in a uint64 field: it wraps at 2**32 us."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    path = tmp_path / "wrap.tlog"
    t = 2**32 * 1e-6 - 2.0 + np.arange(0, 4.0, 0.1)  # [s since boot] across the wrap
    with path.open("wb") as fh:
        mav = mavlink.MAVLink(fh, srcSystem=1, srcComponent=1)
        for k, tk in enumerate(t):
            for msg in (mavlink.MAVLink_heartbeat_message(1, 3, 129, 0, 4, 3),
                        mavlink.MAVLink_attitude_message(int(tk * 1e3), 0.0, 0.05, 0.0, 0.0, 0.0, 0.0),
                        mavlink.MAVLink_aoa_ssa_message(int(tk * 1e6) & 0xFFFFFFFF, float(k), 0.0)):
                fh.write(struct.pack(">Q", UNIX0_US + int(tk * 1e6) + 5000))
                mav.send(msg)
    aoa = tlog.read(path).topics["AOA_SSA"]
    assert np.any(np.diff(aoa.columns["time_usec"].astype(np.int64)) < 0)  # the payload wrapped ...
    np.testing.assert_allclose(aoa.time_s, t, atol=1e-6)  # ... the time did not
