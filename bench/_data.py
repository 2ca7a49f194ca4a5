"""Benchmark inputs, made at bench time by the project's own simulator and writers.

Nothing made here is committed: files go to ``bench/_data/`` (git-ignored) and are reused while
their parameters (and this module's ``VERSION``) stay the same; a JSON sidecar beside each
file records how it was made.

* ``long_log(case, mb)``: one long flight of many maneuvers, about ``mb`` MB in the case's
  format. ``synth.campaign.simulate_log`` is quadratic in the number of maneuvers
  (``model.inputs.render`` convolves every pulse input over the whole flight's grid), so a
  long flight is simulated in segments of ``SEGMENT`` maneuvers exactly as ``simulate_log``
  simulates one log (same designs, PWM-quantised actuator, ``to_flight``; the sample logs'
  unsteady truth and 0.1 m/s turbulence), joined end to end on one uniform time grid (the
  altitude made continuous) and written once by ``synth.writers.write_log``.
* ``campaign_copies(copies)``: the sample-log campaign (``sample_logs/campaign.toml``)
  re-simulated with other seeds by ``synth.campaign.simulate_log``: distinct contents (hence
  distinct content hashes for ``run_batch``), the same mix of formats and maneuvers.
* ``tiny_log()``: one short doublet, for the fixed cost of a batch task.
* ``OtherLoad``: how much CPU the machine's other processes took while a suite ran.
"""

from __future__ import annotations

import json
import os
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "_data"
SAMPLES = ROOT / "sample_logs"
AIRCRAFT = "paper-table3"
VERSION = 1  # bump when the generation below changes
SEGMENT = 40  # maneuvers simulated at once
KINDS = ("doublet", "3211", "chirp", "multisine")


@dataclass(frozen=True, kw_only=True)
class Case:
    """One benchmarked format: file suffix, writer options, and how dense the format is."""

    name: str
    suffix: str
    options: dict[str, Any] = field(default_factory=dict)
    mb_per_maneuver: float = 0.3  # measured: a 40-maneuver flight (~18 s each with 10 s trim) in this format


CASES: tuple[Case, ...] = (
    Case(name="dataflash", suffix=".bin", mb_per_maneuver=18.94 / 40),
    Case(name="tlog", suffix=".tlog", mb_per_maneuver=5.21 / 40),
    Case(name="ulog", suffix=".ulg", mb_per_maneuver=12.58 / 40),
    Case(name="mcap-ros2", suffix=".mcap", options={"encoding": "ros2"}, mb_per_maneuver=12.80 / 40),
    Case(name="mcap-json", suffix=".mcap", options={"encoding": "json"}, mb_per_maneuver=18.58 / 40),
)


def bench_mb(default: float = 100.0) -> float:
    """Size of the big logs [MB] from ``INDICIAL_BENCH_MB`` (default 100)."""
    raw = os.environ.get("INDICIAL_BENCH_MB", "")
    try:
        mb = float(raw) if raw else default
    except ValueError:
        raise SystemExit(f"INDICIAL_BENCH_MB={raw!r} is not a number of megabytes") from None
    if not mb > 0:
        raise SystemExit(f"INDICIAL_BENCH_MB={raw!r} must be positive")
    return mb


def aircraft() -> Any:
    from indicial.model import Aircraft

    return Aircraft.preset(AIRCRAFT)


def _cached(path: Path, params: dict[str, Any]) -> bool:
    meta = path.with_name(path.name + ".json")
    if not (path.exists() and meta.exists()):
        return False
    try:
        rec = json.loads(meta.read_text())
    except ValueError:
        return False
    return rec.get("params") == params and rec.get("bytes") == path.stat().st_size


def _record(path: Path, params: dict[str, Any], **extra: Any) -> None:
    rec = {"params": params, "bytes": path.stat().st_size, **extra}
    path.with_name(path.name + ".json").write_text(json.dumps(rec, indent=1) + "\n")


def _segment(ac: Any, fmt: str, kinds: tuple[str, ...], seed: int) -> Any:
    """One ``model.SimulatedSeries`` of ``kinds``, simulated as ``synth.campaign.simulate_log`` does."""
    from indicial.model import FlightPlan, full_parameters, simulate_flight, truth_overrides
    from indicial.synth.flights import designs_for, pwm_quantised, servo_for

    rng = np.random.default_rng([seed, 7])
    designs = tuple(designs_for(ac, k, rng) for k in kinds)
    truth = full_parameters(ac, "steady", truth_overrides({"unsteady": 1.0}))
    servo = servo_for(ac)
    actuator = (lambda de: pwm_quantised(servo, de)) if fmt in ("dataflash", "tlog") else None
    return simulate_flight(ac, FlightPlan(designs=designs, sigma_w=0.1, quiet_s=10.0), truth, seed=seed,
                           actuator=actuator)


def long_flight(fmt: str, maneuvers: int, seed: int) -> Any:
    """A ``synth.SimulatedFlight`` of ``maneuvers`` maneuvers (segments joined end to end)."""
    from indicial.synth import SimulatedFlight
    from indicial.synth.flights import to_flight

    ac = aircraft()
    kinds = [KINDS[i % len(KINDS)] for i in range(maneuvers)]
    parts, offset_n, dt = [], 0, None
    for k, first in enumerate(range(0, maneuvers, SEGMENT)):
        series = _segment(ac, fmt, tuple(kinds[first:first + SEGMENT]), seed * 1000 + k)
        flight = to_flight(ac, series, seed=seed, sysid_chirps=(fmt == "dataflash"))
        dt = float(flight.time_s[1] - flight.time_s[0])
        parts.append((offset_n, flight))
        offset_n += flight.time_s.size
    assert dt is not None
    t = np.arange(offset_n) * dt
    names = list(parts[0][1].channels)
    chans: dict[str, list[np.ndarray]] = {n: [] for n in names}
    alt_shift = 0.0
    for i, (_, f) in enumerate(parts):
        for n in names:
            v = np.asarray(f.channels[n])
            if n == "altitude":  # continue from where the previous segment ended
                if i:
                    alt_shift = chans[n][-1][-1] - v[0]
                v = v + alt_shift
            chans[n].append(v)
    shifts = [n0 * dt for n0, _ in parts]
    from dataclasses import replace

    sysid = tuple(replace(r, t_start_s=r.t_start_s + s, t_stop_s=r.t_stop_s + s)
                  for s, (_, f) in zip(shifts, parts) for r in f.sysid)
    man = tuple(replace(m, t_start_s=m.t_start_s + s, t_end_s=m.t_end_s + s)
                for s, (_, f) in zip(shifts, parts) for m in f.maneuvers)
    first_flight = parts[0][1]
    return SimulatedFlight(time_s=t, channels={n: np.concatenate(v) for n, v in chans.items()},
                           servo=first_flight.servo, sysid=sysid, modes=first_flight.modes, maneuvers=man, seed=seed)


def long_log(case: Case, mb: float, *, seed: int = 1, quiet: bool = False) -> Path:
    """A log of about ``mb`` MB in the case's format (made once, then reused from bench/_data)."""
    from indicial.ingest.registry import SUFFIXES
    from indicial.synth.writers import write_log

    fmt = SUFFIXES[case.suffix]
    maneuvers = max(1, int(round(mb / case.mb_per_maneuver)))
    params = {"version": VERSION, "case": case.name, "maneuvers": maneuvers, "seed": seed, "options": case.options,
              "aircraft": AIRCRAFT, "segment": SEGMENT}
    tag = f"{mb:g}".replace(".", "p")
    path = DATA / f"long-{case.name}-{tag}MB-s{seed}{case.suffix}"
    if _cached(path, params):
        return path
    DATA.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if not quiet:
        print(f"   (generating {path.name}: {maneuvers} maneuvers ...)", flush=True)
    flight = long_flight(fmt, maneuvers, seed)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}{path.suffix}")
    write_log(flight, tmp, fmt, **case.options)
    os.replace(tmp, path)
    _record(path, params, duration_s=flight.duration_s, seconds_to_make=round(time.perf_counter() - t0, 1),
            made_on=platform.node())
    return path


def campaign_copies(copies: int) -> list[Path]:
    """The sample campaign re-simulated ``copies`` times with other seeds (cached)."""
    from indicial.synth.campaign import LogSpec, load_campaign, simulate_log

    ac, specs = load_campaign(SAMPLES / "campaign.toml")
    out: list[Path] = []
    for c in range(1, copies + 1):
        folder = DATA / "campaign" / f"copy{c:03d}"
        for s in specs:
            spec = LogSpec(file=s.file, maneuvers=s.maneuvers, effects=dict(s.effects), sigma_w=s.sigma_w,
                           seed=s.seed + 1000 * c, airspeed=s.airspeed, options=dict(s.options))
            path = folder / s.file
            params = {"version": VERSION, "file": s.file, "maneuvers": list(s.maneuvers), "effects": dict(s.effects),
                      "sigma_w": s.sigma_w, "seed": spec.seed, "airspeed": s.airspeed, "options": dict(s.options)}
            if not _cached(path, params):
                simulate_log(ac, spec, folder)
                _record(path, params)
            out.append(path)
    return out


def tiny_log() -> Path:
    """A short DataFlash log with one doublet (cached)."""
    from indicial.synth.campaign import LogSpec, simulate_log

    path = DATA / "tiny" / "tiny.bin"
    params = {"version": VERSION, "maneuvers": ["doublet"], "seed": 5, "sigma_w": 0.1}
    if not _cached(path, params):
        simulate_log(aircraft(), LogSpec(file=path.name, maneuvers=("doublet",), seed=5, sigma_w=0.1,
                                         effects={"unsteady": 1.0}), path.parent)
        _record(path, params)
    return path


def sample_logs() -> list[Path]:
    """The bundled sample logs (every format), sorted."""
    return sorted(p for p in SAMPLES.iterdir() if p.suffix in (".bin", ".tlog", ".ulg", ".mcap"))


def machine() -> str:
    """One line: cores, CPU model, Python."""
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {model}, Python {platform.python_version()}"


def _busy_seconds() -> float | None:
    """CPU seconds all processes of the machine have used (``/proc/stat``), None without it."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except OSError:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


class OtherLoad:
    """How busy the rest of the machine was while a suite ran: CPU seconds of every process
    (``/proc/stat``) less this process's and its waited-for children's (``os.times``), as a
    fraction of one core. Timings are only comparable when it stays near 0."""

    def __enter__(self) -> OtherLoad:
        self.t0, self.busy0, self.own0 = time.perf_counter(), _busy_seconds(), sum(os.times()[:4])
        return self

    def __exit__(self, *exc: object) -> None:
        busy1, own1 = _busy_seconds(), sum(os.times()[:4])
        wall = time.perf_counter() - self.t0
        if self.busy0 is None or busy1 is None or wall <= 0:
            self.text = "other processes' load: unknown (no /proc/stat)"
            return
        other = max(0.0, (busy1 - self.busy0) - (own1 - self.own0))
        self.text = (f"other processes' load while this ran: {other / wall:.2f} of one core "
                     f"({other:.0f} CPU s in {wall:.0f} s; {os.cpu_count()} cores)")
