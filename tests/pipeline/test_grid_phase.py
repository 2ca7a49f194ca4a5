"""The common grid's points fall on the pitch rate's own samples (the autopilot's clock), not where a stream
placed from receive times happens to start: a tlog's VFR_HUD carries no stamp, so its first sample moves
with the link's delays, and a grid started there moves every record (live's recording at 20x put it
4.6 ms off the original's, 0.09 of a std on a Cmde)."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
from indicial.model import Aircraft
from indicial.pipeline import extract_log
from pymavlink.dialects.v20 import ardupilotmega as mavlink

LOG = Path(__file__).resolve().parents[2] / "sample_logs" / "cruise_b.tlog"


def _late_vfr_hud(src: Path, dst: Path, drop_s: float, delay_s: float) -> None:
    """The tlog with its VFR_HUD packets of the first ``drop_s`` left out and the rest received ``delay_s``
    later (tlog framing: an 8-byte big-endian microsecond receive time, then the MAVLink packet)."""
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    data, out, i = src.read_bytes(), bytearray(), 0
    t_first = None
    while i + 8 < len(data):
        (t_us,) = struct.unpack(">Q", data[i:i + 8])
        j = i + 8
        length = data[j + 1] + (12 if data[j] == 0xFD else 8) + (13 if data[j] == 0xFD and data[j + 2] & 1 else 0)
        packet = data[j:j + length]
        msg = mav.parse_char(packet)
        t_first = t_us if t_first is None else t_first
        if msg is not None and msg.get_type() == "VFR_HUD":
            if (t_us - t_first) / 1e6 < drop_s:
                i = j + length
                continue
            t_us += round(delay_s * 1e6)
        out += struct.pack(">Q", t_us) + packet
        i = j + length
    dst.write_bytes(bytes(out))


def test_the_grid_lies_on_the_pitch_rates_samples_whatever_the_slow_streams_start(tmp_path: Path) -> None:
    ac = Aircraft.load("paper-table3")
    late = tmp_path / "late_vfr_hud.tlog"
    _late_vfr_hud(LOG, late, drop_s=1.0, delay_s=0.007)
    for path in (LOG, late):
        ex = extract_log(path, ac)
        q = ex.channels["q"].time_s - ex.clock_origin_s
        rate = ex.grid.rate_hz
        steps = (ex.grid.time_s[0] - q[0]) * rate
        assert abs(steps - round(steps)) < 1e-6, (path.name, steps)
    a, b = extract_log(LOG, ac), extract_log(late, ac)
    assert b.grid.time_s[0] > a.grid.time_s[0]  # the late airspeed starts the overlap later ...
    # ... yet the records are cut on the same grid points, so their samples are the same
    q0, rate = a.channels["q"].time_s[0] - a.clock_origin_s, a.grid.rate_hz
    for ra, rb in zip(a.records, b.records, strict=True):
        ka, kb = (np.rint((r.time_s - q0) * rate).astype(int) for r in (ra, rb))  # grid point numbers
        common = np.intersect1d(ka, kb)
        assert common.size > 0.9 * ka.size
        np.testing.assert_allclose(ra.values["q"][np.isin(ka, common)], rb.values["q"][np.isin(kb, common)], atol=1e-9)
