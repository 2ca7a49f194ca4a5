"""pipeline.usable: what a hostile log's channels and SYSID windows become (warnings, a shorter record)."""

from __future__ import annotations

import numpy as np
from indicial.ingest import Channel
from indicial.pipeline.usable import usable_channels, usable_windows


def ch(name: str, t: np.ndarray) -> Channel:
    return Channel(name=name, time_s=t, values=np.sin(t), unit="-", source=f"T.{name}")


T = np.arange(0.0, 100.0, 0.02)


def test_a_corrupted_stamp_far_away_is_a_clock_jump_not_an_empty_span() -> None:
    de_t = T.copy()
    de_t[:3] = 2147.487e6  # three packets stamped ~25 days later (the tlog)
    u = usable_channels({"de": ch("de", de_t), "q": ch("q", T), "alpha": ch("alpha", T)}, 0.0)
    assert u.span_s is not None and u.span_s[0] >= T[3] - 1e-9 and u.span_s[1] == T[-1]
    assert any("clock jumps" in w for w in u.warnings) and any("backwards" in w for w in u.warnings)


def test_a_channel_that_stops_mid_flight_is_left_out_instead_of_shortening_the_record() -> None:
    u = usable_channels({"de": ch("de", T), "q": ch("q", T), "airspeed": ch("airspeed", T[T < 30])}, 0.0)
    assert "airspeed" not in u.channels and u.span_s == (T[0], T[-1])
    assert any("airspeed" in w and "covers only" in w for w in u.warnings)


def test_core_channels_with_no_common_time_give_no_span() -> None:
    u = usable_channels({"de": ch("de", T), "q": ch("q", T + 50.5)}, 0.0)
    assert u.span_s == (50.5, T[-1]) or u.span_s is None  # half overlap: the overlap
    apart = usable_channels({"de": ch("de", T[:10]), "q": ch("q", T[10:20])}, 0.0)
    assert apart.span_s is None and "share no time span" in apart.warnings[-1]


def test_a_one_sample_channel_is_left_out() -> None:
    u = usable_channels({"de": ch("de", T), "q": ch("q", T), "rho": ch("rho", T[:1])}, 0.0)
    assert "rho" not in u.channels and any("1 usable samples" in w for w in u.warnings)


def test_sysid_windows_of_no_length_are_dropped_and_long_ones_cut() -> None:
    kept, said = usable_windows([(47.0, 47.0), (10.0, 20.0), (90.0, 130.0), (200.0, 210.0)], (0.0, 100.0), 0.0)
    assert kept == [(10.0, 20.0), (90.0, 100.0)]
    assert len(said) == 3 and "no length" in said[0] and "cut" in said[1] and "outside" in said[2]
