"""Synthetic flights written as real log files: `simulate`, campaigns and the sample logs.

A campaign (TOML) lists logs, each a sequence of maneuvers with a truth (effects, turbulence,
seed); ``simulate_log`` simulates one (``synth.flights``), writes it (``synth.writers``) and
returns its manifest entry.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from indicial.ingest.registry import FORMAT_SUFFIX, SUFFIXES
from indicial.model import Aircraft, FlightCondition, FlightPlan, full_parameters, simulate_flight, truth_overrides

from .checks import check_effect, check_relative, check_repeats, check_sigma_w, confined
from .flights import designs_for, phugoid_estimate, pwm_quantised, servo_for, to_flight
from .writers import write_log, writer_options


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
    #: InputDesign fields that replace the aircraft-sized defaults of every maneuver (a designed
    #: flight: band_hz, duration_s, amplitude [rad]; ``indicial design``'s simulate_args)
    inputs: Mapping[str, Any] = field(default_factory=dict)


def simulate_log(aircraft: Aircraft, spec: LogSpec, out: Path) -> dict[str, Any]:
    """Simulate and write one log; returns its manifest entry (truth, seed, maneuvers)."""
    rng = np.random.default_rng([spec.seed, 7])
    if spec.airspeed is not None:
        aircraft = aircraft.with_flight(FlightCondition(airspeed=spec.airspeed, rho=aircraft.flight.rho))
    designs = tuple(replace(designs_for(aircraft, k, rng), **spec.inputs) for k in spec.maneuvers)
    truth = full_parameters(aircraft, "steady", truth_overrides(dict(spec.effects)))
    fmt = SUFFIXES.get(Path(spec.file).suffix.lower())
    if fmt is None:
        raise ValueError(f"{spec.file}: the suffix must be one of {', '.join(SUFFIXES)}")
    servo = servo_for(aircraft)
    # A PWM servo executes whole microseconds (ArduPilot truncates towards trim), so the
    # aircraft flies the quantised command; ULog and MCAP carry the float command.
    actuator = (lambda de: pwm_quantised(servo, de)) if fmt in ("dataflash", "tlog") else None
    # A long pulse, or any input with the phugoid in the truth, is followed by a phugoid period of
    # quiet flight (the speed swings through it; the next record starts near trim).
    slow = "pulse" in spec.maneuvers or bool(spec.effects.get("phugoid", 0.0))
    quiet = max(10.0, 2.0 * np.pi / phugoid_estimate(aircraft)) if slow else 10.0
    series = simulate_flight(aircraft, FlightPlan(designs=designs, sigma_w=spec.sigma_w, quiet_s=quiet), truth,
                             seed=spec.seed, actuator=actuator)
    flight = to_flight(aircraft, series, seed=spec.seed, sysid_chirps=(fmt == "dataflash"),
                       band_hz=designs[0].band_hz if designs else (0.1, 2.0))
    path = confined(out, spec.file, "file")
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        write_log(flight, path, fmt, **spec.options)
    except ValueError as exc:  # a writer option's value (e.g. an MCAP encoding it does not know)
        raise ValueError(f"{spec.file}: {exc}") from None
    except TypeError as exc:  # an option whose default is None takes any kind of value until the writer uses it
        if not spec.options:
            raise
        raise ValueError(f"{spec.file}: options {dict(spec.options)!r}: a value of the wrong kind ({exc})") from None
    return {
        "file": spec.file, "format": fmt, "seed": spec.seed, "aircraft": aircraft.name,
        "effects": dict(spec.effects), "sigma_w_mps": spec.sigma_w, "airspeed_mps": aircraft.flight.airspeed,
        "rho_kgm3": aircraft.flight.rho, "writer_options": dict(spec.options),
        "truth": {k: truth[k] for k in ("CLa_w", "CLa_t", "deps_dalpha", "Cmq", "Cmde", "CLde", "Cmadot",
                                        "k_lift", "k_downwash", "tau_de", "tau_alpha", "tau_q", "x_vane", "T_alpha")}
                 | ({k: truth[k] for k in ("k_phugoid", "X_u", "M_u", "X_alpha")} if truth["k_phugoid"] else {}),
        "maneuvers": [{"t_start_s": round(t0, 4), "t_end_s": round(t1, 4), "input": k}
                      for t0, t1, k in series.maneuvers],
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
        "bytes": path.stat().st_size,
    }


def load_campaign(path: Path) -> tuple[Aircraft, list[LogSpec]]:
    """A campaign TOML: ``aircraft = NAME or PATH``, ``[[log]]`` tables with file, maneuvers,
    effects = {NAME = VALUE}, sigma_w [m/s], seed, airspeed [m/s], options = {writer options}."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read campaign ({getattr(exc, 'strerror', None) or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not a TOML campaign file ({exc})") from None
    unknown = sorted(set(data) - {"aircraft", "log", "description", "notes"})
    if unknown:
        raise ValueError(f"{path}: unknown key {unknown[0]!r}; allowed: aircraft, log, description, notes")
    if not isinstance(data.get("log", []), list):
        raise ValueError(f"{path}: key 'log' must be [[log]] tables")
    aircraft = Aircraft.load(data.get("aircraft", "paper-table3"))
    specs = [_log_spec(path, i, log) for i, log in enumerate(data.get("log", []))]
    if not specs:
        raise ValueError(f"{path}: no [[log]] tables")
    return aircraft, specs


_LOG_KEYS = ("file", "maneuvers", "effects", "sigma_w", "seed", "airspeed", "options")


def _log_spec(path: Path, i: int, log: Any) -> LogSpec:
    """One ``[[log]]`` table, every value checked; errors name the file, the log, the key and the value."""
    from indicial.model.inputs import INPUT_KINDS

    where = f"{path}: log {i}"
    if not isinstance(log, dict):
        raise ValueError(f"{where}: must be a [[log]] table")
    unknown = sorted(set(log) - set(_LOG_KEYS))
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}; allowed: {', '.join(_LOG_KEYS)}")
    for key in ("file", "maneuvers"):
        if key not in log:
            raise ValueError(f"{where}: key {key!r} missing (needs file, maneuvers; optional effects, sigma_w, "
                             "seed, airspeed, options)")
    file = log["file"]
    if not isinstance(file, str):
        raise ValueError(f"{where}: file = {file!r}: must be a file name")
    check_relative(file, f"{where}: file")  # checked again against --out before writing
    maneuvers = log["maneuvers"]
    if isinstance(maneuvers, str) or not isinstance(maneuvers, list) or not maneuvers:
        raise ValueError(f"{where}: maneuvers = {maneuvers!r}: must be a list of {', '.join(INPUT_KINDS)}")
    for m in maneuvers:
        if m not in INPUT_KINDS:
            raise ValueError(f"{where}: maneuvers: unknown maneuver {m!r}; allowed: {', '.join(INPUT_KINDS)}")
    effects = log.get("effects", {})
    if not isinstance(effects, dict):
        raise ValueError(f"{where}: effects = {effects!r}: must be a table {{NAME = VALUE}}")
    checked: dict[str, float] = {}
    for k, v in effects.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"{where}: effects.{k} = {v!r}: must be a number")
        checked[str(k)] = check_effect(str(k), float(v), f"{where}: effects.{k}")
    num = {}
    for key in ("sigma_w", "airspeed"):
        if key in log:
            v = log[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"{where}: {key} = {v!r}: must be a number")
            num[key] = float(v)
    if "sigma_w" in num:
        check_sigma_w(num["sigma_w"], f"{where}: sigma_w")
    if "airspeed" in num and not 1.0 < num["airspeed"] < 400.0:
        raise ValueError(f"{where}: airspeed = {num['airspeed']!r}: must be a true airspeed in (1, 400) m/s")
    seed = log.get("seed", i)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"{where}: seed = {seed!r}: must be a whole number >= 0")
    options = log.get("options", {})
    if not isinstance(options, dict):
        raise ValueError(f"{where}: options = {options!r}: must be a table of writer options")
    fmt = SUFFIXES.get(Path(file).suffix.lower())
    if fmt is None:
        raise ValueError(f"{where}: file = {file!r}: the suffix must be one of {', '.join(SUFFIXES)}")
    allowed = writer_options(fmt)
    for key, value in options.items():
        if key not in allowed:
            raise ValueError(f"{where}: options.{key}: not an option of the {fmt} writer ({file}); "
                             f"its options are {', '.join(allowed)}")
        if not _like(value, allowed[key]):
            raise ValueError(f"{where}: options.{key} = {value!r}: must be {_kind(allowed[key])} "
                             f"(the {fmt} writer's default is {allowed[key]!r})")
    return LogSpec(file=file, maneuvers=tuple(maneuvers), effects=checked, sigma_w=num.get("sigma_w", 0.5),
                   seed=seed, airspeed=num.get("airspeed"), options=dict(options))


def _kind(default: object) -> str:
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, (int, float)):
        return "a number"
    if isinstance(default, str):
        return "a string"
    return "a list of numbers" if isinstance(default, tuple) else "a value"


def _like(value: object, default: object) -> bool:
    """A TOML value of the kind of a writer option's default (None: any kind; the writer checks it)."""
    if default is None:
        return True
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, (int, float)):
        return isinstance(value, (int, float))
    if isinstance(default, tuple):
        return isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    return isinstance(value, type(default))


def run_campaign(path: Path, out: Path, *, command: str) -> Path:
    """Write every log of a campaign and ``manifest.json`` beside them.

    Every ``file`` is checked to stay inside ``out`` before anything is written.
    """
    aircraft, specs = load_campaign(path)
    for i, s in enumerate(specs):
        confined(out, s.file, f"{path}: log {i}: file")
    entries = [simulate_log(aircraft, s, out) for s in specs]
    manifest = {"command": command, "campaign": path.name, "aircraft": aircraft.name,
                "note": ("truth is the quasi-steady model plus the listed effects, with Dryden turbulence "
                         "and sensor noise"),
                "logs": entries}
    mpath = out / "manifest.json"
    mpath.write_text(json.dumps(manifest, indent=2) + "\n")
    return mpath


def simulate_one(aircraft: Aircraft, maneuver: str, fmt: str, out: Path, *, seed: int,
                 effects: Mapping[str, float], repeats: int = 4, sigma_w: float = 0.5,
                 options: Mapping[str, Any] | None = None, inputs: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """`indicial simulate`: a log with ``repeats`` maneuvers of one kind (``options``: the writer's, e.g.
    ``encoding`` for MCAP; ``inputs``: InputDesign fields for every maneuver, a designed flight)."""
    if out.is_dir():
        example = out / f"flight{FORMAT_SUFFIX[fmt]}"
        raise ValueError(f"--out {out}: is a folder; name the log file to write, e.g. {example}")
    if not out.suffix:
        out = out.with_suffix(FORMAT_SUFFIX[fmt])
    if SUFFIXES.get(out.suffix.lower()) != fmt:
        raise ValueError(f"{out}: this format writes {FORMAT_SUFFIX[fmt]} files; name the output accordingly")
    check_repeats(repeats)
    check_sigma_w(sigma_w, "--turbulence")
    effects = {k: check_effect(k, v, f"--effect {k}") for k, v in effects.items()}
    spec = LogSpec(file=out.name, maneuvers=tuple([maneuver] * repeats), effects=dict(effects), seed=seed,
                   sigma_w=sigma_w, options=dict(options or {}), inputs=dict(inputs or {}))
    return simulate_log(aircraft, spec, out.parent)


def parse_effects(items: Sequence[str]) -> dict[str, float]:
    """``NAME=VALUE`` strings to a dict, with errors that list the effects."""
    from indicial.model import EFFECTS

    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or name not in EFFECTS:
            raise ValueError(f"--effect {item!r}: expected NAME=VALUE with NAME one of {', '.join(EFFECTS)}")
        if name in out:
            raise ValueError(f"--effect {item!r}: {name} is given twice; give each effect once")
        try:
            v = float(value)
        except ValueError:
            raise ValueError(f"--effect {item!r}: {value!r} is not a number ({EFFECTS[name].unit})") from None
        out[name] = check_effect(name, v, "--effect")
    return out
