"""Long elevator pulses flown by JSBSim's aircraft: the phugoid the 2-state model does not have (issue 29).

The fleet's flights (``jsbsim_fleet``: trim, FGLinearization's truth, a log an autopilot would
write) with one input the short period alone cannot explain: a step of the elevator held about
half a phugoid period (10-20 s) and a record of the minute after it, the airspeed and the pitch
attitude swinging through it. The truth is JSBSim's full longitudinal linearisation at trim:
its (u, alpha, theta, q) block, SI, beside the fleet's 2-state derivatives.

    python -m testbed.jsbsim_phugoid --out DIR [AIRCRAFT ...]   # logs, TOMLs, the table
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from testbed import jsbsim_fleet as fleet
from testbed.jsbsim_flights import FT, Maneuver

#: The aircraft the test flies: a light one and a business jet (the issue's 7.5 t jet is between them).
PLANES: Final = ("c172p", "global5000")
#: Lanchester's phugoid frequency sqrt(2) g / U; the pulse is held half its period, within 10-20 s.
PULSE_S: Final = (10.0, 20.0)
#: The pulse's size: a steady airspeed change of this share of U (the linearisation's own static gain),
#: but at least ``MIN_PULSE_DEG`` (twice detection's 0.5 deg threshold: the logged servo output of a
#: 0.65 deg surface pulse read 0.41 deg on the c172p) and at most a quarter of the throw.
SPEED_SHARE: Final = 0.08
MIN_PULSE_DEG: Final = 0.2


@dataclass(frozen=True, kw_only=True)
class Longitudinal:
    """JSBSim's (u, alpha, theta, q) block at trim, SI: u' = X_u u + X_alpha alpha + X_theta theta + X_q q,
    alpha' = Z_u u + ..., q' = M_u u + ...; the rest of the linearisation (engine, altitude) left out."""

    X_u: float  # [1/s]
    X_alpha: float  # [m/s^2]
    X_theta: float  # [m/s^2], -g cos(gamma0)
    Z_u: float  # [1/m]
    M_u: float  # [1/(m s)]
    A: tuple[tuple[float, ...], ...]  # the 4 x 4 block (u [m/s], alpha, theta, q)
    B: tuple[float, ...]  # per radian of surface
    omega_ph: float  # the block's slow pair [rad/s]
    zeta_ph: float


def longitudinal(fdm: Any) -> Longitudinal:
    """From ``FGLinearization`` (it suspends the FDM's integration: never fly ``fdm`` afterwards)."""
    import jsbsim

    emap = fleet.elevator_map(fdm)
    with fleet._scratch():
        lin = jsbsim.FGLinearization(fdm)
    A, B = np.asarray(lin.system_matrix), np.asarray(lin.input_matrix)
    x, u = list(lin.x_names), list(lin.u_names)
    idx = [x.index(k) for k in ("Vt", "Alpha", "Theta", "Q")]
    scale = np.array([FT, 1.0, 1.0, 1.0])  # Vt is in ft/s
    A4 = A[np.ix_(idx, idx)] * scale[:, None] / scale[None, :]
    B4 = B[idx, u.index("DeCmd")] * scale / emap.slope
    lam = np.linalg.eigvals(A4)
    slow = lam[np.argmin(np.abs(lam))]
    return Longitudinal(X_u=float(A4[0, 0]), X_alpha=float(A4[0, 1]), X_theta=float(A4[0, 2]), Z_u=float(A4[1, 0]),
                        M_u=float(A4[3, 0]), A=tuple(map(tuple, A4.tolist())), B=tuple(B4.tolist()),
                        omega_ph=float(abs(slow)), zeta_ph=float(-slow.real / abs(slow)))


def pulse_for(truth: fleet.Truth, lon: Longitudinal, airspeed: float) -> Maneuver:
    """The issue's maneuver: the fleet's 3211 (sized to the short period), then a step held half a
    Lanchester phugoid period (within ``PULSE_S``), sized for a steady speed change of ``SPEED_SHARE``
    of U by the linearisation's own gain."""
    width = float(np.clip(math.pi / (math.sqrt(2.0) * fleet.G0 / airspeed), *PULSE_S))
    steady = np.linalg.solve(np.asarray(lon.A), -np.asarray(lon.B))  # x per radian, held
    amp = SPEED_SHARE * airspeed / max(abs(float(steady[0])), 1e-9)
    amp = float(np.clip(amp, math.radians(MIN_PULSE_DEG), math.radians(0.25 * truth.throw_deg)))
    m3211 = fleet.maneuvers(truth)["3211"]
    return Maneuver(kind="3211+pulse", amplitude_rad=m3211.amplitude_rad, unit_s=m3211.unit_s, pulse_s=width,
                    pulse_rad=amp)


@dataclass(frozen=True, kw_only=True)
class PulseFlight:
    """One aircraft's pulse log, its TOML, the truths and where the input sits in the log."""

    log: Path
    aircraft: Path
    truth: fleet.Truth
    lon: Longitudinal
    trim: fleet.Trim
    pulse: Maneuver
    window_s: tuple[float, float]  # the record, in seconds from the log's first sample
    band_hz: tuple[float, float]


def make_pulse_flight(folder: Path, name: str, *, noise: float = 1.0, seed: int = 0) -> PulseFlight:
    """Trim, the truths (from FDMs of their own), fly the pulse, write the tlog and the TOML
    (``seed``: another flight of the same aircraft, its gust-free sensor noise drawn anew)."""
    plane = fleet.BY_NAME[name]
    folder.mkdir(parents=True, exist_ok=True)
    fdm = fleet.trimmed(plane)
    tr = fleet.trim_of(fdm, plane.model)
    truth = fleet.truth_at_trim(fdm, tr)
    lon = longitudinal(fleet.trimmed(plane))
    pulse = pulse_for(truth, lon, tr.airspeed)
    rec = fleet.fly(plane, truth, pulse, seed=1000 * plane.seed + 29 + 2 * seed)
    sensed = fleet.sense(plane, truth, rec, 1000 * plane.seed + 30 + 2 * seed, noise)
    log = folder / f"{name}_pulse.tlog"
    fleet.write_tlog(log, plane, rec, sensed)
    aircraft = folder / f"jsbsim_{name}.toml"
    fleet.aircraft_toml(aircraft, tr, truth)
    start = rec.lead_s - 1.0  # the log's clock starts at its first sample; 1 s of trim before the input
    window = (start, float(rec.t[-1] - rec.t[0]) - 0.5)  # the slow streams end a little before the fast ones
    band = (0.5 * lon.omega_ph / (2 * math.pi), 2.2 * truth.omega_sp / (2 * math.pi))
    (folder / f"truth_{name}_pulse.json").write_text(json.dumps(
        {"truth": asdict(truth), "longitudinal": asdict(lon), "trim": asdict(tr), "pulse": asdict(pulse),
         "window_s": window, "band_hz": band}, indent=1))
    return PulseFlight(log=log, aircraft=aircraft, truth=truth, lon=lon, trim=tr, pulse=pulse, window_s=window,
                       band_hz=band)


CHECKED: Final = ("M_alpha", "M_q", "M_de")


def identify(fl: PulseFlight, *extra: str) -> fleet.Outcome:
    """identify over the pulse's record and band, the same for both models (``--with phugoid`` or not);
    ``--force``: the 2-state model's vetting rejects the record for its speed change (which the phugoid
    model keeps, with a warning), and the comparison wants both fits."""
    w, b = fl.window_s, fl.band_hz
    return fleet.identify_log(fl.log, fl.aircraft, ("--model", "steady", "--window", f"{w[0]:.2f}:{w[1]:.2f}",
                                                    "--band", f"{b[0]:.4f}:{b[1]:.3f}", "--force", *extra))


def errors(fl: PulseFlight, out: fleet.Outcome) -> dict[str, float]:
    truth = fl.truth.dimensional()
    return {k: out.derivatives[k] / truth[k] - 1.0 for k in CHECKED}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("aircraft", nargs="*", help=f"JSBSim models (default {', '.join(PLANES)})")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    for name in args.aircraft or PLANES:
        fl = make_pulse_flight(args.out / name, name)
        two, four = identify(fl), identify(fl, "--with", "phugoid")
        print(f"{name}: 3211 {math.degrees(fl.pulse.amplitude_rad):.2f} deg, "
              f"pulse {math.degrees(fl.pulse.pulse_rad):.2f} deg for {fl.pulse.pulse_s:.1f} s; "
              f"phugoid {fl.lon.omega_ph:.3f} rad/s zeta {fl.lon.zeta_ph:.3f}; X_u {fl.lon.X_u:.4f}, "
              f"M_u {fl.lon.M_u:.5f}, Z_u {fl.lon.Z_u:.5f} (-2g/U^2 {-2 * fleet.G0 / fl.trim.airspeed**2:.5f})")
        for label, out in (("2-state", two), ("--with phugoid", four)):
            if not out.identified:
                print(f"  {label}: not identified: {out.reason}")
                continue
            shown = ", ".join(f"{k} {100 * e:+.1f} %" for k, e in errors(fl, out).items())
            params = out.doc["maneuvers"][0]["models"]["steady"]["params"]
            xu = f", X_u {params['X_u']['value']:.4f} ± {params['X_u']['std_corrected']:.4f}" if "X_u" in params else ""
            print(f"  {label}: {shown}{xu}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
