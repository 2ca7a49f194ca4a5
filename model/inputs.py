"""Elevator input designs: doublet, 3-2-1-1, a long pulse, chirp, Schroeder-phased multisine.

Every design returns deviations from trim [rad] on a given time grid, zero outside the
maneuver, so designs can be summed into one flight. ``pilot`` variation (timing jitter and
unequal pulses) imitates a human flying the pulse inputs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final, Literal

import numpy as np
import numpy.typing as npt

InputKind = Literal["doublet", "3211", "pulse", "chirp", "multisine"]
INPUT_KINDS: Final = ("doublet", "3211", "pulse", "chirp", "multisine")


@dataclass(frozen=True, kw_only=True)
class InputDesign:
    """One maneuver's input.

    Parameters
    ----------
    kind : {"doublet", "3211", "pulse", "chirp", "multisine"}
        The input type (``pulse``: one step held ``pulse_s`` and back, long enough to excite
        the phugoid; its edges excite the short period).
    amplitude : float
        Peak deflection from trim [rad].
    pulse_s : float
        Doublet half-width or 3-2-1-1 unit pulse [s].
    duration_s : float
        Chirp and multisine length [s].
    band_hz : (float, float)
        Chirp start/stop or multisine band [Hz].
    chirp_law : {"linear", "exponential"}
        Frequency sweep law (ArduPilot's system-ID mode flies "exponential").
    fade_s : float
        Chirp/multisine fade in and out [s] (cosine taper), as ArduPilot fades its chirp.
    rise_s : float
        Rise time of each pulse edge [s]: a pilot's (or a servo's) step is a ramp, not a jump.
    periods : int
        Multisine periods in ``duration_s``; repeated periods make it periodic (its lines
        fall on the record's Fourier grid) and tell it apart from a chirp.
    """

    kind: InputKind
    amplitude: float
    pulse_s: float = 0.5
    duration_s: float = 12.0
    band_hz: tuple[float, float] = (0.1, 2.0)
    chirp_law: Literal["linear", "exponential"] = "exponential"
    fade_s: float = 1.0
    rise_s: float = 0.1
    periods: int = 2

    def __post_init__(self) -> None:
        if self.kind not in INPUT_KINDS:
            raise ValueError(f"kind={self.kind!r}; allowed: {', '.join(INPUT_KINDS)}")
        if not (self.amplitude > 0 and self.pulse_s > 0 and self.duration_s > 0):
            raise ValueError("amplitude [rad], pulse_s [s] and duration_s [s] must be positive")
        lo, hi = self.band_hz
        if not 0 < lo < hi:
            raise ValueError(f"band_hz={self.band_hz!r} must satisfy 0 < low < high [Hz]")

    @property
    def length_s(self) -> float:
        """Nominal length of the input [s]."""
        if self.kind == "pulse":
            return self.pulse_s
        if self.kind == "doublet":
            return 2.0 * self.pulse_s
        if self.kind == "3211":
            return 7.0 * self.pulse_s
        return self.duration_s


def pulses(t: np.ndarray, t0: float, widths: Sequence[float] | npt.NDArray[np.float64],
           amps: Sequence[float] | npt.NDArray[np.float64]) -> np.ndarray:
    """A train of rectangular pulses starting at t0 [s] with the given widths [s] and amplitudes."""
    out = np.zeros_like(t, dtype=float)
    start = t0
    for w, a in zip(widths, amps):
        out[(t >= start) & (t < start + w)] += a
        start += w
    return out


def _taper(t: np.ndarray, t0: float, T: float, fade: float) -> np.ndarray:
    tau = t - t0
    env = np.ones_like(t)
    if fade > 0:
        env = np.where(tau < fade, 0.5 * (1 - np.cos(np.pi * np.clip(tau, 0, fade) / fade)), env)
        env = np.where(tau > T - fade, 0.5 * (1 - np.cos(np.pi * np.clip(T - tau, 0, fade) / fade)), env)
    return np.where((tau >= 0) & (tau <= T), env, 0.0)


def chirp(t: np.ndarray, t0: float, T: float, f0: float, f1: float, amp: float, *,
          law: Literal["linear", "exponential"] = "exponential", fade_s: float = 1.0) -> np.ndarray:
    """A frequency sweep from f0 to f1 [Hz] over T [s], faded in and out."""
    tau = np.clip(t - t0, 0.0, T)
    if law == "linear":
        phase = 2 * np.pi * (f0 * tau + 0.5 * (f1 - f0) / T * tau**2)
    elif law == "exponential":
        k = np.log(f1 / f0) / T
        phase = 2 * np.pi * f0 / k * (np.exp(k * tau) - 1.0)
    else:
        raise ValueError(f"law={law!r}; allowed: linear, exponential")
    return amp * np.sin(phase) * _taper(t, t0, T, fade_s)


def multisine(t: np.ndarray, t0: float, T: float, band_hz: tuple[float, float], amp: float, *,
              fade_s: float = 1.0, periods: int = 1) -> np.ndarray:
    """Schroeder-phased sum of harmonics of periods/T inside the band, scaled to peak ``amp``."""
    Tp = T / periods
    f = np.arange(1, int(band_hz[1] * Tp) + 1) / Tp
    f = f[f >= band_hz[0]]
    k = np.arange(1, f.size + 1)
    phases = -np.pi * k * (k - 1) / f.size  # Schroeder: low peak factor for a flat spectrum
    tau = t - t0
    x = np.sum(np.cos(2 * np.pi * f[:, None] * tau[None, :] + phases[:, None]), axis=0)
    x *= _taper(t, t0, T, fade_s)
    peak = np.max(np.abs(x)) if np.any(x) else 1.0
    return amp * x / peak


def render(design: InputDesign, t: npt.NDArray[np.float64], t0: float, *,
           rng: np.random.Generator | None = None, pilot: bool = False) -> tuple[np.ndarray, float]:
    """The design's deflection on grid t [rad] starting at t0 [s], and the time it ends [s].

    With ``pilot`` the pulse widths jitter by about 10 % and the pulse amplitudes by 15 %.
    """
    rng = rng or np.random.default_rng(0)
    a = design.amplitude
    if design.kind in ("doublet", "3211", "pulse"):
        units = {"doublet": (1, 1), "3211": (3, 2, 1, 1), "pulse": (1,)}[design.kind]
        widths = np.array(units, dtype=float) * design.pulse_s
        amps = a * np.array([(-1) ** i for i in range(len(units))], dtype=float)
        if pilot:
            widths *= rng.uniform(0.9, 1.1, widths.size)
            amps *= rng.uniform(0.85, 1.0, amps.size)
        x = pulses(t, t0, widths, amps)
        dt = float(t[1] - t[0]) if t.size > 1 else 1.0
        m = int(round(design.rise_s / dt))
        if m > 1:  # causal ramps: each edge starts on time and completes rise_s later
            x = np.convolve(x, np.full(m, 1.0 / m))[: t.size]
        return x, t0 + float(widths.sum()) + design.rise_s
    if design.kind == "chirp":
        f0, f1 = design.band_hz
        return (chirp(t, t0, design.duration_s, f0, f1, a, law=design.chirp_law, fade_s=design.fade_s),
                t0 + design.duration_s)
    return (multisine(t, t0, design.duration_s, design.band_hz, a, fade_s=design.fade_s, periods=design.periods),
            t0 + design.duration_s)


# --- the chirps the autopilots fly (for `indicial design`'s parameter files) -------------------------------

def ardupilot_chirp(t: np.ndarray, t0: float, *, t_rec: float, f_start: float, f_stop: float, magnitude: float,
                    fade_in: float, fade_out: float) -> np.ndarray:
    """The chirp of ArduPilot's system-ID mode as its parameters set it (SID_T_REC, SID_F_START_HZ, ...).

    Stated law (ArduPilot's ``AP_Math`` chirp, as its parameters document it): the record lasts
    ``t_rec`` [s] from ``t0``; the first ``2 / f_start`` of it dwell at ``f_start`` (two cycles),
    the rest sweeps exponentially from ``f_start`` to ``f_stop`` with the phase continuous; the
    magnitude is faded in over the first ``fade_in`` [s] and out over the last ``fade_out`` [s]
    (both counted inside ``t_rec``, raised-cosine ramps). Zero outside the record.
    """
    tau = np.asarray(t, dtype=float) - t0
    dwell = 2.0 / f_start
    sweep = max(t_rec - dwell, 1e-9)
    w0, w1 = 2 * np.pi * f_start, 2 * np.pi * f_stop
    B = np.log(w1 / w0) if f_stop != f_start else 0.0
    s = np.clip(tau - dwell, 0.0, sweep)
    if B:
        phase_sweep = w0 * sweep / B * (np.exp(B * s / sweep) - 1.0)
    else:
        phase_sweep = w0 * s
    phase = np.where(tau <= dwell, w0 * (tau - dwell), phase_sweep)
    env = np.ones_like(tau)
    if fade_in > 0:
        env = np.where(tau < fade_in, 0.5 - 0.5 * np.cos(np.pi * np.clip(tau, 0, fade_in) / fade_in), env)
    if fade_out > 0:
        rest = t_rec - tau
        env = np.where(rest < fade_out, 0.5 - 0.5 * np.cos(np.pi * np.clip(rest, 0, fade_out) / fade_out), env)
    return np.where((tau > 0) & (tau <= t_rec), magnitude * env * np.sin(phase), 0.0)


def ardupilot_frequency(tau: np.ndarray, *, t_rec: float, f_start: float, f_stop: float) -> np.ndarray:
    """The instantaneous frequency [Hz] of ``ardupilot_chirp`` at time ``tau`` [s] into the record."""
    dwell = 2.0 / f_start
    s = np.clip((np.asarray(tau, dtype=float) - dwell) / max(t_rec - dwell, 1e-9), 0.0, 1.0)
    return f_start * (f_stop / f_start) ** s


def px4_sweep(t: np.ndarray, t0: float, *, duration: float, f0: float, f1: float, amplitude: float,
              law: Literal["linear", "logarithmic"]) -> np.ndarray:
    """PX4's fixed-wing autotune sine sweep (FW_AT_SYSID_TYPE 1 linear, 2 logarithmic), unfaded.

    Stated law (PX4's signal generator): the sweep starts at phase 0 at ``f0`` and ends at ``f1``
    after ``duration`` [s] (FW_AT_SYSID_TIME), frequency linear or exponential in time; no fade
    and no dwell. Zero outside.
    """
    tau = np.asarray(t, dtype=float) - t0
    s = np.clip(tau, 0.0, duration)
    if law == "linear":
        phase = 2 * np.pi * (f0 * s + 0.5 * (f1 - f0) * s**2 / duration)
    elif law == "logarithmic":
        r = f1 / f0
        phase = 2 * np.pi * f0 * duration * (r ** (s / duration) - 1.0) / np.log(r)
    else:
        raise ValueError(f"law={law!r}; allowed: linear, logarithmic")
    return np.where((tau >= 0) & (tau <= duration), amplitude * np.sin(phase), 0.0)
