"""`indicial live` over the loopback (issue 28): a sample log replayed into it as a MAVLink stream.

- The done criterion, as two processes: `replay cruise_b.tlog --to udpout:... --speed 20` into
  `live udpin:... --idle-exit 1 --json`: every maneuver identify finds, with estimates within a tenth
  of identify's corrected std; a decision after each and a final one; the stop rule fires on the
  maneuver after which the target is met (the target set between two of the ensemble's values, the
  ensemble computed here from identify's own results); the recorded tlog identifies like the original.
- A lossy link (5 % of the packets dropped at random, 2 % reordered): warnings, no crash, no maneuver
  that the flight did not fly, and the estimates those of identify on the recording.
- A stream that stops during a maneuver: the maneuvers before it identified, that one not, and said.
- Memory: the ring stays bounded over a replayed hour (fed in-process) and over a looped replay.
- Ctrl-C: exit 130, a summary and a final decision, and a tlog whose every record is whole.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from testbed.live_loopback import (
    SAMPLES,
    LiveProcess,
    LiveThread,
    cli,
    free_udp_port,
    ndjson,
    replay_thread,
    worst_std,
)

# One xdist worker for the file (make test: --dist loadgroup): its module fixtures are the expensive part,
# and split over two workers each built them.
pytestmark = pytest.mark.xdist_group("live")

LOG = SAMPLES / "cruise_b.tlog"
TOL_STD = 0.1


@pytest.fixture(scope="module")
def reference(cli_run):
    """identify on the sample log: what live must equal (worked out while live starts, in ``cli_run``)."""
    return cli_run["reference"]


def cumulative_pct(results, param="Cmq", model="unsteady"):
    """The error bar of the weighted mean of the first k maneuvers, in % of it (widened by the Birge ratio)."""
    out = []
    for k in range(1, len(results) + 1):
        v = np.array([m.estimates[model].params[param] for m in results[:k]])
        s = np.array([m.estimates[model].std_corrected[param] for m in results[:k]])
        w = s**-2
        mean = np.sum(w * v) / np.sum(w)
        birge = np.sqrt(np.sum(w * (v - mean) ** 2) / (k - 1)) if k > 1 else 1.0
        out.append(100 * max(1.0, birge) / np.sqrt(np.sum(w)) / abs(mean))
    return out


#: the Cmq error bar [%] the stop rule is set to: between the ensemble's after the multisine (2.2 %) and after
#: the chirp (1.3 %), checked against identify's own results below (``cli_run``)
TARGET_PCT = 1.75


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    """The two commands of the done criterion, each in its own process, with a target met after maneuver 3.

    Live starts first (its imports and the design take seconds) while identify gives the reference here."""
    import subprocess

    from indicial.model import Aircraft
    from indicial.pipeline import identify_log

    out = tmp_path_factory.mktemp("live")
    port = free_udp_port()
    live = LiveProcess([f"udpin:127.0.0.1:{port}", "--idle-exit", "1", "--json", "--out", str(out),
                        "--target", f"Cmq:{TARGET_PCT}"], out)
    reference = identify_log(LOG, Aircraft.load("paper-table3"))
    pct = cumulative_pct(reference.maneuvers)
    assert pct[3] < TARGET_PCT < pct[2], pct  # the target is met first after the chirp, #3
    t0 = time.monotonic()
    rep = subprocess.run(cli("replay", str(LOG), "--to", f"udpout:127.0.0.1:{port}", "--speed", "20"),
                         capture_output=True, text=True, timeout=60)
    code, stdout, err = live.finish()
    return {"code": code, "docs": ndjson(stdout), "err": err, "replay": rep, "out": out,
            "wall_s": time.monotonic() - t0, "target": TARGET_PCT, "reference": reference}


def test_live_prints_each_maneuver_as_identify_does(cli_run, reference):
    assert cli_run["code"] == 0 and cli_run["replay"].returncode == 0, (cli_run["err"], cli_run["replay"].stderr)
    maneuvers = [d for d in cli_run["docs"] if d["type"] == "maneuver"]
    assert [m["input"] for m in maneuvers] == [m.input for m in reference.maneuvers]
    for got, ref in zip(maneuvers, reference.maneuvers):
        assert got["index"] == ref.index
        assert abs(got["t_start_s"] - ref.t_start_s) < 0.05 and abs(got["t_end_s"] - ref.t_end_s) < 0.05
        print(f"maneuver {ref.index}: live - identify = {worst_std(got, ref):.3f} std at most, "
              f"identified {got['settled_after_s']:.2f} s after it settled")
        assert worst_std(got, ref) < TOL_STD, (ref.index, worst_std(got, ref))
        # within a second of settling at the flight's pace; at 20x the receiving thread takes the
        # interpreter 20 times as often as in flight, and this machine's cores are shared: 2 s
        assert got["settled_after_s"] < 2.0
    assert "Traceback" not in cli_run["err"]


def test_live_decides_after_each_maneuver_and_the_stop_rule_fires_when_met(cli_run):
    docs = cli_run["docs"]
    decisions = [d for d in docs if d["type"] == "decision" and not d["final"]]
    assert len(decisions) == 6
    assert [d["enough"] for d in decisions] == [False, False, False, True, True, True], [d["text"] for d in decisions]
    assert decisions[2]["text"].startswith("not yet: fly chirp") and "SID_AXIS=11" in decisions[2]["text"]
    assert decisions[3]["text"].startswith("enough: Cmq +-")
    assert docs[-1]["type"] == "decision" and docs[-1]["final"] and docs[-1]["enough"]
    ratio = decisions[3]["params"]["Cmq"]["ratio_to_target"]
    assert ratio <= 1 < decisions[2]["params"]["Cmq"]["ratio_to_target"]
    err = cli_run["err"]
    assert "SET_MESSAGE_INTERVAL: ATTITUDE accepted" in err and "75 parameters read" in err


def test_the_recorded_tlog_identifies_like_the_original(cli_run, reference):
    from indicial.model import Aircraft
    from indicial.pipeline import identify_log

    (tlog,) = cli_run["out"].glob("live-*.tlog")
    rec = identify_log(tlog, Aircraft.load("paper-table3"))
    assert [m.input for m in rec.maneuvers] == [m.input for m in reference.maneuvers]
    live = [d for d in cli_run["docs"] if d["type"] == "maneuver"]
    for got, ref, mine in zip(rec.maneuvers, reference.maneuvers, live):
        doc = got.to_dict(str(tlog))
        assert worst_std(doc, ref) < TOL_STD
        assert worst_std(mine, got) < 0.02  # live is identify on what it recorded


def test_a_lossy_reordering_link_warns_and_never_gives_a_wrong_maneuver(tmp_path, manifest):
    from indicial.model import Aircraft
    from indicial.pipeline import identify_log

    port = free_udp_port()
    truth = next(e for e in manifest["logs"] if e["file"] == LOG.name)["maneuvers"]
    with LiveThread(port, tmp_path, idle_exit_s=1.0) as live:
        replay_thread(LOG, port, speed=50, drop=0.05, reorder=0.02, seed=0).join(30)
        summary = live.wait()
    assert 0.03 < summary.lost / summary.counted < 0.08  # the link's count of what was lost
    assert any("lost" in w for w in summary.warnings)
    assert len(summary.maneuvers) + len(summary.rejected) == 6 and len(summary.maneuvers) >= 3
    for item in summary.maneuvers:
        m = item.result
        flown = [t for t in truth if t["input"] == m.input and m.t_start_s < t["t_start_s"] < m.t_end_s]
        assert flown, (m.input, m.t_start_s)  # a maneuver that was flown, of the type flown
    rec = identify_log(summary.recording, Aircraft.load("paper-table3"))
    by_start = {round(m.t_start_s): m for m in rec.maneuvers}
    for item in summary.maneuvers:
        ref = by_start[round(item.result.t_start_s)]
        assert worst_std(item.result.to_dict("live"), ref) < TOL_STD
    # the ones vetting rejects (a gap in the input) are identify's on the recording, their reasons on its clock
    assert [(r.input, round(r.t_start_s), r.reason) for r in summary.rejected] == [
        (r.input, round(r.t_start_s), r.reason) for r in rec.rejected]
    print(f"lossy link: {len(summary.maneuvers)} identified, {len(summary.rejected)} rejected")


def test_a_stream_that_stops_mid_maneuver_is_said_not_identified(tmp_path):
    port = free_udp_port()
    with LiveThread(port, tmp_path, idle_exit_s=1.0) as live:
        replay_thread(LOG, port, speed=40, stop_after_s=33.0).join(30)  # inside the multisine (26.7-38.7 s)
        summary = live.wait()
    assert [m.result.input for m in summary.maneuvers] == ["3211", "doublet"]
    assert any("stopped during" in w for w in summary.warnings), summary.warnings
    assert summary.recording.stat().st_size > 0


def test_the_ring_stays_bounded_over_a_replayed_hour():
    from indicial.pipeline.live import MAX_RATE, ring_span_s
    from indicial.pipeline.live_record import Ring
    from indicial.pipeline.settings import Settings

    span = ring_span_s(Settings())
    ring = Ring(span, int(span * MAX_RATE))
    raw = bytes(40)
    rate = 200  # packets a second of flight, every stream together
    for k in range(3600 * rate):  # an hour of flight
        ring.add(k / rate, k, raw)
    st = ring.stats()
    assert st.packets <= span * rate + 1 and st.span_s <= span and st.max_packets_seen <= span * rate + 1


def test_memory_stays_bounded_over_a_looped_replay(tmp_path):
    from indicial.pipeline.live import ring_span_s
    from indicial.pipeline.settings import Settings

    def rss_mb() -> float:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20

    port = free_udp_port()
    with LiveThread(port, tmp_path, idle_exit_s=0.5) as live:
        # bounded by flight time, not wall time: on a loaded machine 2.6 s of wall flew 168 s, not 200
        rep = replay_thread(LOG, port, speed=100, loop=True, stop_after_s=230.0)
        time.sleep(1.2)  # the first loop's ring filled (84 s of flight)
        rss_first = rss_mb()
        rep.join(30)
        summary = live.wait()
    flown = live.session.ring.latest_s - live.session.link.state.first_vehicle_s
    per_s = 12929 / 98.1  # the log's packets per second of flight
    assert summary.ring.resets == 0  # the loops move the vehicle clock on: one long flight
    assert flown > 200 and summary.ring.max_packets_seen < 1.15 * ring_span_s(Settings()) * per_s
    grew = rss_mb() - rss_first
    print(f"looped replay: {flown:.0f} s of flight, ring at most {summary.ring.max_packets_seen} packets, "
          f"RSS {rss_first:.0f} MB after the first loop, {grew:+.1f} MB at the end")
    assert grew < 40


def test_ctrl_c_leaves_a_complete_tlog(tmp_path):
    from indicial.ingest.formats.tlog.walk import index_records

    port = free_udp_port()
    live = LiveProcess([f"udpin:127.0.0.1:{port}", "--json", "--out", str(tmp_path)], tmp_path)
    rep = replay_thread(LOG, port, speed=20, max_wall_s=1.5)  # no longer than the test needs it
    time.sleep(1.0)  # mid-flight (20 s of it)
    live.p.send_signal(signal.SIGINT)
    code, stdout, text = live.finish(30)
    rep.join(30)
    assert code == 130
    assert "ended: interrupted" in text and "Traceback" not in text
    (tlog,) = tmp_path.glob("live-*.tlog")
    starts, issues = index_records(tlog.read_bytes(), str(tlog))
    assert issues == [] and starts.size > 1000
    said = int(text.split("recorded ")[1].split(" packets")[0])
    assert said == starts.size  # every packet it counted is in the file, each record whole
    docs = ndjson(stdout)
    assert docs and docs[-1]["type"] == "decision" and docs[-1]["final"]


def test_sigterm_ends_live_as_ctrl_c_does():
    """A terminal closed or a service stopped (SIGTERM) takes Ctrl-C's path: the KeyboardInterrupt that the
    test above follows to a closed tlog and a summary."""
    from indicial.pipeline.cli.live import _terminate_as_interrupt

    before = signal.getsignal(signal.SIGTERM)
    seen = []
    signal.signal(signal.SIGTERM, lambda *a: seen.append(a))  # what stays if the handler is not installed
    try:
        _terminate_as_interrupt()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1)  # the handler runs at the next bytecode; never this long
    finally:
        signal.signal(signal.SIGTERM, before)


@pytest.mark.parametrize("answer, waited_s, falls_back", [(0, 0.1, False), (3, 0.1, True), (None, 2.5, True)])
def test_stream_rates_are_asked_and_refusal_falls_back_to_data_streams(answer, waited_s, falls_back, tmp_path):
    """SET_MESSAGE_INTERVAL for each stream at its rate; refused (MAV_RESULT 3) or unanswered, REQUEST_DATA_STREAM;
    the parameters asked by name in batches."""
    from indicial.ingest.formats.tlog.layout import dialect
    from indicial.pipeline.live_link import DATA_STREAMS, PARAMS, STREAMS, LinkThread
    from indicial.pipeline.live_record import Ring, TlogRecorder

    enc, dec = dialect().MAVLink(None, srcSystem=1, srcComponent=1), dialect().MAVLink(None)
    calls: list[tuple[str, tuple]] = []

    class Mav:
        def __getattr__(self, name):
            return lambda *a: calls.append((name, a))

    class Conn:
        mav = Mav()

    def msg(m):
        return dec.decode(bytearray(m.pack(enc)))

    recorder = TlogRecorder(tmp_path / "x.tlog")
    link = LinkThread(Conn(), recorder, Ring(10.0, 1000), idle_exit_s=None, duration_s=None)
    link._take(msg(enc.heartbeat_encode(1, 3, 0, 0, 4)))
    link._requests(0.0)
    asked = {a[4]: 1e6 / a[5] for n, a in calls if n == "command_long_send" and a[2] == 511}
    assert asked == {mid: rate for mid, rate in STREAMS.values()}
    if answer is not None:
        for _ in STREAMS:
            link._take(msg(enc.command_ack_encode(511, answer)))
    calls.clear()
    link._requests(waited_s)
    streams = {a[2]: a[3] for n, a in calls if n == "request_data_stream_send"}
    assert link.state.fallback is falls_back and streams == (DATA_STREAMS if falls_back else {})
    params = [a[2].decode() for n, a in calls if n == "param_request_read_send"]
    assert params == list(PARAMS[:20])
    recorder.close()


def test_a_failing_fit_is_said_and_the_flight_goes_on(tmp_path, monkeypatch):
    """A bug or a numerical failure in one maneuver's fit is a warning; the others are identified."""
    import indicial.pipeline.live as live_mod

    real = live_mod.fit_record
    calls = []

    def flaky(rec, *a, **k):
        calls.append(rec)
        if len(calls) == 2:
            raise FloatingPointError("made to fail")
        return real(rec, *a, **k)

    monkeypatch.setattr(live_mod, "fit_record", flaky)
    port = free_udp_port()
    with LiveThread(port, tmp_path, idle_exit_s=0.5) as live:
        replay_thread(LOG, port, speed=50).join(30)
        summary = live.wait()
    # the doublet (14.5 s) failed; the flight went on: those after it were identified (a loaded machine may
    # drop packets at 50x and cost one of them a gap, so not all are required)
    starts = [m.result.t_start_s for m in summary.maneuvers]
    assert not any(13 < t < 16 for t in starts) and len(starts) >= 4 and max(starts) > 80, starts
    assert any("could not be fitted (FloatingPointError: made to fail)" in w for w in summary.warnings)


def test_duration_ends_a_session_without_data(tmp_path):
    """`--duration S` ends live after S seconds even when nothing came: an empty tlog, no decision, a reason."""
    live = LiveThread(free_udp_port(), tmp_path, duration_s=0.5)
    with live:
        summary = live.wait(10)
    assert summary.ended == "0.5 s (--duration)" and summary.packets == 0 and summary.decision is None
    assert summary.recording.exists() and summary.recording.stat().st_size == 0


def test_packets_before_the_first_clock_stay_in_the_ring():
    """A HEARTBEAT or VFR_HUD before any packet with a clock is kept (aged from the first clock), not dropped:
    the ring is then the recording itself until it is full."""
    from indicial.pipeline.live_record import Ring

    ring = Ring(10.0, 1000)
    ring.add(None, 1, b"hb")
    ring.add(0.0, 2, b"att")
    ring.add(5.0, 3, b"att")
    data, pruned, _ = ring.snapshot()
    assert len(ring) == 3 and not pruned and data.endswith(b"hb" + bytes(7) + b"\x02att" + bytes(7) + b"\x03att")
    ring.add(10.5, 4, b"att")
    assert len(ring) == 2 and ring.stats().pruned == 2  # the heartbeat and the first attitude, 10 s on


def test_a_record_is_said_only_once_it_is_identifys(tmp_path):
    """The settle rule, without the network: the sample log's packets fed to the ring in order, a pass every
    second of its clock and every 0.2 s while the chirp begins (the detected start of a maneuver moves back
    for about a second as its trim window fills, and with it the end of the record before). Each record
    said must be identify's: here the multisine's, which ends where the chirp begins."""
    import struct as _struct

    from indicial.ingest.formats.tlog.walk import _record_end, index_records
    from indicial.model import Aircraft
    from indicial.pipeline import identify_log
    from indicial.pipeline.live import LiveOptions, LiveSession
    from indicial.pipeline.live_link import vehicle_time

    ac = Aircraft.load("paper-table3")
    ref = identify_log(LOG, ac)
    buf = LOG.read_bytes()
    starts, _ = index_records(buf, str(LOG))
    session = LiveSession(f"udpin:127.0.0.1:{free_udp_port()}", LiveOptions(aircraft=ac, out_dir=tmp_path),
                          lambda k, p: None)
    from indicial.ingest.formats.tlog.layout import dialect

    mav = dialect().MAVLink(None)
    last = float("-inf")
    try:
        for s in starts.tolist():
            raw = buf[s + 8:_record_end(buf, s)]
            msg = mav.decode(bytearray(raw))
            stamp = _struct.unpack(">Q", buf[s:s + 8])[0]
            if msg.get_type() == "PARAM_VALUE":
                session.ring.add(None, stamp, raw, param=msg.param_id)
                continue
            t = vehicle_time(msg)
            session.ring.add(t, stamp, raw)
            step = 0.2 if 52.0 < session.ring.latest_s < 56.0 else 1.0
            if session.ring.latest_s - last >= step:
                last = session.ring.latest_s
                session.identify_pass(final=False)
            if session.ring.latest_s > 62.0:  # the multisine said (it settles about 57 s)
                break
    finally:
        session.conn.close()
        session.recorder.close()
    said = [d.result for d in session.done]
    assert [m.input for m in said] == ["3211", "doublet", "multisine"]
    # to a grid sample (20 ms): detection's noise figures are the whole data's medians, so that the next
    # maneuver's start, and a record's end, can move by a sample as the flight goes on
    step = 1.0 / 50.0 + 1e-6
    for got, want in zip(said, ref.maneuvers):
        assert abs(got.t_start_s - want.t_start_s) <= step and abs(got.t_end_s - want.t_end_s) <= step, (got, want)


def test_maneuvers_are_said_in_time_order_and_a_record_that_keeps_moving_holds_none_back(tmp_path, monkeypatch):
    """The settle rule's order, on snapshots made by hand: the first record's end moves every pass (a
    chirp whose end is found a grid sample later or earlier on each snapshot), the second holds still and
    settles first. It is said only after the first; and the first, still moving OVERDUE_S after it
    settled, is said as it stands, then the second."""
    from types import SimpleNamespace

    import numpy as np
    from indicial.model import Aircraft
    from indicial.pipeline import live as live_mod
    from indicial.pipeline.live import LiveOptions, LiveSession

    session = LiveSession(f"udpin:127.0.0.1:{free_udp_port()}",
                          LiveOptions(aircraft=Aircraft.load("paper-table3"), out_dir=tmp_path), lambda k, p: None)
    clock = {"end": 0.0, "pass": 0}

    def record(start: float, end: float, kind: str) -> SimpleNamespace:
        return SimpleNamespace(detected=SimpleNamespace(input_start_s=start + 1.0, t_start_s=start), t_start_s=start,
                               t_end_s=end, accepted=True, input=kind, reason="")

    def snapshot(final: bool):
        clock["pass"] += 1
        wobble = 0.02 * (clock["pass"] % 2)  # the chirp's end, one grid sample back and forth
        recs = (record(10.0, 40.0 + wobble, "chirp"), record(41.0, 44.0, "3211"))
        grid = SimpleNamespace(time_s=np.arange(0.0, clock["end"], 0.02))
        return SimpleNamespace(grid=grid, records=recs, clock_origin_s=0.0, t0_s=0.0), False

    said: list[tuple[float, str]] = []
    monkeypatch.setattr(session, "_extract", snapshot)
    monkeypatch.setattr(session, "_said", lambda ext, rec, found: said.append((clock["end"], rec.input)))
    wait = live_mod.SETTLE_S + session.opts.settings.detection.trim_window_s / 2
    try:
        for end in np.arange(41.0, 70.0, live_mod.PASS_S):
            clock["end"] = float(end)
            session.identify_pass(final=False)
    finally:
        session.conn.close()
        session.recorder.close()
    assert [kind for _, kind in said] == ["chirp", "3211"]
    (t_chirp, _), (t_3211, _) = said
    # the chirp once its end is OVERDUE_S past settling (not before: a record that moves is waited for)
    assert 40.0 + wait + live_mod.OVERDUE_S <= t_chirp <= 40.0 + wait + live_mod.OVERDUE_S + 2 * live_mod.PASS_S
    # settled itself at 44 + wait, before the chirp was taken: it waited for the chirp, no longer
    assert t_3211 == t_chirp
