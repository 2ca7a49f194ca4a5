"""Synthetic flights written as real log files: `simulate`, campaigns and the sample logs.

The glue between ``model`` (which simulates) and ``ingest`` (which writes): a
``model.SimulatedSeries`` becomes an ``ingest.SimulatedFlight`` with the aircraft's
elevator setup, then the format's writer makes the file.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from indicial.ingest import ElevatorSetup, ServoSetup, SimulatedFlight, SysIdRun, TrueManeuver
from indicial.ingest.registry import FORMAT_SUFFIX, SUFFIXES, write_log
from indicial.model import (
    Aircraft,
    FlightCondition,
    FlightPlan,
    InputDesign,
    full_parameters,
    simulate_flight,
    truth_overrides,
)
from indicial.model.inputs import INPUT_KINDS


def designs_for(aircraft: Aircraft, kind: str, rng: np.random.Generator) -> InputDesign:
    """An input of ``kind`` sized for the aircraft's short period, with pilot-like spread.

    Pulse widths follow the short-period frequency (a doublet half-width of about 1.6/w_sp
    puts its spectral peak there); amplitudes 1.5-3 deg.
    """
    if kind not in INPUT_KINDS:
        raise ValueError(f"maneuver={kind!r}; allowed: {', '.join(INPUT_KINDS)}")
    w_sp = short_period_estimate(aircraft)
    amp = float(np.deg2rad(rng.uniform(1.5, 3.0)))
    if kind == "doublet":
        return InputDesign(kind="doublet", amplitude=amp, pulse_s=1.6 / w_sp * rng.uniform(0.8, 1.2))
    if kind == "3211":
        return InputDesign(kind="3211", amplitude=amp, pulse_s=0.9 / w_sp * rng.uniform(0.8, 1.2))
    if kind == "chirp":
        return InputDesign(kind="chirp", amplitude=amp, duration_s=float(rng.uniform(14, 18)),
                           band_hz=(0.1, 2.0), chirp_law="exponential", fade_s=1.5)
    return InputDesign(kind="multisine", amplitude=amp, duration_s=12.0, band_hz=(0.15, 2.0), fade_s=0.5, periods=2)


def short_period_estimate(aircraft: Aircraft) -> float:
    """Undamped short-period frequency of the quasi-steady model [rad/s]."""
    from indicial.model.timesim import steady_state_space

    A = steady_state_space(aircraft, full_parameters(aircraft, "steady")).A
    return float(np.sqrt(abs(np.linalg.det(A))))


def _servo(aircraft: Aircraft) -> ServoSetup:
    return ServoSetup(channel=2, elevator=ElevatorSetup(throw_rad=aircraft.elevator_throw_rad, sign=aircraft.elevator_sign))


def pwm_quantised(servo: ServoSetup, de: np.ndarray) -> np.ndarray:
    """The deflection [rad] a PWM servo executes for commanded de: whole us, truncated towards trim.

    A millionth of a microsecond away from trim keeps the writers' own truncation of these
    values on the same integer.
    """
    pwm = servo.pwm_from_command(servo.command_from_de(de))
    q = servo.pwm_trim + np.trunc(pwm - servo.pwm_trim)
    q = q + 1e-6 * np.sign(q - servo.pwm_trim)
    return servo.de_from_command(servo.command_from_pwm(q))


def to_flight(aircraft: Aircraft, series: Any, *, seed: int, sysid_chirps: bool) -> SimulatedFlight:
    """An ingest.SimulatedFlight from a model.SimulatedSeries, with the aircraft's elevator."""
    servo = _servo(aircraft)
    runs = tuple(SysIdRun(t_start_s=t0, t_stop_s=t1, f_start_hz=0.1, f_stop_hz=2.0,
                          magnitude=float(np.max(np.abs(series.channels["de"])) / servo.elevator.throw_rad))
                 for t0, t1, kind in series.maneuvers if kind == "chirp" and sysid_chirps)
    return SimulatedFlight(
        time_s=series.time_s, channels=series.channels,
        servo=servo, sysid=runs, modes=((0.0, "FBWA"),),
        maneuvers=tuple(TrueManeuver(t_start_s=t0, t_end_s=t1, input=k) for t0, t1, k in series.maneuvers),
        seed=seed)


@dataclass(frozen=True, kw_only=True)
class LogSpec:
    """One synthetic log of a campaign."""

    file: str
    maneuvers: tuple[str, ...]
    effects: Mapping[str, float] = field(default_factory=dict)
    sigma_w: float = 0.5  # [m/s] RMS vertical turbulence
    seed: int = 0
    airspeed: float | None = None  # [m/s] true airspeed; None: the aircraft's
    options: Mapping[str, Any] = field(default_factory=dict)  # writer options (e.g. encoding for MCAP)


def simulate_log(aircraft: Aircraft, spec: LogSpec, out: Path) -> dict[str, Any]:
    """Simulate and write one log; returns its manifest entry (truth, seed, maneuvers)."""
    rng = np.random.default_rng([spec.seed, 7])
    if spec.airspeed is not None:
        aircraft = aircraft.with_flight(FlightCondition(airspeed=spec.airspeed, rho=aircraft.flight.rho))
    designs = tuple(designs_for(aircraft, k, rng) for k in spec.maneuvers)
    truth = full_parameters(aircraft, "steady", truth_overrides(dict(spec.effects)))
    fmt = SUFFIXES.get(Path(spec.file).suffix.lower())
    if fmt is None:
        raise ValueError(f"{spec.file}: the suffix must be one of {', '.join(SUFFIXES)}")
    servo = _servo(aircraft)
    # A PWM servo executes whole microseconds (ArduPilot truncates towards trim), so the
    # aircraft flies the quantised command; ULog and MCAP carry the float command.
    actuator = (lambda de: pwm_quantised(servo, de)) if fmt in ("dataflash", "tlog") else None
    series = simulate_flight(aircraft, FlightPlan(designs=designs, sigma_w=spec.sigma_w, quiet_s=10.0), truth,
                             seed=spec.seed, actuator=actuator)
    flight = to_flight(aircraft, series, seed=spec.seed, sysid_chirps=(fmt == "dataflash"))
    path = out / spec.file
    path.parent.mkdir(parents=True, exist_ok=True)
    write_log(flight, path, fmt, **spec.options)
    return {
        "file": spec.file, "format": fmt, "seed": spec.seed, "aircraft": aircraft.name,
        "effects": dict(spec.effects), "sigma_w_mps": spec.sigma_w, "airspeed_mps": aircraft.flight.airspeed,
        "rho_kgm3": aircraft.flight.rho, "writer_options": dict(spec.options),
        "truth": {k: truth[k] for k in ("CLa_w", "CLa_t", "deps_dalpha", "Cmq", "Cmde", "CLde", "Cmadot",
                                        "k_lift", "k_downwash", "tau_de", "tau_alpha", "tau_q", "x_vane", "T_alpha")},
        "maneuvers": [{"t_start_s": round(t0, 4), "t_end_s": round(t1, 4), "input": k} for t0, t1, k in series.maneuvers],
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "bytes": path.stat().st_size,
    }


def load_campaign(path: Path) -> tuple[Aircraft, list[LogSpec]]:
    """A campaign TOML: ``aircraft = NAME or PATH``, ``[[log]]`` tables with file, maneuvers,
    effects = {NAME = VALUE}, sigma_w [m/s], seed, airspeed [m/s], options = {writer options}."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"{path}: cannot read campaign ({exc})") from None
    aircraft = Aircraft.load(data.get("aircraft", "paper-table3"))
    specs = []
    for i, log in enumerate(data.get("log", [])):
        try:
            specs.append(LogSpec(file=str(log["file"]), maneuvers=tuple(log["maneuvers"]),
                                 effects={str(k): float(v) for k, v in log.get("effects", {}).items()},
                                 sigma_w=float(log.get("sigma_w", 0.5)), seed=int(log.get("seed", i)),
                                 airspeed=float(log["airspeed"]) if "airspeed" in log else None,
                                 options=dict(log.get("options", {}))))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path}: log {i}: {exc!s} (needs file, maneuvers; optional effects, sigma_w, seed)") from None
    if not specs:
        raise ValueError(f"{path}: no [[log]] tables")
    return aircraft, specs


def run_campaign(path: Path, out: Path, *, command: str) -> Path:
    """Write every log of a campaign and ``manifest.json`` beside them."""
    aircraft, specs = load_campaign(path)
    entries = [simulate_log(aircraft, s, out) for s in specs]
    manifest = {"command": command, "campaign": path.name, "aircraft": aircraft.name,
                "note": "truth is the quasi-steady model plus the listed effects, with Dryden turbulence and sensor noise",
                "logs": entries}
    mpath = out / "manifest.json"
    mpath.write_text(json.dumps(manifest, indent=2) + "\n")
    return mpath


def simulate_one(aircraft: Aircraft, maneuver: str, fmt: str, out: Path, *, seed: int,
                 effects: Mapping[str, float], repeats: int = 4, sigma_w: float = 0.5) -> dict[str, Any]:
    """`indicial simulate`: a log with ``repeats`` maneuvers of one kind."""
    if not out.suffix:
        out = out.with_suffix(FORMAT_SUFFIX[fmt])
    if SUFFIXES.get(out.suffix.lower()) != fmt:
        raise ValueError(f"{out}: this format writes {FORMAT_SUFFIX[fmt]} files; name the output accordingly")
    if repeats < 1:
        raise ValueError(f"{repeats=} must be at least 1")
    if sigma_w < 0:
        raise ValueError(f"--turbulence {sigma_w}: an RMS gust velocity cannot be negative [m/s]")
    spec = LogSpec(file=out.name, maneuvers=tuple([maneuver] * repeats), effects=dict(effects), seed=seed,
                   sigma_w=sigma_w)
    return simulate_log(aircraft, spec, out.parent)


def parse_effects(items: Sequence[str]) -> dict[str, float]:
    """``NAME=VALUE`` strings to a dict, with errors that list the effects."""
    from indicial.model import EFFECTS

    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in EFFECTS:
            raise ValueError(f"--effect {item!r}: expected NAME=VALUE with NAME one of {', '.join(EFFECTS)}")
        try:
            out[name] = float(value)
        except ValueError:
            raise ValueError(f"--effect {item!r}: {value!r} is not a number ({EFFECTS[name].unit})") from None
    return out
