"""Maneuver detection on hand-built elevator traces with pilot-like variation and noise.

Truth is the span of each input as built. ``Maneuver.input_start_s``/``input_end_s`` are
the detected input and are compared with it directly (within 0.5 s); the analysis window
``t_start_s``/``t_end_s`` adds ``lead_s`` before and the settling time of the pitch
response after, which is checked to lie within the configured settle bounds.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest
from indicial.ingest.flightlog import Channel
from indicial.ingest.signals.maneuvers import DetectionOptions, Maneuver, classify_input, detect_maneuvers
from indicial.ingest.signals.resample import resample
from scipy import signal

from testbed.flights import small_flight

DEG = np.pi / 180
DT = 0.02  # [s] the common grid, 50 Hz
TRIM = -1.5 * DEG  # [rad]


@dataclass(frozen=True)
class Truth:
    start: float
    end: float
    kind: str


def pulses(t: np.ndarray, t0: float, widths: list[float], amps: list[float], ramp: float = 0.06) -> np.ndarray:
    """Alternating pulses with ramped edges (a pilot's stick is not a step)."""
    x = np.zeros_like(t)
    for w, a in zip(widths, amps, strict=True):
        up = np.clip((t - t0) / ramp, 0.0, 1.0)
        down = np.clip((t0 + w - t) / ramp, 0.0, 1.0)
        x += a * np.minimum(up, down)
        t0 += w
    return x


def chirp(t: np.ndarray, t0: float, T: float, f0: float, f1: float, amp: float, sweep: str) -> np.ndarray:
    tc = t - t0
    if sweep == "linear":
        phase = 2 * np.pi * (f0 * tc + 0.5 * (f1 - f0) / T * tc**2)
    else:
        k = f1 / f0
        phase = 2 * np.pi * f0 * T / np.log(k) * (k ** (tc / T) - 1)
    return amp * np.sin(phase) * ((tc >= 0) & (tc <= T))


def schroeder(t: np.ndarray, t0: float, period: float, n_periods: int, harmonics: np.ndarray,
              amp: float) -> np.ndarray:
    """Schroeder-phased multisine (flat power spectrum, low peak factor), peak ``amp``."""
    tc = t - t0
    on = (tc >= 0) & (tc <= period * n_periods)
    k = harmonics
    phases = -np.pi * k * (k - 1) / k.size
    x = np.sum(np.cos(2 * np.pi * k[:, None] / period * tc[on] + phases[:, None]), axis=0)
    out = np.zeros_like(t)
    out[on] = amp * x / np.max(np.abs(x))
    return out


def pitch_rate(t: np.ndarray, de_dev: np.ndarray) -> np.ndarray:
    """A damped short-period-like pitch-rate response (wn 4 rad/s, zeta 0.5)."""
    _, q, _ = signal.lsim(signal.lti([-8.0, -6.4], [1.0, 4.0, 16.0]), de_dev, t)
    return q


def jitter(rng: np.random.Generator, nominal: list[float]) -> list[float]:
    return [w * rng.uniform(0.9, 1.1) for w in nominal]  # pilot timing +-10 %


def amplitudes(rng: np.random.Generator, n: int, amp: float) -> list[float]:
    sign = rng.choice([-1.0, 1.0])
    return [sign * (-1) ** i * amp * rng.uniform(0.75, 1.25) for i in range(n)]  # unequal pulses


@dataclass(frozen=True)
class Flight:
    t: np.ndarray
    de: np.ndarray
    q: np.ndarray
    truth: tuple[Truth, ...]


def build_flight(seed: int, *, quiet: bool = False) -> Flight:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 120.0, DT)
    dev = np.zeros_like(t)
    truth: list[Truth] = []

    def add_pulses(t0: float, nominal: list[float], kind: str, amp: float) -> float:
        widths = jitter(rng, nominal)
        dev[:] += pulses(t, t0, widths, amplitudes(rng, len(widths), amp))
        truth.append(Truth(t0, t0 + sum(widths), kind))
        return t0 + sum(widths)

    if not quiet:
        t_next = add_pulses(10.0, [0.5, 0.5], "doublet", 3.0 * DEG) + rng.uniform(5, 10)
        t_next = add_pulses(t_next, [1.2, 0.8, 0.4, 0.4], "3211", 2.0 * DEG) + rng.uniform(5, 10)
        dev += chirp(t, t_next, 15.0, 0.3, 2.5, 2.0 * DEG, "linear")
        truth.append(Truth(t_next, t_next + 15.0, "chirp"))
        t_next += 15.0 + rng.uniform(5, 10)
        dev += chirp(t, t_next, 12.0, 2.5, 0.25, 2.0 * DEG, "exponential")  # a downward sweep
        truth.append(Truth(t_next, t_next + 12.0, "chirp"))
        t_next += 12.0 + rng.uniform(5, 10)
        dev += schroeder(t, t_next, 6.0, 2, np.arange(2, 16), 2.5 * DEG)
        truth.append(Truth(t_next, t_next + 12.0, "multisine"))
        t_next += 12.0 + rng.uniform(5, 10)
        t_next = add_pulses(t_next, [0.3, 0.3], "doublet", 4.0 * DEG) + rng.uniform(5, 10)
        add_pulses(t_next, [0.9, 0.6, 0.3, 0.3], "3211", 2.5 * DEG)
    de = TRIM + 0.3 * DEG * np.sin(2 * np.pi * t / 200.0) + dev + rng.normal(0.0, 0.03 * DEG, t.size)
    q = pitch_rate(t, dev) + rng.normal(0.0, 0.1 * DEG, t.size)
    return Flight(t, de, q, tuple(truth))


OPTIONS = DetectionOptions()


def check_found(found: tuple[Maneuver, ...], truth: tuple[Truth, ...]) -> None:
    assert [m.input for m in found] == [tr.kind for tr in truth]
    for m, tr in zip(found, truth, strict=True):
        assert abs(m.input_start_s - tr.start) < 0.5 and abs(m.input_end_s - tr.end) < 0.5, (m, tr)
        assert abs(m.t_start_s - tr.start) < 0.5  # the lead is 0.25 s
        settle = m.t_end_s - m.input_end_s
        assert OPTIONS.settle_min_s - DT <= settle <= OPTIONS.settle_max_s + DT
        assert m.accepted and m.reason == "", m.reason


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_every_maneuver_is_found_and_typed(seed: int) -> None:
    fl = build_flight(seed)
    found = detect_maneuvers(fl.t, fl.de, fl.q)
    check_found(found, fl.truth)
    doublet = found[0]
    assert 2.2 * DEG < doublet.amplitude_rad < 4.0 * DEG  # 3 deg +-25 %, plus noise


def test_quiet_flight_has_no_maneuvers() -> None:
    fl = build_flight(4, quiet=True)
    assert detect_maneuvers(fl.t, fl.de, fl.q, phi=np.zeros_like(fl.t), airspeed=np.full_like(fl.t, 25.0)) == ()


def test_maneuver_in_a_turn_is_rejected() -> None:
    fl = build_flight(5)
    bank = np.where((fl.t > fl.truth[1].start - 3) & (fl.t < fl.truth[1].end + 3), 30 * DEG, 2 * DEG)
    found = detect_maneuvers(fl.t, fl.de, fl.q, phi=bank)
    assert [m.accepted for m in found] == [i != 1 for i in range(len(fl.truth))]
    assert "turn" in found[1].reason and "30 deg" in found[1].reason


def test_maneuver_with_an_airspeed_change_is_rejected() -> None:
    fl = build_flight(6)
    tr = fl.truth[2]
    ramp = np.clip((fl.t - tr.start) / (tr.end - tr.start), 0.0, 1.0)
    speed = 25.0 + 4.0 * ramp + 0.05 * np.sin(fl.t)  # 25 to 29 m/s over the chirp
    found = detect_maneuvers(fl.t, fl.de, fl.q, airspeed=speed)
    assert [m.accepted for m in found] == [i != 2 for i in range(len(fl.truth))]
    assert "airspeed changed by 15%" in found[2].reason  # 4 / median 27


def test_saturated_elevator_is_rejected() -> None:
    fl = build_flight(7)
    limits = (TRIM - 2.2 * DEG, TRIM + 2.2 * DEG)
    de = np.clip(fl.de, *limits)  # the 3-4 deg doublets hit the stops
    found = detect_maneuvers(fl.t, de, fl.q, options=replace(OPTIONS, de_limits=limits))
    saturated = [i for i, m in enumerate(found) if "saturated" in m.reason]
    assert saturated and set(saturated) >= {0, 5}
    assert all(not found[i].accepted for i in saturated)


def test_sysid_window_is_a_chirp_and_mode_change_rejects() -> None:
    fl = build_flight(8)
    tr = fl.truth[2]
    found = detect_maneuvers(fl.t, fl.de, fl.q, sysid_windows=[(tr.start, tr.end)],
                             mode_changes=[(tr.start - 0.5, "SYSTEMID"), (fl.truth[0].start + 0.5, "RTL")])
    check_found(found[1:], fl.truth[1:])
    assert found[2].input_start_s == pytest.approx(tr.start, abs=DT) and found[2].input == "chirp"
    assert not found[0].accepted and "mode changed to 'RTL'" in found[0].reason


def test_no_quiet_trim_before_is_rejected() -> None:
    fl = build_flight(9)
    late = fl.t >= fl.truth[0].start - 0.6  # the log starts 0.6 s before the first doublet (least is 1 s)
    found = detect_maneuvers(fl.t[late] - fl.t[late][0], fl.de[late], fl.q[late])
    assert not found[0].accepted and "before the input" in found[0].reason
    assert all(m.accepted for m in found[1:])


def transport_in_turbulence(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A lightly damped transport (wn 2.4 rad/s, zeta 0.2, its 3211 with 0.8 s units) meeting a patch of
    light turbulence just before its input: the gust rocks q by up to 0.6 deg/s there, the 3211 by about
    +-3 deg/s; elsewhere only the rate gyro's noise (so the flight's own band stays near 0.5 deg/s)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 40.0, DT)
    dev = pulses(t, 8.0, [2.4, 1.6, 0.8, 0.8], [2.0 * DEG, -2.0 * DEG, 2.0 * DEG, -2.0 * DEG], ramp=0.1)
    plant = [1.0, 0.96, 5.76]  # s^2 + 2 zeta wn s + wn^2
    _, q_de, _ = signal.lsim(signal.lti([-1.9, -1.1], plant), dev, t)
    patch = rng.normal(0.0, 1.0, t.size) * ((t > 5.0) & (t < 8.0))
    _, q_gust, _ = signal.lsim(signal.lti([1.0, 0.0], plant), patch, t)
    q = q_de + q_gust * 0.6 * DEG / float(np.max(np.abs(q_gust[(t > 6.0) & (t < 8.0)])))
    return t, TRIM + dev + rng.normal(0.0, 0.03 * DEG, t.size), q + rng.normal(0.0, 0.1 * DEG, t.size)


def test_turbulence_before_an_input_is_trim_but_a_recent_input_is_not() -> None:
    """Pitch motion before an input counts as trim when it is small against the maneuver's own
    response and no input came shortly before (the air's, not a transient); a fixed 0.5 deg/s band
    rejected a lightly damped transport's every maneuver in light turbulence."""
    t, de, q = transport_in_turbulence(4)
    before = (t > 6.0) & (t < 8.0)
    assert np.max(np.abs(q[before])) > 0.5 * DEG  # above the fixed band: the case the fraction is for
    [m] = detect_maneuvers(t, de, q)
    assert m.accepted and m.input == "3211", m.reason
    [fixed] = detect_maneuvers(t, de, q, options=DetectionOptions(q_trim_fraction=0.0))
    assert not fixed.accepted and "pitch rate not at trim" in fixed.reason
    # the same motion right after another input is that input's ringing: rejected whatever the fraction
    de2 = de + pulses(t, 4.0, [0.8, 0.8], [1.0 * DEG, -1.0 * DEG], ramp=0.1)
    found = detect_maneuvers(t, de2, q)
    assert found[-1].input == "3211" and not found[-1].accepted and "pitch rate not at trim" in found[-1].reason


def test_classify_input_on_clean_shapes() -> None:
    t = np.arange(0.0, 20.0, DT)
    assert classify_input(pulses(t, 1.0, [0.5, 0.5], [1.0, -1.0]), DT) == "doublet"
    assert classify_input(pulses(t, 1.0, [0.5, 1.0], [1.0, -1.0]), DT) == "other"  # unequal widths
    assert classify_input(pulses(t, 1.0, [0.9, 0.6, 0.3, 0.3], [1.0, -1.0, 1.0, -1.0]), DT) == "3211"
    assert classify_input(pulses(t, 1.0, [0.5] * 4, [1.0, -1.0, 1.0, -1.0]), DT) == "other"
    assert classify_input(chirp(t, 0.0, 20.0, 0.2, 2.0, 1.0, "linear"), DT) == "chirp"
    assert classify_input(schroeder(t, 0.0, 10.0, 2, np.arange(1, 12), 1.0), DT) == "multisine"
    assert classify_input(np.sin(2 * np.pi * t), DT) == "other"  # one frequency
    assert classify_input(np.zeros(10), DT) == "other"


def test_options_are_validated() -> None:
    with pytest.raises(ValueError, match="merge_gap_s"):
        DetectionOptions(merge_gap_s=0.0)
    with pytest.raises(ValueError, match="de_limits"):
        DetectionOptions(de_limits=(0.1, -0.1))
    with pytest.raises(ValueError, match="uniform"):
        detect_maneuvers(np.arange(10.0) ** 2, np.zeros(10), np.zeros(10))


def test_gaps_in_optional_channels_are_skipped_and_in_de_refused() -> None:
    fl = build_flight(10)
    phi = np.full_like(fl.t, 2 * DEG)
    phi[fl.t > 60.0] = np.nan  # bank lost for the second half of the flight
    found = detect_maneuvers(fl.t, fl.de, fl.q, phi=phi, airspeed=np.where(fl.t > 60.0, np.nan, 25.0))
    check_found(found, fl.truth)
    de = fl.de.copy()
    de[100] = np.nan
    with pytest.raises(ValueError, match="de has 1 non-finite"):
        detect_maneuvers(fl.t, de, fl.q)


@pytest.mark.parametrize("use_markers", [True, False])
def test_small_flight_through_resample_and_detection(use_markers: bool) -> None:
    """The shared analytic flight, sampled as a log would be, resampled, then detected."""
    fl = small_flight()
    rates = {"de": 50.0, "q": 400.0, "phi": 50.0, "airspeed": 10.0}  # [Hz], as an autopilot logs
    chans = {}
    for i, (name, rate) in enumerate(rates.items()):
        ts = fl.sample_times(rate, jitter_s=0.1 / rate, stream=i)
        chans[name] = Channel(name=name, time_s=ts, values=fl.sample(name, ts), unit="", source=name)
    grid = resample(chans, 50.0)
    markers = [(s.t_start_s, s.t_stop_s) for s in fl.sysid] if use_markers else []
    found = detect_maneuvers(grid.time_s, grid["de"], grid["q"], phi=grid["phi"], airspeed=grid["airspeed"],
                             sysid_windows=markers, mode_changes=fl.modes)
    truth = tuple(Truth(m.t_start_s, m.t_end_s, m.input) for m in fl.maneuvers)
    check_found(found, truth)
