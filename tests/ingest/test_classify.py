"""Issue 22 item 4: input types told apart by the input's spectrum and time structure.

Every shape is built here (independently of the simulator's own input designs), about a trim
with elevator noise, and sampled four ways: on a 25, 50 and 100 Hz grid, and on a 100 Hz grid
held from a 25 Hz servo output quantised to 1 us of a 25 deg / 400 us throw (step-like, as
``resample`` leaves a slow servo stream). The classifier gets the input with trim around it,
as a hand window or detection gives it, the trim estimate a little off.
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from indicial.ingest.signals import classify
from indicial.ingest.signals.classify import classify_input
from indicial.ingest.signals.maneuvers import DetectionOptions, detect_maneuvers
from scipy import signal

DEG = np.pi / 180
AMP = 2.0 * DEG  # peak deflection from trim [rad]
NOISE = 0.03 * DEG  # elevator noise [rad]
LEAD_S, TAIL_S = 3.0, 3.0  # trim around the input [s]

Shape = Callable[[np.ndarray, np.random.Generator], np.ndarray]  # unit-peak input on t >= 0


def _taper(t: np.ndarray, length: float, fade: float) -> np.ndarray:
    """1 over [0, length], cosine fades of ``fade`` at both ends (as ArduPilot fades its chirp), 0 outside."""
    env = np.ones_like(t)
    if fade > 0:
        env = np.minimum(env, 0.5 * (1 - np.cos(np.pi * np.clip(t / fade, 0, 1))))
        env = np.minimum(env, 0.5 * (1 - np.cos(np.pi * np.clip((length - t) / fade, 0, 1))))
    return np.where((t >= 0) & (t <= length), env, 0.0)


def multisine(period: float, periods: int, harmonics: np.ndarray, *, schroeder: bool = True,
              fade: float = 0.0) -> tuple[Shape, float]:
    """Sum of cosines at harmonics/period with Schroeder (or random) phases over whole periods."""
    def shape(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        k = np.asarray(harmonics, dtype=float)
        m = np.arange(k.size)
        phase = -np.pi * m * (m + 1) / k.size if schroeder else rng.uniform(0, 2 * np.pi, k.size)
        x = np.sum(np.cos(2 * np.pi * k[:, None] / period * t + phase[:, None]), axis=0)
        x *= _taper(t, period * periods, fade)
        return x / np.max(np.abs(x))
    return shape, period * periods


def chirp(length: float, f0: float, f1: float, law: str, fade: float = 0.0, const: float = 0.0) -> tuple[Shape, float]:
    """A sweep from f0 to f1 [Hz] over ``length`` [s] after ``const`` [s] at f0 (ArduPilot's SID_T_CONST)."""
    def shape(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        tc = np.clip(t - const, 0, length)
        if law == "linear":
            phase = 2 * np.pi * (f0 * tc + 0.5 * (f1 - f0) / length * tc**2)
        else:
            k = np.log(f1 / f0) / length
            phase = 2 * np.pi * f0 / k * np.expm1(k * tc)
        phase += 2 * np.pi * f0 * np.clip(t, 0, const)
        return np.sin(phase) * _taper(t, length + const, fade)
    return shape, length + const


def pulse_train(units: tuple[float, ...], unit_s: float) -> tuple[Shape, float]:
    """Alternating pulses, widths jittered 10 % and amplitudes 25 % (a pilot), ramped edges."""
    def shape(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        widths = np.asarray(units) * unit_s * rng.uniform(0.9, 1.1, len(units))
        amps = (-1.0) ** np.arange(len(units)) * rng.uniform(0.75, 1.25, len(units))
        ramp = min(0.08, 0.2 * unit_s)
        x, t0 = np.zeros_like(t), 0.0
        for w, a in zip(widths, amps, strict=True):
            x += a * np.minimum(np.clip((t - t0) / ramp, 0, 1), np.clip((t0 + w - t) / ramp, 0, 1))
            t0 += w
        return x / np.max(np.abs(x))
    return shape, sum(units) * unit_s


def sine(length: float, f: float) -> tuple[Shape, float]:
    return (lambda t, rng: np.sin(2 * np.pi * f * t) * _taper(t, length, 0.0)), length


def pilot_random(length: float, f_cut: float) -> tuple[Shape, float]:
    """Low-passed noise: a pilot stirring the stick."""
    def shape(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        dt = float(t[1] - t[0])
        b, a = signal.butter(2, f_cut * 2 * dt)
        x = signal.filtfilt(b, a, rng.normal(size=t.size)) * _taper(t, length, 0.3)
        return x / np.max(np.abs(x))
    return shape, length


H = np.arange
SHAPES: dict[str, tuple[tuple[Shape, float], str]] = {
    # the independent simulator's input: 39 harmonics 0.1-2 Hz, one 20 s period
    "schroeder 39 lines 0.1-2 Hz, 1 x 20 s": (multisine(20.0, 1, H(2, 41)), "multisine"),
    "schroeder 20 lines 0.1-2 Hz, 2 x 10 s": (multisine(10.0, 2, H(1, 21)), "multisine"),
    "schroeder 29 lines 0.2-3 Hz, 1 x 10 s": (multisine(10.0, 1, H(2, 31)), "multisine"),
    "schroeder 15 lines 0.2-1.6 Hz, 1 x 10 s": (multisine(10.0, 1, H(2, 17)), "multisine"),
    "schroeder 8 lines 0.1-0.8 Hz, 1 x 10 s": (multisine(10.0, 1, H(1, 9)), "multisine"),
    "schroeder 8 lines 0.25-2 Hz, 2 x 4 s": (multisine(4.0, 2, H(1, 9)), "multisine"),
    "schroeder 8 odd lines 0.1-1.5 Hz, 1 x 10 s": (multisine(10.0, 1, H(1, 17, 2)), "multisine"),
    "schroeder 12 lines 0.25-3 Hz, 3 x 4 s": (multisine(4.0, 3, H(1, 13)), "multisine"),
    "schroeder 12 lines 0.17-2 Hz, 2 x 6 s": (multisine(6.0, 2, H(1, 13)), "multisine"),
    "schroeder 12 lines 0.17-2 Hz, 2 x 6 s, faded 0.5 s": (multisine(6.0, 2, H(1, 13), fade=0.5), "multisine"),
    # the simulator's own design (model.inputs): 2 periods, faded 1 s
    "schroeder 12 lines 0.17-2 Hz, 2 x 6 s, faded 1 s": (multisine(6.0, 2, H(1, 13), fade=1.0), "multisine"),
    "schroeder 20 lines 0.2-4 Hz, 3 x 5 s, faded 1 s": (multisine(5.0, 3, H(1, 21), fade=1.0), "multisine"),
    "random phases 20 lines 0.13-1.5 Hz, 1 x 15 s": (multisine(15.0, 1, H(2, 22), schroeder=False), "multisine"),
    "random phases 10 lines 0.2-2 Hz, 2 x 5 s": (multisine(5.0, 2, H(1, 11), schroeder=False), "multisine"),
    "linear chirp 0.1-2 Hz, 20 s": (chirp(20.0, 0.1, 2.0, "linear"), "chirp"),
    "linear chirp 0.3-2.5 Hz, 15 s": (chirp(15.0, 0.3, 2.5, "linear"), "chirp"),
    "linear chirp 0.5-1.5 Hz, 10 s": (chirp(10.0, 0.5, 1.5, "linear"), "chirp"),
    "linear chirp 0.2-3 Hz, 30 s, faded 1 s": (chirp(30.0, 0.2, 3.0, "linear", 1.0), "chirp"),
    "linear chirp 2-0.2 Hz, 15 s (down)": (chirp(15.0, 2.0, 0.2, "linear"), "chirp"),
    "exponential chirp 0.1-2 Hz, 20 s, faded 1.5 s": (chirp(20.0, 0.1, 2.0, "exponential", 1.5), "chirp"),
    "exponential chirp 0.2-5 Hz, 25 s, faded 2 s": (chirp(25.0, 0.2, 5.0, "exponential", 2.0), "chirp"),
    "exponential chirp 0.5-4 Hz, 15 s after 3 s at 0.5 Hz, faded 1 s":
        (chirp(15.0, 0.5, 4.0, "exponential", 1.0, const=3.0), "chirp"),
    "exponential chirp 0.3-3 Hz, 10 s": (chirp(10.0, 0.3, 3.0, "exponential"), "chirp"),
    "exponential chirp 2.5-0.25 Hz, 12 s (down)": (chirp(12.0, 2.5, 0.25, "exponential"), "chirp"),
    **{f"3211 of {u:g} s units": (pulse_train((3, 2, 1, 1), u), "3211") for u in (0.2, 0.3, 0.5, 1.0, 1.5, 2.0)},
    **{f"doublet of {u:g} s pulses": (pulse_train((1, 1), u), "doublet") for u in (0.2, 0.5, 1.0, 2.0)},
    "sine 1 Hz, 10 s": (sine(10.0, 1.0), "other"),
    "sine 0.3 Hz, 20 s": (sine(20.0, 0.3), "other"),
    "pilot stirring below 1 Hz, 15 s": (pilot_random(15.0, 1.0), "other"),
    "pilot stirring below 2 Hz, 10 s": (pilot_random(10.0, 2.0), "other"),
}


@dataclass(frozen=True)
class Sampling:
    rate_hz: float
    held_from_hz: float | None = None  # a servo output held on the grid


SAMPLINGS = {"25 Hz": Sampling(25.0), "50 Hz": Sampling(50.0), "100 Hz": Sampling(100.0),
             "100 Hz held from 25 Hz": Sampling(100.0, 25.0)}
SERVO_STEP = 25 * DEG / 400  # 1 us of a 25 deg / 400 us throw [rad]


def sampled(shape: Shape, length: float, how: Sampling, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """de - trim as the classifier sees it: trim around the input, noise, a trim estimate off by 0.1 deg."""
    dt = 1.0 / how.rate_hz
    t = np.arange(-LEAD_S, length + TAIL_S, dt)
    sign = rng.choice([-1.0, 1.0])
    de = sign * AMP * shape(t, rng)
    de = de + NOISE * rng.normal(size=t.size)
    if how.held_from_hz is not None:
        ts = np.arange(t[0], t[-1], 1.0 / how.held_from_hz)
        servo = np.round(np.interp(ts, t, de) / SERVO_STEP) * SERVO_STEP
        de = servo[np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 1)]
    return de + 0.1 * DEG * rng.uniform(-1, 1), dt


CASES = [(s, h) for s in SHAPES for h in SAMPLINGS]


@pytest.mark.parametrize("shape_name, sampling", CASES, ids=[f"{s} @ {h}" for s, h in CASES])
def test_each_input_gets_its_type(shape_name: str, sampling: str) -> None:
    (shape, length), kind = SHAPES[shape_name]
    rng = np.random.default_rng(zlib.crc32(f"{shape_name} @ {sampling}".encode()))
    for _ in range(2):  # two draws of noise, pilot timing and sign
        x, dt = sampled(shape, length, SAMPLINGS[sampling], rng)
        assert classify_input(x, dt) == kind


@pytest.mark.parametrize("shape_name", ["schroeder 39 lines 0.1-2 Hz, 1 x 20 s",
                                        "schroeder 8 lines 0.1-0.8 Hz, 1 x 10 s",
                                        "random phases 20 lines 0.13-1.5 Hz, 1 x 15 s"])
def test_one_period_needs_its_ends(shape_name: str) -> None:
    """Given only the input's own span, a period beginning under the pulse level is still found in the
    trim that ``span`` leaves around it."""
    (shape, length), kind = SHAPES[shape_name]
    x, dt = sampled(shape, length, SAMPLINGS["50 Hz"], np.random.default_rng(3))
    on = np.flatnonzero(np.abs(x) > 0.5 * DEG)
    assert classify_input(x, dt, span=(int(on[0]), int(on[-1]))) == kind


def test_quiet_trim_and_nothing_are_other() -> None:
    rng = np.random.default_rng(5)
    assert classify_input(NOISE * rng.normal(size=500), 0.02) == "other"
    assert classify_input(np.zeros(10), 0.02) == "other"


def test_fast_enough_to_run_on_every_maneuver() -> None:
    (shape, length), _ = SHAPES["schroeder 39 lines 0.1-2 Hz, 1 x 20 s"]
    x, dt = sampled(shape, length, SAMPLINGS["100 Hz"], np.random.default_rng(6))
    classify_input(x, dt)
    t0 = time.perf_counter()
    for _ in range(5):
        classify_input(x, dt)
    assert (time.perf_counter() - t0) / 5 < 0.05  # [s]; a few ms on an idle core


def test_the_line_test_is_what_tells_a_one_period_multisine_from_a_chirp(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without its line test the one-period Schroeder multisine is typed by its sweep: a chirp."""
    (shape, length), _ = SHAPES["schroeder 39 lines 0.1-2 Hz, 1 x 20 s"]
    x, dt = sampled(shape, length, SAMPLINGS["50 Hz"], np.random.default_rng(7))
    assert classify_input(x, dt) == "multisine"
    monkeypatch.setattr(classify, "FLAT_CONCENTRATION", 1.01)
    monkeypatch.setattr(classify, "SPARSE_CONCENTRATION", 1.01)
    assert classify_input(x, dt) == "chirp"


@pytest.mark.parametrize("unit_s, trim_window_s", [(1.0, None), (2.0, 30.0)])
def test_detection_types_them_in_a_flight(unit_s: float, trim_window_s: float | None) -> None:
    """Through ``detect_maneuvers``: one-period multisines among chirps, 3-2-1-1s and a doublet, each found
    and typed (detection gives the classifier the trim around each input). A 3-2-1-1 of 2 s units (its
    first pulse 6 s) needs a trim window longer than the default 10 s running median, which follows it."""
    rng = np.random.default_rng(11)
    dt = 0.02
    t = np.arange(0.0, 170.0, dt)
    flown = [("schroeder 39 lines 0.1-2 Hz, 1 x 20 s", 10.0), ("exponential chirp 0.1-2 Hz, 20 s, faded 1.5 s", 40.0),
             (f"3211 of {unit_s:g} s units", 70.0), ("schroeder 8 lines 0.1-0.8 Hz, 1 x 10 s", 95.0),
             ("linear chirp 0.3-2.5 Hz, 15 s", 115.0), ("3211 of 0.3 s units", 140.0), ("doublet of 1 s pulses", 155.0)]
    dev = np.zeros_like(t)
    for name, start in flown:
        (shape, _), _ = SHAPES[name]
        dev += AMP * shape(t - start, rng)
    de = -1.5 * DEG + dev + NOISE * rng.normal(size=t.size)
    _, q, _ = signal.lsim(signal.lti([-8.0, -6.4], [1.0, 4.0, 16.0]), dev, t)
    opts = DetectionOptions() if trim_window_s is None else DetectionOptions(trim_window_s=trim_window_s)
    found = detect_maneuvers(t, de, q + 0.1 * DEG * rng.normal(size=t.size), options=opts)
    assert [m.input for m in found] == [SHAPES[name][1] for name, _ in flown]
    for m, (name, start) in zip(found, flown, strict=True):
        # within 1 s: a faded chirp's first and last 0.7 s lie below the activity threshold
        assert abs(m.input_start_s - start) < 1.0 and abs(m.input_end_s - start - SHAPES[name][0][1]) < 1.0, (m, name)
        assert m.accepted, (m, name)


def test_spearman_rho_is_scipys_bit_for_bit() -> None:
    """classify's rank correlation (no scipy.stats at start-up) equals scipy.stats.spearmanr's statistic
    exactly, ties included (quantised half-cycle durations)."""
    from indicial.ingest.signals.classify import spearman_rho
    from scipy import stats

    rng = np.random.default_rng(0)
    for _ in range(500):
        n = int(rng.integers(3, 60))
        b = np.round(rng.normal(size=n), int(rng.integers(0, 3)))
        if np.ptp(b) == 0:
            continue
        assert spearman_rho(np.arange(n, dtype=np.float64), b) == float(stats.spearmanr(np.arange(n), b).statistic)
