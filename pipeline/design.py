"""`indicial design`: the flight that would tell a model with an effect from the model without it.

For every candidate input (an exponential chirp, as ArduPilot's system-ID mode flies it, or a
Schroeder multisine, over a band of a log-spaced grid and a few lengths) the elevator's
transform is computed on the analysis grid (multiples of 1/T in the band), and with the
noise densities the information the flight carries about the effect, once the base model's
free parameters have absorbed what they can (``model.detectability``: the Schur complement
of the Fisher information, the existing logs' information added). The design is the input
that makes the effect's predicted size detectable (80 % power at the diagnosis's level) in
the least flight time; ``repeats`` is how many times to fly it.

Noise: the given logs' (each maneuver's base-fit residuals through the local polynomial
method, as a density per unit record length, S / T, by frequency), or, without logs, the
stated default: the level measured on `indicial simulate` logs of paper-table3 in light
turbulence (``DEFAULT_NOISE``).

Amplitude: small perturbations inside the elevator's limits, at most ``MAX_AMPLITUDE_DEG``,
half the aircraft's throw, and such that the linear response's alpha excursion stays within
``MAX_ALPHA_DEG``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from indicial.model import Aircraft, InputDesign, ManeuverData, full_parameters, render
from indicial.model.detectability import INDICIAL, direction, noncentrality, predicted_size, sensitivities, threshold
from indicial.model.effects import CANDIDATES, EFFECTS
from indicial.model.estimate import OutputErrorEstimator
from indicial.model.noise import noise_spectrum
from indicial.model.timesim import time_response
from scipy import stats

from .band import maneuver_grid
from .extract import detection_for
from .settings import Settings

#: Noise densities per unit record length S/T [output unit^2 s] (alpha [rad], q [rad/s]), by
#: frequency [Hz], without logs: the median over the 12 maneuvers of `indicial simulate`
#: paper-table3 logs (3211, chirp, doublet; seed 1, --turbulence 0.5), through ``noise_rates``.
DEFAULT_NOISE: dict[str, Any] = {
    "freq_hz": (0.19, 0.27, 0.38, 0.53, 0.75, 1.06, 1.49, 2.10),
    "alpha": (4.0e-6, 3.6e-6, 3.7e-6, 3.7e-6, 3.5e-6, 2.2e-6, 1.7e-6, 1.1e-6),
    "q": (2.9e-5, 1.8e-5, 2.0e-5, 1.8e-5, 1.5e-5, 5.6e-6, 2.6e-6, 1.2e-6),
    "source": "default: paper-table3 simulated logs in light turbulence (0.5 m/s)"}
MAX_AMPLITUDE_DEG = 3.0
MAX_ALPHA_DEG = 3.0
_DT = 0.02
_DURATIONS_S = (10.0, 20.0, 30.0)
_EDGES_HZ = tuple(float(f"{x:.3g}") for x in np.geomspace(0.1, 2.5, 10))  # as --band prints them
_MAX_REPEATS = 60


@dataclass(frozen=True, kw_only=True)
class NoiseModel:
    """Output noise density per unit record length [unit^2 s] on a frequency grid [Hz] (flat outside)."""

    freq_hz: tuple[float, ...]
    alpha: tuple[float, ...]
    q: tuple[float, ...]
    source: str

    def density(self, f_hz: np.ndarray, T: float) -> np.ndarray:
        """S (output, frequency) of the Fourier coefficients of a record T [s] long."""
        lf = np.log(np.asarray(self.freq_hz))
        rows = [np.exp(np.interp(np.log(f_hz), lf, np.log(np.asarray(v)))) for v in (self.alpha, self.q)]
        return np.stack(rows) * T

    def to_dict(self) -> dict[str, Any]:
        return {"freq_hz": list(self.freq_hz), "alpha_rad2_s": list(self.alpha), "q_rad2_s": list(self.q),
                "source": self.source}


def default_noise() -> NoiseModel:
    d = DEFAULT_NOISE
    return NoiseModel(freq_hz=tuple(d["freq_hz"]), alpha=tuple(d["alpha"]), q=tuple(d["q"]), source=d["source"])


def noise_rates(items: Sequence[tuple[ManeuverData, Aircraft]], noise: Sequence[np.ndarray], source: str,
                bins: int = 8) -> NoiseModel:
    """A NoiseModel from maneuvers and their noise densities: S T^-1 by log-frequency bin, median over lines."""
    f_all, r_all = [], []
    for (d, _), S in zip(items, noise):
        T = 2 * np.pi / float(np.median(np.diff(d.omega)))
        f_all.append(d.omega / (2 * np.pi))
        r_all.append(S / T)
    f = np.concatenate(f_all)
    r = np.concatenate(r_all, axis=1)
    edges = np.geomspace(f.min(), f.max() * (1 + 1e-9), bins + 1)
    fc, ra, rq = [], [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f >= lo) & (f < hi)
        if sel.sum() >= 3:
            fc.append(float(np.sqrt(lo * hi)))
            ra.append(float(np.median(r[0, sel])))
            rq.append(float(np.median(r[1, sel])))
    return NoiseModel(freq_hz=tuple(fc), alpha=tuple(ra), q=tuple(rq), source=source)


def logs_noise(paths: Sequence[Path], aircraft: Aircraft, settings: Settings) -> tuple[NoiseModel, list, list]:
    """The logs' noise (identify_log's maneuvers, each base fit's residuals), their items and noise densities."""
    from .identify import identify_log
    from .isolation import Reader

    items, noise = [], []
    # Several logs are read in a worker with a time and a memory limit (``pipeline.isolation``).
    with Reader(identify_log, aircraft, settings, isolated=len(paths) > 1) as identify:
        results = [identify(p) for p in paths]
    for res in results:
        for m in res.maneuvers:
            est = m.estimates.get("steady") or next(iter(m.estimates.values()))
            ac = aircraft.with_flight(replace(aircraft.flight, airspeed=m.flight["airspeed_mps"],
                                              rho=m.flight["rho_kgm3"]))
            items.append((m.data, ac))
            noise.append(np.maximum(noise_spectrum(m.data.de, est.residuals), 1e-300))
    if not items:
        raise ValueError(f"no identified maneuver in {', '.join(map(str, paths))} to take the noise from")
    return noise_rates(items, noise, "logs: " + ", ".join(Path(p).name for p in paths)), items, noise


@dataclass(frozen=True, kw_only=True)
class Design:
    """The proposed flight and what it would show."""

    effect: str
    param: str
    predicted: float
    input: InputDesign
    repeats: int
    expected_min_detectable: float  # with the logs' maneuvers and ``repeats`` flights of the design [unit]
    min_detectable_now: float | None  # with the logs alone (None without logs)
    information_per_flight: float  # I_perp per repeat alone [1/unit^2]
    flight_time_s: float
    noise: NoiseModel
    alternatives: tuple[dict[str, Any], ...] = field(default=())
    aircraft: str = ""
    #: how ``simulate --aircraft`` names it: a preset's name or the aircraft file's path
    aircraft_arg: str = ""
    #: the claim: probability that diagnose names the effect (its predicted size) after this flight
    power: float = 0.8
    candidates: int = 0
    candidates_unvetted: int = 0  # rejected by the maneuver vetting (``vetted``) before scoring

    @property
    def band_arg(self) -> str:
        lo, hi = self.input.band_hz
        return f"{lo:g}:{hi:g}"

    @property
    def simulate_args(self) -> list[str]:
        d = self.input
        return ["--aircraft", self.aircraft_arg or self.aircraft, "--maneuver", d.kind, "--band", self.band_arg,
                "--duration", f"{d.duration_s:g}", "--amplitude", f"{np.rad2deg(d.amplitude):.3g}",
                "--repeats", str(self.repeats), "--format", "bin"]

    def simulate_command(self, out: str = "designed.bin") -> str:
        import shlex

        args = [*self.simulate_args, "--out", out]
        return "indicial simulate " + " ".join(shlex.quote(a) for a in args)

    def sysid_params(self, throw_rad: float) -> dict[str, float]:
        """ArduPlane's system-ID parameters that fly this design's sweep (``autopilot_params``)."""
        from .autopilot_params import ardupilot_params

        return ardupilot_params(self.input, throw_rad)

    def summary(self) -> str:
        d = self.input
        unit = "" if EFFECTS[self.effect].unit in ("", "-") else f" {EFFECTS[self.effect].unit}"
        times = {1: "once", 2: "twice"}.get(self.repeats, f"{self.repeats} times")
        now = ("" if self.min_detectable_now is None else
               f" With the logs alone the smallest {self.param} these data would name is "
               f"{self.min_detectable_now:.3g}.")
        fade = f", faded in and out over {d.fade_s:g} s" if d.fade_s else ""
        return (f"To tell {self.effect} ({self.param} = {self.predicted:g}{unit} predicted) from the model without "
                f"it: fly a {d.kind} over {d.band_hz[0]:.2f}-{d.band_hz[1]:.2f} Hz for {d.duration_s:g} s{fade} at "
                f"{np.rad2deg(d.amplitude):.2g} deg elevator, after {_LEAD_S:g} s of quiet trim and followed by "
                f"{_QUIET_S:g} s, {times} ({self.flight_time_s / 60:.1f} min of maneuvers).{now} With them the "
                f"smallest detectable {self.param} becomes {self.expected_min_detectable:.3g} (80 % power); "
                f"power at the predicted {self.param} = {self.predicted:g}: {100 * self.power:.0f} % (the claim: "
                f"the chance that diagnose names it after this flight). Noise: {self.noise.source}.")

    def to_dict(self, throw_rad: float) -> dict[str, Any]:
        d = self.input
        from .autopilot_params import px4_params

        return {"effect": self.effect, "param": self.param, "predicted": self.predicted, "aircraft": self.aircraft,
                "aircraft_arg": self.aircraft_arg or self.aircraft, "power": self.power,
                "vetting": {"candidates": self.candidates, "rejected": self.candidates_unvetted,
                            "lead_s": _LEAD_S, "quiet_after_s": _QUIET_S},
                "input": {"kind": d.kind, "band_hz": list(d.band_hz), "duration_s": d.duration_s,
                          "amplitude_deg": float(np.rad2deg(d.amplitude)), "fade_s": d.fade_s,
                          "chirp_law": d.chirp_law, "periods": d.periods},
                "simulate_command": self.simulate_command(),
                "px4_params": px4_params(self.input, throw_rad) if d.kind == "chirp" else None,
                "repeats": self.repeats, "expected_min_detectable": self.expected_min_detectable,
                "min_detectable_now": self.min_detectable_now, "information_per_flight": self.information_per_flight,
                "flight_time_s": self.flight_time_s, "simulate_args": self.simulate_args,
                "sysid_params": self.sysid_params(throw_rad) if d.kind == "chirp" else None,
                "noise": self.noise.to_dict(),
                "alternatives": list(self.alternatives), "summary": self.summary()}


#: what ``indicial simulate`` flies before and after each maneuver [s] (its FlightPlan; campaign's quiet_s)
_LEAD_S = 4.0
_QUIET_S = 10.0


def flown_input(aircraft: Aircraft, kind: str) -> InputDesign:
    """The input ``indicial simulate --maneuver KIND`` flies, before --band/--duration/--amplitude replace
    their fields: its law, fades and periods are what the design must assume (``synth.flights``)."""
    from indicial.synth.flights import designs_for

    return designs_for(aircraft, kind, np.random.default_rng(0))


def vetted(aircraft: Aircraft, design: InputDesign, detection: Any) -> bool:
    """Whether the input, flown as ``simulate`` flies it (quiet trim before, quiet after), passes
    the project's maneuver detection and vetting from the elevator and pitch rate alone (no
    system-ID markers): one maneuver, accepted, covering the input (noise-free linear response)."""
    from indicial.ingest.signals import detect_maneuvers

    t = np.arange(0.0, _LEAD_S + design.length_s + _QUIET_S, _DT)
    x, _ = render(design, t, _LEAD_S)
    q = time_response(aircraft, full_parameters(aircraft, "steady"), x, _DT).q
    found = detect_maneuvers(t, x, q, options=detection)
    return (len(found) == 1 and found[0].accepted and found[0].t_start_s <= _LEAD_S + 0.5
            and found[0].t_end_s >= _LEAD_S + design.length_s - 0.5)


def _transform(design: InputDesign) -> tuple[np.ndarray, np.ndarray, float]:
    """omega [rad/s] on the 1/T grid inside the band (the analysis's own, ``band.maneuver_grid``) and the
    input's finite Fourier transform [rad s]."""
    T = design.length_s
    t = np.arange(0.0, T, _DT)
    x, _ = render(design, t, 0.0)
    w = 2 * np.pi * maneuver_grid(T, design.band_hz)
    return w, _DT * np.exp(-1j * w[:, None] * t[None, :]) @ x, T


def _amplitude(aircraft: Aircraft, design: InputDesign) -> float:
    """The largest small-perturbation amplitude [rad]: the caps, then the alpha excursion at the cap."""
    a = min(np.deg2rad(MAX_AMPLITUDE_DEG), 0.5 * aircraft.elevator_throw_rad)
    t = np.arange(0.0, design.length_s + 3.0, _DT)
    x, _ = render(replace(design, amplitude=a), t, 0.0)
    alpha = time_response(aircraft, full_parameters(aircraft, "steady"), x, _DT).alpha
    peak = float(np.max(np.abs(alpha)))
    return float(min(a, a * np.deg2rad(MAX_ALPHA_DEG) / peak)) if peak > 0 else a


def _fisher(items: Sequence[tuple[ManeuverData, Aircraft]], noise: Sequence[np.ndarray], point: dict[str, float],
            names: Sequence[str]) -> np.ndarray:
    R = sensitivities(items, noise, "steady", point, names)
    return 2.0 * R.T @ R


def _schur(M: np.ndarray, u: np.ndarray, n_free: int) -> float:
    """Information in direction u of the effect's block once the first n_free parameters are fitted."""
    b = slice(0, n_free)
    e = slice(n_free, M.shape[0])
    Mee = u @ M[e, e] @ u
    Meb = M[b, e] @ u
    return float(Mee - Meb @ np.linalg.lstsq(M[b, b], Meb, rcond=None)[0])


def _members(effect: str) -> list[str]:
    """The diagnosis's candidates that name ``effect`` (the union ``unsteady`` is named by its parts)."""
    return list(INDICIAL) if effect == "unsteady" else [effect]


def _min_detectable(M: np.ndarray, u_true: np.ndarray, names: Sequence[str], n_free: int, n_lines: int,
                    level: float, members: Sequence[str]) -> float:
    """Smallest size of the true direction u_true that some member candidate would be named for (80 %).

    A member c fitted alone picks up the projection of the truth's column on its own: the
    noncentrality per unit size is (I_c,u)^2 / I_c,c with the free parameters projected out.
    """
    t = threshold(n_lines, n_free, level=level)
    lam = noncentrality(t.value, 0.8)
    b, e = slice(0, n_free), slice(n_free, M.shape[0])
    Mbb = M[b, b]

    def perp(x: np.ndarray, y: np.ndarray) -> float:
        return float(x @ M[e, e] @ y - (M[b, e] @ x) @ np.linalg.lstsq(Mbb, M[b, e] @ y, rcond=None)[0])

    best = 0.0
    for c in members:
        uc = np.array([direction(c).get(n, 0.0) for n in names[n_free:]])
        icc = perp(uc, uc)
        if icc > 0:
            best = max(best, perp(uc, u_true) ** 2 / icc)
    return float(np.sqrt(lam / best)) if best > 0 else float("inf")


def design_flight(aircraft: Aircraft, effect: str, *, logs: Sequence[Path] = (), settings: Settings | None = None,
                  n_candidates: int = len(CANDIDATES), aircraft_arg: str | None = None,
                  kinds: Sequence[str] = ("chirp", "multisine")) -> Design:
    """The least flight time that makes ``effect``'s predicted size detectable.

    ``aircraft_arg`` is how ``simulate --aircraft`` names the aircraft (a preset's name or the
    file's path; default the aircraft's name, a preset); ``kinds`` the inputs to choose from (the
    autopilots fly chirps only).
    """
    settings = settings or Settings()
    if effect not in EFFECTS:
        raise ValueError(f"--discriminate {effect!r}: unknown effect; effects are {', '.join(EFFECTS)}")
    pred = predicted_size(effect, aircraft)
    if not pred:
        raise ValueError(f"--discriminate {effect}: physics predicts no size for it on {aircraft.name} "
                         "(delays and offsets are predicted 0); nothing to design for")
    free = tuple(settings.estimator.free)
    eff_params = [p for p in direction(effect) if p not in free]
    for c in _members(effect):
        eff_params += [p for p in direction(c) if p not in eff_params and p not in free]
    names = [*free, *eff_params]
    u = np.array([direction(effect).get(n, 0.0) for n in eff_params]) * pred
    level = settings.diagnose.alpha / max(n_candidates, 1)
    point = {k: full_parameters(aircraft, "steady")[k] for k in free}
    M0, n0, mind_now = np.zeros((len(names), len(names))), 0, None
    if logs:
        noise_model, items, noise = logs_noise(logs, aircraft, settings)
        est = OutputErrorEstimator(items[0][1], free=free, noise_passes=1, whiteness=False).fit_many(
            items, weights=[1.0 / S for S in noise])
        point = dict(est.params)
        M0, n0 = _fisher(items, noise, point, names), sum(d.Y.size for d, _ in items)
        mind_now = pred * _min_detectable(M0, u, names, len(free), n0, level, _members(effect))
    else:
        noise_model = default_noise()
    flown = {k: flown_input(aircraft, k) for k in kinds}
    detection = detection_for(aircraft, settings)[0]
    found = []
    for kind in kinds:
        for T in _DURATIONS_S:
            for i, lo in enumerate(_EDGES_HZ):
                for hi in _EDGES_HZ[i + 2:]:
                    d = replace(flown[kind], amplitude=1.0, duration_s=T, band_hz=(lo, hi))
                    w, de1, Tlen = _transform(d)
                    if w.size < 2 * len(free) + 2:
                        continue
                    found.append((d, w, de1, Tlen))
    scored, unvetted = [], 0
    for d, w, de1, Tlen in found:
        a = _amplitude(aircraft, d)
        dd = replace(d, amplitude=a)
        if not vetted(aircraft, dd, detection):
            unvetted += 1
            continue
        S = noise_model.density(w / (2 * np.pi), Tlen)
        item = (ManeuverData(omega=w, de=np.asarray(de1 * a, dtype=complex), Y=np.zeros((2, w.size), complex)),
                aircraft)
        Md = _fisher([item], [S], point, names)
        per = _schur(Md, u / pred, len(free))
        for r in range(1, _MAX_REPEATS + 1):
            mind = pred * _min_detectable(M0 + r * Md, u, names, len(free), n0 + r * 2 * w.size, level,
                                          _members(effect))
            if mind <= abs(pred):
                scored.append((r * Tlen, mind, r, dd, per, n0 + r * 2 * w.size))
                break
        else:
            scored.append((float("inf"), mind, _MAX_REPEATS, dd, per, n0 + _MAX_REPEATS * 2 * w.size))
    if not scored:
        raise ValueError(f"--discriminate {effect}: no candidate input passes the maneuver vetting on {aircraft.name}")
    scored.sort(key=lambda s: (s[0], s[1]))
    time_s, mind, r, best, per, n_lines = scored[0]
    alts = tuple({"kind": s[3].kind, "band_hz": list(s[3].band_hz), "duration_s": s[3].duration_s, "repeats": s[2],
                  "expected_min_detectable": s[1], "flight_time_s": s[0]} for s in scored[1:4])
    t = threshold(n_lines, len(free), level=level)
    lam = noncentrality(t.value, 0.8) * (abs(pred) / mind) ** 2 if np.isfinite(mind) and mind > 0 else 0.0
    power = float(stats.ncx2.sf(t.value, 1, lam))
    return Design(effect=effect, param=next(iter(direction(effect))), predicted=float(pred), input=best, repeats=r,
                  expected_min_detectable=mind, min_detectable_now=mind_now, information_per_flight=per,
                  flight_time_s=time_s, noise=noise_model, alternatives=alts, aircraft=aircraft.name,
                  aircraft_arg=aircraft_arg or aircraft.name, power=power, candidates_unvetted=unvetted,
                  candidates=len(found))


def flown_band(t: np.ndarray, de: np.ndarray) -> tuple[float, float]:
    """The band [Hz] an input covers: where its amplitude spectrum (smoothed over 5 lines) is above a
    quarter of its peak, between the first and the last such line."""
    x = np.asarray(de, dtype=float) - float(np.mean(de))
    dt = float(np.median(np.diff(t)))
    n = 4 * x.size
    spec = np.abs(np.fft.rfft(x, n))
    f = np.fft.rfftfreq(n, dt)
    smooth = np.convolve(spec, np.ones(5) / 5, mode="same")
    keep = np.flatnonzero((smooth >= 0.25 * smooth[f > 0.02].max()) & (f > 0.02))
    return (float(f[keep[0]]), float(f[keep[-1]])) if keep.size else (0.0, 0.0)


def chirp_band(t: np.ndarray, de: np.ndarray) -> tuple[float, float]:
    """A sweep's start and stop frequency [Hz]: the half periods between its crossings of +-20 % of
    the peak (hysteresis against noise), log frequency fitted linearly in time (the exponential
    law) and taken at the record's ends (the fades hide them)."""
    x = np.asarray(de, dtype=float) - float(np.median(de))
    h = 0.2 * float(np.max(np.abs(x)))
    state, times = 0, []
    for ti, xi in zip(t, x):
        s = 1 if xi > h else (-1 if xi < -h else 0)
        if s and s != state:
            if state:
                times.append(ti)
            state = s
    half = np.diff(times)
    if half.size < 6:
        return 0.0, 0.0
    mid = 0.5 * (np.asarray(times[1:]) + np.asarray(times[:-1]))
    b, a = np.polyfit(mid, np.log(1 / (2 * half)), 1)  # the exponential law: log f linear in time
    return float(np.exp(a + b * t[0])), float(np.exp(a + b * t[-1]))


def compare_flown(design: dict[str, Any], maneuvers: Sequence[Any], grid: Any) -> list[str]:
    """For each maneuver, "matches" or what differs from ``design`` (``design --json``'s document):
    the input's kind, band (within 20 % at each edge), amplitude (within 30 %) and duration (within
    15 % or 1.5 s; a firmware chirp may add its two-cycle dwell at the start frequency)."""
    want = design["input"]
    lo, hi = want["band_hz"]
    T, amp = want["duration_s"], want["amplitude_deg"]
    dwell = 2.0 / lo if want["kind"] == "chirp" else 0.0
    out = []
    for m in maneuvers:
        diffs = []
        if m.input != want["kind"]:
            diffs.append(f"input {m.input}, designed {want['kind']}")
        a0 = m.input_start_s if m.input_start_s is not None else m.t_start_s
        a1 = m.input_end_s if m.input_end_s is not None else m.t_end_s
        dur = a1 - a0
        if not any(abs(dur - L) <= max(0.15 * L, 1.5) for L in (T, T + dwell)):
            diffs.append(f"duration {dur:.1f} s, designed {T:g} s")
        flown_amp = float(np.rad2deg(m.amplitude_rad))
        if abs(flown_amp - amp) > 0.3 * amp:
            diffs.append(f"amplitude {flown_amp:.2g} deg, designed {amp:.2g} deg")
        if dwell and abs(dur - T - dwell) < abs(dur - T):
            a0 += dwell  # a firmware chirp: the sweep starts after its dwell at the start frequency
        sel = (grid.time_s >= a0) & (grid.time_s <= a1)
        if sel.sum() > 16:
            band = chirp_band if want["kind"] == "chirp" else flown_band
            f0, f1 = band(grid.time_s[sel], grid["de"][sel])
            if abs(f0 - lo) > 0.2 * lo or abs(f1 - hi) > 0.2 * hi:
                diffs.append(f"band {f0:.2f}-{f1:.2f} Hz, designed {lo:.2f}-{hi:.2f} Hz")
        if not m.accepted:
            diffs.append(f"rejected by the vetting ({m.reason})")
        out.append("matches the design" if not diffs else "differs: " + "; ".join(diffs))
    return out
