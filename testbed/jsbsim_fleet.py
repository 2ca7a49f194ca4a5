"""A fleet of JSBSim's own aircraft, 0.4 t to 250 t, flown through elevator maneuvers and logged as
ArduPlane tlogs (pymavlink's encoder) and DataFlash .bin files (a minimal writer of this module).

Issue 22 item 7. Nothing here was designed by this project: the aircraft are the ones shipped in
JSBSim's wheel, each trimmed straight and level at a cruise condition of its own; the truth is
JSBSim's linearisation at that trim (``jsbsim.FGLinearization``), the alpha/q block reduced to the
dimensional derivatives of the 2-state model (alpha-dot effects folded in, as
testbed/jsbsim_flights.py does for the c172p) and to the model's quasi-steady parameters.
Each maneuver (3211, doublet, chirp) is sized to that aircraft's own short period. The elevator is
logged the way an autopilot logs it: the servo output, held at the autopilot's loop rate, in
integer PWM through SERVOn_MIN/TRIM/MAX/REVERSED/FUNCTION; the surface follows the output with a
transport lag of 10-40 ms (per aircraft). Noisy variants add sensor noise and a light vertical
gust (through JSBSim's wind). Nothing of ``indicial.synth`` is used.

    python -m testbed.jsbsim_fleet --out DIR [AIRCRAFT ...]   # logs, TOMLs, truth.json
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import struct
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager, redirect_stdout
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt
from indicial.pipeline import identify as identify_notes

from testbed import jsbsim_flights as jf
from testbed.jsbsim_flights import FT, RHO_SL, SLUG_FT3, Maneuver, _Writer, north_east, put_preamble, put_slow, zacc_mg

#: JSBSim's integration rate for the fleet. Cmq and Cmde move by under 1 % between 1600 and 3200 Hz
#: on the c172p (docs/JSBSIM_VALIDATION.md, item 3); the fleet checks M_alpha, M_q, M_de, Z_alpha.
SIM_HZ: Final = 1600
G0: Final = 9.80665
SLOW_HZ: Final = 10  # air data, position (VFR_HUD, SCALED_PRESSURE, ... ; ARSP, BARO)


@dataclass(frozen=True, kw_only=True)
class Servo:
    """The elevator's servo output: ArduPlane's SERVOn_* parameters for it."""

    channel: int = 2
    pwm_min: int = 1100
    pwm_trim: int = 1500
    pwm_max: int = 1900
    reversed: bool = False


@dataclass(frozen=True, kw_only=True)
class Plane:
    """One aircraft of the fleet: JSBSim model, trim condition, and how its autopilot logs."""

    model: str  # JSBSim's aircraft name
    kts: float  # true airspeed at trim [kt]
    ft: float  # altitude [ft]
    log_hz: int  # ATTITUDE/AOA/SERVO_OUTPUT_RAW (tlog), IMU/ATT/AOA/RCOU (.bin)
    loop_hz: int  # the autopilot's servo update rate (the output is held between updates)
    lag_s: float  # the surface's transport lag behind the servo output [s]
    servo: Servo = field(default_factory=Servo)
    seed: int = 0


#: The fleet, light to heavy. Trimmed with JSBSim's do_simple_trim at these conditions (pa28, c310,
#: L410, C130 did not trim at the conditions tried; fokker50/fokker100 need FlightGear properties).
FLEET: Final = (
    Plane(model="J3Cub", kts=60, ft=2000, log_hz=25, loop_hz=50, lag_s=0.020, seed=1),
    Plane(model="c172p", kts=85, ft=4000, log_hz=50, loop_hz=50, lag_s=0.015, seed=2),
    Plane(model="T37", kts=250, ft=12000, log_hz=100, loop_hz=400, lag_s=0.010,
          servo=Servo(channel=3, pwm_min=1000, pwm_trim=1520, pwm_max=2000), seed=3),
    # DHC6 at 128 kt: trim alpha 1.15 deg, inside one cell of its lift table (breakpoints every 2 deg,
    # slopes 3.4, 4.0, 4.9, 1.7 per rad from -2 to 6 deg) and of its pitching-moment table (0 and 5
    # deg), so the tangent the truth takes holds over a maneuver of +-1 deg. At 140 kt (alpha -0.41
    # deg, at the breakpoint) every maneuver crossed it: M_alpha +10 to +118 % against the tangent,
    # amplitude-dependent (half the doublet: +15 %), and every fit flagged model inadequate.
    Plane(model="DHC6", kts=128, ft=8000, log_hz=40, loop_hz=200, lag_s=0.030,
          servo=Servo(reversed=True), seed=4),
    Plane(model="global5000", kts=300, ft=15000, log_hz=50, loop_hz=100, lag_s=0.025, seed=5),
    Plane(model="737", kts=300, ft=15000, log_hz=25, loop_hz=100, lag_s=0.040,
          servo=Servo(channel=5, pwm_min=982, pwm_trim=1495, pwm_max=2006, reversed=True), seed=6),
    Plane(model="A320", kts=300, ft=15000, log_hz=50, loop_hz=400, lag_s=0.035, seed=7),
    Plane(model="MD11", kts=330, ft=20000, log_hz=25, loop_hz=50, lag_s=0.030, seed=8),
    Plane(model="B747", kts=330, ft=20000, log_hz=40, loop_hz=200, lag_s=0.020,
          servo=Servo(channel=6, pwm_min=1050, pwm_trim=1500, pwm_max=1950), seed=9),
)
BY_NAME: Final = {p.model: p for p in FLEET}
KINDS: Final = ("3211", "doublet", "chirp")


# --- JSBSim ------------------------------------------------------------------------------------


_SCRATCH: list[str] = []


@contextmanager
def _scratch() -> Iterator[None]:
    """Work in a scratch folder (JSBSim's outputs, which some aircraft declare, go there)."""
    if not _SCRATCH:
        _SCRATCH.append(tempfile.mkdtemp(prefix="jsbsim_fleet_"))
    here = os.getcwd()
    os.chdir(_SCRATCH[0])
    try:
        yield
    finally:
        os.chdir(here)


def trimmed(plane: Plane) -> Any:
    """A fresh FDM of ``plane`` trimmed straight and level (raises RuntimeError when it does not trim)."""
    import jsbsim

    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    with _scratch(), redirect_stdout(io.StringIO()):
        fdm.load_model(plane.model)
        n = 0
        while fdm.get_output_filename(n):  # outputs the aircraft declares (global5000's CSV): to the scratch folder
            fdm.set_output_filename(n, os.path.join(_SCRATCH[0], f"out{n}.csv"))
            n += 1
        fdm.disable_output()
    fdm.set_dt(1.0 / SIM_HZ)
    for k, v in {"ic/h-sl-ft": plane.ft, "ic/vt-kts": plane.kts, "ic/gamma-deg": 0.0, "ic/psi-true-deg": 0.0,
                 "ic/lat-geod-deg": 47.0, "ic/long-gc-deg": 8.0}.items():
        fdm[k] = v
    fdm["propulsion/set-running"] = -1  # every engine running (jets included)
    try:
        with _scratch(), redirect_stdout(io.StringIO()):
            fdm.run_ic()
            fdm["fcs/mixture-cmd-norm"] = 1.0
            fdm["fcs/throttle-cmd-norm"] = 0.7
            fdm["gear/gear-cmd-norm"] = 0.0
            fdm["simulation/do_simple_trim"] = 1
    except Exception as exc:  # JSBSim raises its TrimFailureException as a plain RuntimeError
        raise RuntimeError(f"{plane.model} does not trim at {plane.kts} kt, {plane.ft} ft: {exc}") from None
    return fdm


@dataclass(frozen=True, kw_only=True)
class ElevatorMap:
    """JSBSim's elevator channel at trim: surface [rad] against ``fcs/elevator-cmd-norm``.

    Measured by running the FCS alone (integration suspended) over a grid of commands; every
    shipped aircraft of the fleet maps it through a summer and an aerosurface_scale (piecewise
    linear, a kink where the summed command is 0, no dynamics), which ``fly`` checks.
    """

    cmd: npt.NDArray[np.float64]
    pos: npt.NDArray[np.float64]
    slope: float  # d(surface)/d(cmd) at the trim command [rad per unit]
    throw_deg: float  # the larger of the surface's travels either side of 0

    def command(self, de_rad: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        keep = np.concatenate([[True], np.diff(self.pos) > 1e-12])
        return np.interp(de_rad, self.pos[keep], self.cmd[keep])


def elevator_map(fdm: Any) -> ElevatorMap:
    c0 = fdm["fcs/elevator-cmd-norm"]

    def pos_at(c: float) -> float:
        fdm["fcs/elevator-cmd-norm"] = c
        fdm.run()
        return float(fdm["fcs/elevator-pos-rad"])

    fdm.suspend_integration()
    try:
        grid = np.linspace(-2.0, 2.0, 401)
        pos = np.array([pos_at(c) for c in grid])
        # the kinks (the summed command's 0, the travel's ends) fall inside grid cells: put a point on
        # each, where the lines of the cells either side meet, so that interpolation is exact
        sl = np.diff(pos) / np.diff(grid)
        extra = []
        for i in range(1, sl.size - 1):
            if abs(sl[i] - sl[i - 1]) > 1e-9 and abs(sl[i] - sl[i + 1]) > 1e-9 and abs(sl[i - 1] - sl[i + 1]) > 1e-9:
                c = (pos[i + 1] - pos[i] - sl[i + 1] * grid[i + 1] + sl[i - 1] * grid[i]) / (sl[i - 1] - sl[i + 1])
                if grid[i] < c < grid[i + 1]:
                    extra.append(c)
        if extra:
            grid = np.concatenate([grid, extra])
            pos = np.concatenate([pos, [pos_at(c) for c in extra]])
            order = np.argsort(grid)
            grid, pos = grid[order], pos[order]
        h = 1e-4
        p0, up, down = pos_at(c0), pos_at(c0 + h), pos_at(c0 - h)
        pos_at(c0)
    finally:
        fdm.resume_integration()
    # The trim, and these steps, leave a turboprop's engine (the DHC6's) at a spool state of its own:
    # on the next step its N1 falls from the trim's 94.5 % to 60 % and the thrust halves, and the
    # aircraft flew a 1.4 m/s, 1.2 deg phugoid through every quiet trim (0.4 deg/s of q), which the
    # fits met as a misfit below the short period. Settling the engines at the trim's controls keeps
    # the trim (thrust within 0.1 % over 3 s; a no-op for the piston and jet engines).
    fdm.get_propulsion().get_steady_state()
    s_up, s_down = (up - p0) / h, (p0 - down) / h
    if not math.isclose(s_up, s_down, rel_tol=1e-4) or s_up <= 0:
        raise RuntimeError(f"elevator channel not linear at trim (slopes {s_up:.5g}, {s_down:.5g} rad per unit)")
    return ElevatorMap(cmd=grid, pos=pos, slope=0.5 * (s_up + s_down),
                       throw_deg=math.degrees(max(abs(pos.min()), abs(pos.max()))))


@dataclass(frozen=True, kw_only=True)
class Trim(jf.Trim):
    """``jsbsim_flights.Trim`` (the trimmed condition and the geometry, SI) with the aircraft's name
    and its trimmed throttle."""

    model: str
    throttle: float


def trim_of(fdm: Any, model: str) -> Trim:
    return Trim(**asdict(jf.trim_of(fdm)), model=model, throttle=fdm["fcs/throttle-pos-norm"])


def constants(airspeed: float, rho: float, mass: float, Iy: float, S: float, cbar: float) -> tuple[float, float, float]:
    """k1 [1/s], k2 [1/s^2], c/2U [s] as model.response defines them."""
    return rho * airspeed * S / (2 * mass), rho * airspeed**2 * S * cbar / (2 * Iy), cbar / (2 * airspeed)


#: The dimensional derivatives of the 2-state model the fleet is checked on (and the rest).
DIMENSIONAL: Final = ("Z_alpha", "Z_q", "Z_de", "M_alpha", "M_q", "M_de")
CHECKED: Final = ("M_alpha", "M_q", "M_de", "Z_alpha")


@dataclass(frozen=True, kw_only=True)
class Truth:
    """JSBSim's linearisation at trim: the 2-state model's dimensional derivatives, its short period,
    and the quasi-steady equivalents of indicial's parameters (jsbsim_flights.Truth's reduction)."""

    Z_alpha: float  # a11 [1/s]
    Z_q: float  # a12 - 1 [-]
    Z_de: float  # b1 [1/s]
    M_alpha: float  # a21 [1/s^2]
    M_q: float  # a22 [1/s]
    M_de: float  # b2 [1/s^2]
    omega_sp: float  # [rad/s]
    zeta_sp: float
    alpha_per_de: float  # steady alpha per surface deflection of the 2-state model [-]
    CLa_w: float
    CLa_t: float
    deps_dalpha: float
    Cmq: float
    Cmde: float
    CLde: float
    CLq: float
    CLa_tot: float
    Cma: float
    de_slope: float  # surface [rad] per unit of JSBSim's DeCmd at trim
    throw_deg: float
    L_p: float  # roll damping p' / p of the linearisation [1/s] (the wings-level hold's design)
    L_da: float  # roll power p' / DaCmd [1/s^2 per unit of fcs/aileron-cmd-norm]
    #: How far the 2-state block is from the whole longitudinal linearisation (speed, attitude, engine
    #: speed with it): the largest |H_2 / H_long - 1| of alpha/de and q/de over ``TRUNCATION_BAND``
    #: [-]. Where it is not small the tangent's alpha/q block is not the aircraft the log records,
    #: and no 2-state fit can match both (``truncation``).
    truncation: float = float("nan")

    def dimensional(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in DIMENSIONAL}


def truth_at_trim(fdm: Any, tr: Trim) -> Truth:
    """From ``FGLinearization`` (which suspends the FDM's integration: never fly ``fdm`` afterwards)."""
    import jsbsim
    from indicial.model import planform

    emap = elevator_map(fdm)
    with _scratch():
        lin = jsbsim.FGLinearization(fdm)
    A, B = np.asarray(lin.system_matrix), np.asarray(lin.input_matrix)
    x, u = list(lin.x_names), list(lin.u_names)
    ia, iq, ide = x.index("Alpha"), x.index("Q"), u.index("DeCmd")
    ip, ida = x.index("P"), u.index("DaCmd")
    a11, a12, a21, a22 = A[ia, ia], A[ia, iq], A[iq, ia], A[iq, iq]
    b1, b2 = B[ia, ide] / emap.slope, B[iq, ide] / emap.slope  # per radian of surface
    k1, k2, c2U = constants(tr.airspeed, tr.rho, tr.mass, tr.Iy, tr.S, tr.cbar)
    CLa_tot, CLq, CLde = -a11 / k1, (1 - a12) / (k1 * c2U), -b1 / k1
    Cma, Cmq, Cmde = a21 / k2, a22 / (k2 * c2U), b2 / k2
    lt_c, sigma = tr.l_t / tr.cbar, tr.S_t / tr.S
    CLa_w = CLa_tot + Cma / lt_c
    deps = planform.downwash_gradient(CLa_w, tr.b**2 / tr.S)
    CLa_t = -Cma / (lt_c * sigma * (1 - deps))
    det, trace = a11 * a22 - a12 * a21, a11 + a22
    if det <= 0:
        raise RuntimeError(f"{tr.model}: the short-period block is statically unstable (det {det:.4g})")
    omega = math.sqrt(det)
    steady = np.linalg.solve(np.array([[a11, a12], [a21, a22]]), -np.array([b1, b2]))
    lon = [i for i, n in enumerate(x) if n in ("Vt", "Alpha", "Theta", "Q") or n.startswith("Rpm")]
    return Truth(truncation=truncation(A, B[:, ide], lon, [ia, iq], omega),
                 Z_alpha=a11, Z_q=a12 - 1.0, Z_de=b1, M_alpha=a21, M_q=a22, M_de=b2, omega_sp=omega,
                 zeta_sp=-trace / (2 * omega), alpha_per_de=float(steady[0]), CLa_w=CLa_w, CLa_t=CLa_t,
                 deps_dalpha=deps, Cmq=Cmq, Cmde=Cmde, CLde=CLde, CLq=CLq, CLa_tot=CLa_tot, Cma=Cma,
                 de_slope=emap.slope, throw_deg=emap.throw_deg, L_p=float(A[ip, ip]), L_da=float(B[ip, ida]))


#: Where ``truncation`` is measured, in multiples of omega_sp: the lines that carry a 2-state fit's
#: weight (its inputs' power and the short period's response); below half of it the phugoid's share
#: grows as (omega_ph / omega)^2 for every aircraft (6 % in q at 0.2 omega_sp on the c172p and 737).
TRUNCATION_BAND: Final = (0.5, 2.0)


def truncation(A: np.ndarray, b: np.ndarray, lon: Sequence[int], short: Sequence[int], omega_sp: float,
               band: tuple[float, float] = TRUNCATION_BAND, points: int = 31) -> float:
    """Largest |H_2 / H_long - 1| of alpha/de and q/de over ``band`` x omega_sp: the 2-state block
    (rows and columns ``short``: alpha, q) against the longitudinal system ``lon`` (which holds them)."""
    A2, b2 = A[np.ix_(short, short)], b[list(short)]
    Al, bl = A[np.ix_(lon, lon)], b[list(lon)]
    at = [list(lon).index(i) for i in short]
    worst = 0.0
    for w in omega_sp * np.geomspace(band[0], band[1], points):
        h2 = np.linalg.solve(1j * w * np.eye(len(short)) - A2, b2)
        hl = np.linalg.solve(1j * w * np.eye(len(lon)) - Al, bl)[at]
        worst = max(worst, float(np.max(np.abs(h2 / hl - 1.0))))
    return worst


#: Smallest chirp amplitude [deg of surface]: three times the smallest deflection detection counts
#: as an input (0.5 deg). A sweep that peaks just above it (the global5000's 0.53 deg for 0.7 deg of
#: alpha at resonance) crosses that threshold only near its peaks: in its slow first cycles it sits
#: below it for longer than detection's merge gap and rests at trim through each zero crossing, and
#: the one input is cut into pieces. A flight-test sweep stands clear of that (at 1.5 deg, the time
#: below the threshold and at rest in the slowest cycle is within the gap and rest rules, which
#: stretch with the aircraft's short period as its f0 does).
CHIRP_MIN_DEG: Final = 1.5


def maneuvers(truth: Truth) -> dict[str, Maneuver]:
    """3211, doublet and chirp sized to the aircraft's short period (the c172p's validated inputs
    scaled by omega_sp: 3211 unit 2.0/omega, doublet unit 3.4/omega, chirp 0.22-2.2 f_sp over 14.6
    periods, at most 100 s), amplitudes for about 1 deg of steady alpha (chirp 0.7 deg at resonance,
    but at least ``CHIRP_MIN_DEG`` of surface), kept inside 0.5 deg and a quarter of the elevator's throw."""
    w, f = truth.omega_sp, truth.omega_sp / (2 * math.pi)
    gain = abs(truth.alpha_per_de)
    lo, hi = math.radians(0.5), math.radians(0.25 * truth.throw_deg)

    def amp(alpha_deg: float, floor_rad: float = lo) -> float:
        return float(np.clip(max(math.radians(alpha_deg) / gain, floor_rad), lo, hi))

    resonance = max(1.0, 0.5 / max(truth.zeta_sp, 0.05))
    return {"3211": Maneuver(kind="3211", amplitude_rad=amp(1.0), unit_s=2.0 / w),
            "doublet": Maneuver(kind="doublet", amplitude_rad=amp(1.0), unit_s=3.4 / w),
            "chirp": Maneuver(kind="chirp", amplitude_rad=amp(0.7 / resonance, math.radians(CHIRP_MIN_DEG)),
                              f0_hz=0.22 * f, f1_hz=2.2 * f, duration_s=min(14.6 / f, 100.0))}


#: Lines 1/T a record should hold across its maneuver's input band (indicial asks for two per fitted
#: parameter: 10 for the four of the paper and the input delay; a margin over it).
RECORD_LINES: Final = 12
#: Longest record the quiet time after an input is sized for [s] (indicial keeps up to 60 s).
RECORD_CAP_S: Final = 55.0
#: What indicial keeps before the input (its [records] lead_s) when it cuts the record [s].
RECORD_LEAD_S: Final = 1.5
#: The floor of a band in cycles per record (indicial's [band] min_cycles): f >= 2 / T.
MIN_CYCLES: Final = 2.0


def input_band(man: Maneuver, floor: float = 0.05) -> tuple[float, float]:
    """Where the input's energy spectrum is at least ``floor`` of its peak [Hz]: the contiguous stretch
    around the peak (a doublet of unit u: 0.05-0.78 / u; a 3211: 0-0.49 / u; a chirp: about its sweep)."""
    dt = min(0.01, man.length_s / 2000)
    t = np.arange(0.0, man.length_s, dt)
    de = man.de(t)
    top = 4.0 * (man.f1_hz if man.kind == "chirp" else 1.0 / man.unit_s)
    f = np.linspace(top / 2000, top, 2000)
    power = np.abs(np.exp(-2j * np.pi * np.outer(f, t)) @ de) ** 2
    k = int(np.argmax(power))
    ok = power >= floor * power[k]
    lo = hi = k
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < f.size - 1 and ok[hi + 1]:
        hi += 1
    return (0.0 if lo == 0 else float(f[lo])), float(f[hi])


def record_needed_s(man: Maneuver, lines: int | None = None) -> float:
    """The record length [s] whose lines 1/T across the input band (above the 2/T floor) number
    ``lines``: T (hi - max(lo, 2/T)) >= lines, i.e. T >= max(lines / (hi - lo), (lines + 2) / hi)."""
    lo, hi = input_band(man)
    lines = RECORD_LINES if lines is None else lines
    return max(lines / (hi - lo), (lines + MIN_CYCLES) / hi)


def quiet_s(truth: Truth, man: Maneuver | None = None) -> tuple[float, float]:
    """Trim before and after a maneuver [s]. Before: the c172p's 6 s, longer where the short period
    takes longer to settle (4 time constants 1/(zeta omega)). After: the c172p's 9 s or 6 time
    constants, and long enough that a record of the input and the quiet after it holds
    ``RECORD_LINES`` lines across the input's band (``record_needed_s``), up to a record of
    ``RECORD_CAP_S``: the quiet time a flight-test engineer leaves after an input on a slow aircraft."""
    tc = 1.0 / max(truth.zeta_sp * truth.omega_sp, 1e-3)
    lead, settle = max(6.0, 4.0 * tc), max(9.0, 6.0 * tc)
    if man is None:
        return lead, settle
    want = min(record_needed_s(man), RECORD_CAP_S) - RECORD_LEAD_S - man.length_s
    return lead, max(settle, want)


# --- the flight ----------------------------------------------------------------------------------

#: The wings-level hold: an autopilot's roll loop, aileron on bank, its integral and roll rate,
#: placing the roll-attitude mode p' = L_p p + L_da da, phi' = p at a natural frequency [rad/s] and
#: damping, and the integrator's pole at a fraction of that frequency (it trims out a steady rolling
#: moment, e.g. the DHC6's: about 1 deg/s of roll off do_simple_trim's trim).
ROLL_OMEGA: Final = 1.0
ROLL_ZETA: Final = 0.8
ROLL_INTEGRAL: Final = 0.3
#: Bank the hold must keep within, about its trim, or the flight is refused [deg].
MAX_BANK_DEG: Final = 5.0


def roll_gains(truth: Truth) -> tuple[float, float, float]:
    """Aileron command per radian of bank, per radian-second of its integral and per rad/s of roll rate:
    da = -k_phi dphi - k_i int(dphi) - k_p p makes the characteristic polynomial
    s^3 + (k_p L_da - L_p) s^2 + k_phi L_da s + k_i L_da = (s^2 + 2 zeta w s + w^2)(s + a w), a =
    ``ROLL_INTEGRAL`` (k_p >= 0: an aircraft whose own roll damping exceeds the design keeps it)."""
    if not truth.L_da > 0:
        raise RuntimeError(f"aileron roll power {truth.L_da:.3g} 1/s^2 per unit: no roll hold")
    w, z, a = ROLL_OMEGA, ROLL_ZETA, ROLL_INTEGRAL * ROLL_OMEGA
    k_phi = (w**2 + 2 * z * w * a) / truth.L_da
    k_i = a * w**2 / truth.L_da
    k_p = max(0.0, (2 * z * w + a + truth.L_p) / truth.L_da)
    return k_phi, k_i, k_p


_LOGGED: Final = {
    "alpha": "aero/alpha-rad", "q": "velocities/q-rad_sec", "p": "velocities/p-rad_sec",
    "r": "velocities/r-rad_sec", "theta": "attitude/theta-rad", "phi": "attitude/phi-rad",
    "psi": "attitude/psi-rad", "beta": "aero/beta-rad", "vt": "velocities/vt-fps",
    "vn": "velocities/v-north-fps", "ve": "velocities/v-east-fps", "vd": "velocities/v-down-fps",
    "h": "position/h-sl-ft", "lat": "position/lat-geod-deg", "lon": "position/long-gc-deg",
    "p_amb": "atmosphere/P-psf", "T": "atmosphere/T-R", "rho": "atmosphere/rho-slugs_ft3",
    "thr": "fcs/throttle-pos-norm", "nz": "accelerations/Nz",
}
_SCALE: Final = {"vt": FT, "vn": FT, "ve": FT, "vd": FT, "h": FT, "p_amb": 47.880259, "T": 5.0 / 9.0,
                 "rho": SLUG_FT3}


@dataclass(frozen=True, kw_only=True)
class Record:
    """The flight at the log rate (SI, radians); ``de_cmd`` is the servo output the autopilot logs."""

    t: npt.NDArray[np.float64]  # boot time [s]
    columns: dict[str, npt.NDArray[np.float64]]
    lead_s: float
    surface_error_rad: float  # largest |JSBSim's surface - the lagged servo output| over the flight
    bank_deg: float  # largest |bank - trim bank| over the flight [deg]


def gust(n: int, airspeed: float, seed: int, rms_deg: float) -> npt.NDArray[np.float64]:
    """A light vertical gust [m/s] at SIM_HZ: white noise through a first-order filter of time
    constant L/U (L = 300 m), scaled to an rms angle of attack of ``rms_deg``."""
    if rms_deg <= 0:
        return np.zeros(n)
    rng = np.random.default_rng(seed)
    a = math.exp(-airspeed / 300.0 / SIM_HZ)
    e = rng.normal(0.0, 1.0, n)
    w = np.empty(n)
    acc = 0.0
    for i in range(n):
        acc = a * acc + e[i]
        w[i] = acc
    w *= math.tan(math.radians(rms_deg)) * airspeed / max(float(np.std(w)), 1e-12)
    return w


def servo_and_surface(plane: Plane, de_trim: float, man: Maneuver, lead: float, n: int,
                      throw_deg: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The servo output at the autopilot's loop ticks (held between them) and the surface at each of
    the ``n`` simulation steps, which follows the output ``plane.lag_s`` later [rad].

    The output is an integer PWM, as an autopilot's timer drives a servo: the surface moves by the
    deflection of whole microseconds from the trim's pulse (whose own rounding is the linkage's set-up,
    a constant the trim absorbs), so the logged PWM is the input the airframe got, not a rounding of it."""
    n_ticks = n * plane.loop_hz // SIM_HZ + 2
    tick_t = np.arange(n_ticks) / plane.loop_hz
    out = de_trim + man.de(tick_t - lead)
    trim_pwm = pwm_of(plane, throw_deg, np.array([de_trim]))
    held = de_trim + deflection_of(plane, throw_deg, pwm_of(plane, throw_deg, out) - trim_pwm[0], trim_pwm[0])
    lag_steps = round(plane.lag_s * SIM_HZ)
    t_mid = (np.arange(n) + 0.5 - lag_steps) / SIM_HZ
    surface = np.where(t_mid < 0, de_trim, held[np.clip(np.floor(t_mid * plane.loop_hz).astype(int), 0, None)])
    return out, surface


def linear_twin(plane: Plane, truth: Truth, man: Maneuver, rec: Record) -> Record:
    """``rec`` with alpha, q, pitch and the load factor replaced by the 2-state truth model's response to the same
    surface history (JSBSim's linearisation at trim, exactly discretised at SIM_HZ): a flight with
    no nonlinearity, no speed change and nothing the model lacks, logged the same way."""
    from scipy.linalg import expm

    every = SIM_HZ // plane.log_hz
    n = rec.t.size * every
    de0 = float(rec.columns["de_cmd"][0])
    _, surface = servo_and_surface(plane, de0, man, rec.lead_s, n, truth.throw_deg)
    A = np.array([[truth.Z_alpha, 1.0 + truth.Z_q], [truth.M_alpha, truth.M_q]])
    B = np.array([truth.Z_de, truth.M_de])
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2] = A / SIM_HZ, B / SIM_HZ
    E = expm(M)
    Ad, Bd = E[:2, :2], E[:2, 2]
    x = np.zeros(2)
    states = np.empty((rec.t.size, 2))
    alpha_dot = np.empty(rec.t.size)
    for i in range(n):
        x = Ad @ x + Bd * (surface[i] - de0)
        if (i + 1) % every == 0:
            states[(i + 1) // every - 1] = x
            alpha_dot[(i + 1) // every - 1] = A[0] @ x + B[0] * (surface[min(i + 1, n - 1)] - de0)
    c = dict(rec.columns)
    c["alpha"] = c["alpha"][0] + states[:, 0]
    c["q"] = states[:, 1]
    c["theta"] = c["theta"][0] + np.cumsum(states[:, 1]) / plane.log_hz
    # the accelerometer's load factor from the same model: a_z = U (alpha' - q) [body z, down], Nz = -a_z / g
    c["nz"] = c["nz"][0] - float(c["vt"][0]) * (alpha_dot - states[:, 1]) / G0
    # its speed is the trim's throughout: JSBSim's drifting airspeed in its log would tell indicial
    # (``pipeline.speed_time``) of a change the twin's constant coefficients never had
    c["vt"] = np.full_like(c["vt"], c["vt"][0])
    return Record(t=rec.t, columns=c, lead_s=rec.lead_s, surface_error_rad=rec.surface_error_rad,
                  bank_deg=rec.bank_deg)


def fly(plane: Plane, truth: Truth, man: Maneuver, *, gust_deg: float = 0.0, seed: int = 0,
        roll_hold: bool = True) -> Record:
    """Trim, quiet trim, the maneuver, quiet trim; the log rate's samples of the states and the servo output.

    ``roll_hold``: the autopilot holds the wings at their trim bank through the aileron at its loop
    rate (``roll_gains``; it acts on bank and roll rate only, both zero at the trim the truth is
    linearised at); a flight whose bank leaves the trim's by ``MAX_BANK_DEG`` is refused."""
    fdm = trimmed(plane)
    emap = elevator_map(fdm)
    tr = trim_of(fdm, plane.model)
    lead, tail = quiet_s(truth, man)
    total = lead + man.length_s + tail
    every = SIM_HZ // plane.log_hz
    n = int(round(total * plane.log_hz)) * every
    if SIM_HZ % plane.log_hz or plane.loop_hz % plane.log_hz:
        raise ValueError("the log rate must divide the simulation and loop rates")
    out, surface = servo_and_surface(plane, tr.de, man, lead, n, emap.throw_deg)
    cmd = emap.command(surface)
    w = gust(n, tr.airspeed, seed, gust_deg) / FT
    k_phi, k_i, k_p = roll_gains(truth) if roll_hold else (0.0, 0.0, 0.0)
    phi0, da0 = fdm["attitude/phi-rad"], fdm["fcs/aileron-cmd-norm"]
    per_tick = SIM_HZ // plane.loop_hz
    da, integral = da0, 0.0
    da_log: list[float] = []
    rows: list[list[float]] = []
    worst = 0.0
    for i in range(n):
        if roll_hold and i % per_tick == 0:  # the roll loop's tick: aileron from the bank and roll rate now
            dphi = fdm["attitude/phi-rad"] - phi0
            integral += dphi / plane.loop_hz
            da = min(1.0, max(-1.0, da0 - k_phi * dphi - k_i * integral - k_p * fdm["velocities/p-rad_sec"]))
            fdm["fcs/aileron-cmd-norm"] = da
        fdm["fcs/elevator-cmd-norm"] = cmd[i]
        if gust_deg > 0:
            fdm["atmosphere/wind-down-fps"] = w[i]
        fdm.run()
        if (i + 1) % every == 0:
            worst = max(worst, abs(fdm["fcs/elevator-pos-rad"] - surface[i]))
            rows.append([fdm[p] * _SCALE.get(k, 1.0) for k, p in _LOGGED.items()])
            da_log.append(da)
    arr = np.asarray(rows)
    columns = {k: arr[:, j] for j, k in enumerate(_LOGGED)}
    columns["da_cmd"] = np.asarray(da_log)
    bank = float(np.degrees(np.max(np.abs(columns["phi"] - phi0))))
    if roll_hold and bank > MAX_BANK_DEG:
        raise RuntimeError(f"{plane.model} {man.kind}: the wings-level hold let the bank reach {bank:.1f} deg "
                           f"off trim (limit {MAX_BANK_DEG:g} deg)")
    k = np.arange(1, n // every + 1)  # sample k is at k / log_hz: the output of the tick issued then
    columns["de_cmd"] = out[k * plane.loop_hz // plane.log_hz]
    if worst > 1e-6:
        raise RuntimeError(f"{plane.model}: JSBSim's surface departs from the commanded one by {worst:.3g} rad "
                           "(the elevator channel has dynamics or feedback)")
    return Record(t=k / plane.log_hz + 1.0, columns=columns, lead_s=lead, surface_error_rad=worst, bank_deg=bank)


# --- logging -------------------------------------------------------------------------------------


def servo_params(plane: Plane) -> dict[str, float]:
    """ArduPlane's SERVOn_* parameters: the elevator (function 19) on ``plane.servo.channel``."""
    s = plane.servo
    functions = {1: 4, 2: 70, 3: 21, 4: 0, 5: 0, 6: 0}
    functions[s.channel] = 19
    out: dict[str, float] = {}
    for ch, fn in functions.items():
        el = ch == s.channel
        out |= {f"SERVO{ch}_FUNCTION": fn, f"SERVO{ch}_MIN": s.pwm_min if el else 1100,
                f"SERVO{ch}_MAX": s.pwm_max if el else 1900, f"SERVO{ch}_TRIM": s.pwm_trim if el else 1500,
                f"SERVO{ch}_REVERSED": int(s.reversed) if el else 0}
    return out | {"SYSID_THISMAV": 1, "AHRS_EKF_TYPE": 3, "ARSPD_USE": 1}


def aileron_pwm(da_cmd: float) -> int:
    """SERVO1's PWM for JSBSim's aileron command (-1..1 over 1100-1900)."""
    return int(round(1500 + 400 * min(1.0, max(-1.0, float(da_cmd)))))


def _pwm_exact(plane: Plane, throw_deg: float, de_rad: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    s = plane.servo
    c = np.clip(np.degrees(de_rad) / throw_deg, -1.0, 1.0) * (-1.0 if s.reversed else 1.0)
    return np.where(c >= 0, s.pwm_trim + c * (s.pwm_max - s.pwm_trim), s.pwm_trim + c * (s.pwm_trim - s.pwm_min))


def pwm_of(plane: Plane, throw_deg: float, de_rad: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """Integer PWM of the elevator output: a deflection of ``throw_deg`` is a full stroke."""
    return np.rint(_pwm_exact(plane, throw_deg, de_rad)).astype(np.int64)


def deflection_of(plane: Plane, throw_deg: float, dpwm: npt.NDArray[np.int64], pwm0: int) -> npt.NDArray[np.float64]:
    """The deflection change [rad] of a PWM change ``dpwm`` from ``pwm0`` (``pwm_of``'s inverse, with its
    different slopes either side of SERVOn_TRIM)."""
    s = plane.servo

    def deg(pwm: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        c = np.where(pwm >= s.pwm_trim, (pwm - s.pwm_trim) / (s.pwm_max - s.pwm_trim),
                     (pwm - s.pwm_trim) / (s.pwm_trim - s.pwm_min))
        return c * throw_deg * (-1.0 if s.reversed else 1.0)

    p0 = np.float64(pwm0)
    return np.radians(deg(p0 + np.asarray(dpwm, dtype=np.float64)) - deg(p0))


@dataclass(frozen=True, kw_only=True)
class Sensed:
    """What the sensors report (noise added), at the log's samples."""

    alpha_deg: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    pitch: npt.NDArray[np.float64]
    pwm: npt.NDArray[np.int64]
    eas: npt.NDArray[np.float64]
    zacc: npt.NDArray[np.float64]  # the accelerometer's body z specific force at the c.g. [m/s^2]


#: The accelerometer's noise per sample of the noisy variant [m/s^2] (an autopilot's MEMS IMU at the log rate).
IMU_NOISE_MPS2: Final = 0.1


def sense(plane: Plane, truth: Truth, rec: Record, seed: int, noise: float) -> Sensed:
    """Sensor noise scaled by ``noise`` (1: alpha 0.05 deg, pitch 0.03 deg, body rate 0.1 deg/s,
    airspeed 0.2 m/s, the accelerometer ``IMU_NOISE_MPS2``, drawn last), seeded."""
    rng = np.random.default_rng(seed)
    c, n = rec.columns, rec.t.size
    return Sensed(alpha_deg=np.degrees(c["alpha"]) + noise * rng.normal(0, 0.05, n),
                  q=c["q"] + noise * rng.normal(0, math.radians(0.1), n),
                  pitch=c["theta"] + noise * rng.normal(0, math.radians(0.03), n),
                  pwm=pwm_of(plane, truth.throw_deg, c["de_cmd"]),
                  eas=c["vt"] * np.sqrt(c["rho"] / RHO_SL) + noise * rng.normal(0, 0.2, n),
                  zacc=-G0 * c["nz"] + noise * rng.normal(0, IMU_NOISE_MPS2, n))


def write_tlog(path: Path, plane: Plane, rec: Record, s: Sensed) -> None:
    """ArduPlane telemetry by pymavlink's MAVLink 2 encoder: ATTITUDE, AOA_SSA, SERVO_OUTPUT_RAW, RAW_IMU (zacc
    in mG, the other fields 0) at the log rate, VFR_HUD, SCALED_PRESSURE, GLOBAL_POSITION_INT,
    LOCAL_POSITION_NED at 10 Hz, WIND at 2 Hz."""
    c, n = rec.columns, rec.t.size
    zacc = zacc_mg(s.zacc)
    north, east = north_east(c)
    slow = plane.log_hz // SLOW_HZ if plane.log_hz >= SLOW_HZ else 1
    with path.open("wb") as f:
        w = _Writer(f)
        m = w.mav
        hb = put_preamble(w, rec.t[0], servo_params(plane))
        for i in range(n):
            ts, ms, us = rec.t[i], int(round(rec.t[i] * 1000)), int(round(rec.t[i] * 1e6))
            w.put(ts, m.MAVLink_attitude_message(ms, c["phi"][i], s.pitch[i], c["psi"][i], c["p"][i], s.q[i],
                                                 c["r"][i]))
            w.put(ts + 0.0002, m.MAVLink_aoa_ssa_message(us, s.alpha_deg[i], math.degrees(c["beta"][i])))
            servos = [1500] * 8
            servos[0] = aileron_pwm(c["da_cmd"][i])  # SERVO1 is the aileron (function 4)
            servos[1] = int(1100 + 800 * c["thr"][i])  # SERVO2 is the throttle (function 70)
            servos[plane.servo.channel - 1] = int(s.pwm[i])
            w.put(ts + 0.0004, m.MAVLink_servo_output_raw_message(us & 0xFFFFFFFF, 0, *servos))
            w.put(ts + 0.0006, m.MAVLink_raw_imu_message(us, 0, 0, int(zacc[i]), 0, 0, 0, 0, 0, 0))
            if i % slow == 0:
                put_slow(w, ts, ms, i, c, s.eas[i], north, east)
            if i % max(plane.log_hz // 2, 1) == 0:
                w.put(ts + 0.0018, m.MAVLink_wind_message(0.0, 0.0, 0.0))  # the gust is zero-mean, vertical
            if i % plane.log_hz == 0:
                w.put(ts + 0.002, hb)


# --- DataFlash -----------------------------------------------------------------------------------

#: The messages this writer declares: type id, name, format characters, columns. ATT in centidegrees
#: ('c', as ArduPilot logged it for years), temperatures in centidegrees C.
DF_MESSAGES: Final = {
    "PARM": (64, "QNf", "TimeUS,Name,Value"),
    "MSG": (91, "QZ", "TimeUS,Message"),
    "IMU": (200, "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ"),
    "ATT": (201, "QccccCCCC", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw"),
    "AOA": (202, "Qff", "TimeUS,AOA,SSA"),
    "RCOU": (203, "Q" + "H" * 14, "TimeUS," + ",".join(f"C{i}" for i in range(1, 15))),
    "ARSP": (204, "QBffcff", "TimeUS,I,Airspeed,DiffPress,Temp,RawPress,Offset"),
    "BARO": (205, "QBffcf", "TimeUS,I,Alt,Press,Temp,CRt"),
    "MODE": (206, "QMBB", "TimeUS,Mode,ModeNum,Rsn"),
}
_STRUCT: Final = {"Q": "Q", "B": "B", "M": "B", "f": "f", "c": "h", "C": "H", "H": "H", "N": "16s", "Z": "64s",
                  "n": "4s"}


class DataFlashWriter:
    """Records ``A3 95 <type> <payload>``: the FMT-of-FMT, one FMT per message, then data records."""

    def __init__(self, f: io.BufferedWriter) -> None:
        self.f = f
        self.structs = {name: struct.Struct("<" + "".join(_STRUCT[ch] for ch in fmt))
                        for name, (_, fmt, _) in DF_MESSAGES.items()}
        fmt_fmt = struct.Struct("<BB4s16s64s")
        self._raw(128, fmt_fmt.pack(128, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns"))
        for name, (mtype, fmt, cols) in DF_MESSAGES.items():
            size = 3 + self.structs[name].size
            self._raw(128, fmt_fmt.pack(mtype, size, name.encode(), fmt.encode(), cols.encode()))

    def _raw(self, mtype: int, payload: bytes) -> None:
        self.f.write(b"\xa3\x95" + bytes([mtype]) + payload)

    def put(self, name: str, *values: Any) -> None:
        self._raw(DF_MESSAGES[name][0], self.structs[name].pack(*values))


def write_bin(path: Path, plane: Plane, rec: Record, s: Sensed) -> None:
    """An ArduPlane DataFlash log: PARM, MSG, MODE, then IMU, ATT, AOA, RCOU at the log rate and
    ARSP, BARO at 10 Hz (TimeUS boot time)."""
    c, n = rec.columns, rec.t.size
    slow = plane.log_hz // SLOW_HZ if plane.log_hz >= SLOW_HZ else 1
    h0 = c["h"][0]

    def cdeg(rad: float) -> int:
        return int(round(math.degrees(rad) * 100))

    with path.open("wb") as f:
        w = DataFlashWriter(f)
        t0 = int(round((rec.t[0] - 0.5) * 1e6))
        w.put("MSG", t0, b"ArduPlane V4.5.7 (jsbsim_fleet)")
        w.put("MSG", t0, f"JSBSim {plane.model}".encode())
        for i, (name, value) in enumerate(servo_params(plane).items()):
            w.put("PARM", t0 + i, name.encode(), float(value))
        w.put("MODE", t0 + 100, 0, 0, 0)  # MANUAL
        for i in range(n):
            us = int(round(rec.t[i] * 1e6))
            w.put("IMU", us, 0, c["p"][i], s.q[i], c["r"][i], 0.0, 0.0, s.zacc[i])
            yaw = math.degrees(c["psi"][i]) % 360.0
            w.put("ATT", us + 100, cdeg(c["phi"][i]), cdeg(c["phi"][i]), cdeg(s.pitch[i]), cdeg(s.pitch[i]),
                  int(round(yaw * 100)) % 36000, int(round(yaw * 100)) % 36000, 0, 0)
            w.put("AOA", us + 200, float(s.alpha_deg[i]), float(math.degrees(c["beta"][i])))
            rcou = [0] * 14
            for ch in range(1, 7):
                rcou[ch - 1] = 1500
            rcou[0] = aileron_pwm(c["da_cmd"][i])
            rcou[1] = int(1100 + 800 * c["thr"][i])
            rcou[plane.servo.channel - 1] = int(s.pwm[i])
            w.put("RCOU", us + 300, *rcou)
            if i % slow == 0:
                t_c = int(round((c["T"][i] - 273.15) * 100))
                w.put("ARSP", us + 400, 0, float(s.eas[i]), 0.5 * RHO_SL * float(s.eas[i]) ** 2, t_c, 0.0, 0.0)
                w.put("BARO", us + 500, 0, float(c["h"][i] - h0), float(c["p_amb"][i]), t_c, float(-c["vd"][i]))


# --- the aircraft file ---------------------------------------------------------------------------


def aircraft_toml(path: Path, tr: Trim, truth: Truth) -> None:
    """indicial's aircraft file (``jsbsim_flights.aircraft_text``): JSBSim's geometry and mass at
    trim, the truth's lift slopes and quasi-steady coefficients (reference values; the fit frees
    CLa_t, Cmq, Cmde, CLde)."""
    from testbed.jsbsim_flights import aircraft_text

    path.write_text(aircraft_text(
        tr, truth, name=f"jsbsim-{tr.model}",
        description=f"JSBSim {tr.model} trimmed at {tr.airspeed:.2f} m/s, {tr.altitude:.0f} m (jsbsim_fleet.py)",
        notes=("wing taken rectangular with root chord = JSBSim's mean chord; tail A 4 assumed; l = l_t = JSBSim's lh",
               "CLa_w, CLa_t, Cmq, Cmde, CLde: quasi-steady equivalents of JSBSim's linearisation at trim"),
        throw_deg=truth.throw_deg), encoding="utf-8")


# --- one aircraft's logs -------------------------------------------------------------------------

#: Noisy variant: sensor noise x1 (``sense``) and a vertical gust of 0.1 deg rms in alpha.
NOISY: Final = {"noise": 1.0, "gust_deg": 0.1}


@dataclass(frozen=True, kw_only=True)
class Flights:
    """One aircraft's logs: (maneuver, variant, format) -> path; its TOML, truth and trim."""

    plane: Plane
    logs: dict[tuple[str, str, str], Path]
    aircraft: Path
    truth: Truth
    trim: Trim
    maneuvers: dict[str, Maneuver]
    lead_s: float


def make_flights(folder: Path, plane: Plane, kinds: Sequence[str] = KINDS,
                 variants: Sequence[str] = ("clean", "noisy"), formats: Sequence[str] = ("tlog", "bin"), *,
                 amplitude: float = 1.0, noise: float = 1.0) -> Flights:
    """Trim, take the truth, fly each maneuver per variant, write its logs, the TOML and truth.json.

    ``amplitude`` scales every maneuver's input and ``noise`` the noisy variant's sensor noise and gust
    (both 1: the fleet's own; both 0.5: the same signal-to-noise ratio over half the aircraft's range)."""
    folder.mkdir(parents=True, exist_ok=True)
    fdm = trimmed(plane)
    tr = trim_of(fdm, plane.model)
    truth = truth_at_trim(fdm, tr)
    mans = {k: replace(m, amplitude_rad=m.amplitude_rad * amplitude) for k, m in maneuvers(truth).items()}
    logs: dict[tuple[str, str, str], Path] = {}
    for k, kind in enumerate(kinds):
        for variant in variants:
            noisy = variant == "noisy"
            seed = 1000 * plane.seed + 10 * k + noisy
            rec = fly(plane, truth, mans[kind], gust_deg=noise * NOISY["gust_deg"] if noisy else 0.0, seed=seed)
            s = sense(plane, truth, rec, seed + 5, noise * NOISY["noise"] if noisy else 0.0)
            for fmt in formats:
                p = folder / f"{plane.model}_{kind}_{variant}.{fmt}"
                (write_tlog if fmt == "tlog" else write_bin)(p, plane, rec, s)
                logs[(kind, variant, fmt)] = p
    aircraft = folder / f"jsbsim_{plane.model}.toml"
    aircraft_toml(aircraft, tr, truth)
    lead = quiet_s(truth)[0]
    (folder / f"truth_{plane.model}.json").write_text(json.dumps(
        {"plane": asdict(plane), "truth": asdict(truth), "trim": asdict(tr), "lead_s": lead,
         "maneuvers": {k: asdict(m) for k, m in mans.items()}}, indent=1))
    return Flights(plane=plane, logs=logs, aircraft=aircraft, truth=truth, trim=tr, maneuvers=mans, lead_s=lead)


# --- indicial's answer, as dimensional derivatives -----------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """indicial identify on one log: accepted maneuvers' dimensional derivatives, or why not."""

    identified: bool
    reason: str  # why nothing was identified (or "")
    derivatives: dict[str, float]  # of the first identified maneuver
    source: str  # "json": identify's derived block (models.<model>.derived)
    n_maneuvers: int
    doc: Any


def identify_log(log: Path, aircraft_path: Path, options: Sequence[str] = ("--model", "steady")) -> Outcome:
    """``indicial identify LOG --aircraft FILE --json`` with no windows and no settings."""

    from testbed.jsbsim_flights import cli_json

    argv = ["identify", str(log), "--aircraft", str(aircraft_path), "--json", *options]
    try:
        rc, doc = cli_json(argv)
    except SystemExit as exc:
        return Outcome(identified=False, reason=f"exit {exc.code}", derivatives={}, source="", n_maneuvers=0, doc=None)
    mans = (doc or {}).get("maneuvers") or []
    ident = [m for m in mans if m.get("models")]
    if rc != 0 or not ident:
        return Outcome(identified=False, reason=rejection_reason(rc, doc, log, argv), derivatives={}, source="",
                       n_maneuvers=len(mans), doc=doc)
    m = ident[0]
    (res,) = m["models"].values()
    derived = res.get("derived") or {}
    missing = [k for k in CHECKED if (derived.get(k) or {}).get("value") is None]
    if missing:  # identify computes them (model.derived); a fit without them is a failure to report
        return Outcome(identified=False, reason=f"no derived {', '.join(missing)} in identify's JSON", derivatives={},
                       source="", n_maneuvers=len(mans), doc=doc)
    return Outcome(identified=True, reason="", derivatives={k: float(v["value"]) for k, v in derived.items()
                                                            if k in DIMENSIONAL},
                   source="json", n_maneuvers=len(mans), doc=doc)


def rejection_reason(rc: int, doc: Any, log: Path | None = None, argv: Sequence[str] = ()) -> str:
    """Why indicial identifies nothing: ``identify``'s failures; else the "rejected" lines of its
    text report (its JSON leaves rejected maneuvers out); else ``inspect``'s rejections."""
    from indicial.pipeline.cli import main as cli

    from testbed.jsbsim_flights import cli_json

    bits = [str(f.get("reason") or f.get("error") or f) if isinstance(f, dict) else str(f)
            for f in (doc or {}).get("failed") or []]
    if not bits and argv:
        out = io.StringIO()
        with redirect_stdout(out):
            cli([a for a in argv if a != "--json"])
        bits = [line.strip() for line in out.getvalue().splitlines() if line.strip().startswith("rejected")]
    if not bits and log is not None:
        _, ins = cli_json(["inspect", "--json", str(log)])
        found = (ins or {}).get("maneuvers") or []
        bits = [f"inspect: {m.get('input')} {m.get('input_start_s', float('nan')):.1f}-"
                f"{m.get('input_end_s', float('nan')):.1f} s rejected: {m.get('reason')}"
                for m in found if not m.get("accepted")]
        if not found:
            bits = ["inspect finds no maneuver"]
    return "; ".join(dict.fromkeys(bits)) or f"exit {rc}"


#: The any-aircraft issue's tolerance on the checked derivatives, per variant [-].
TOLERANCE: Final = {"clean": 0.05, "noisy": 0.10}
#: The ensemble's verdicts the fleet reports (summary.json's ``verdicts``), for the steady model.
PROBLEMS: Final = (("1_scatter_under_similar_conditions", "problem 1: scatter beyond the error bars"),
                   ("2_variances_too_optimistic", "problem 2: corrected variances too optimistic"))
#: How a default fit out of tolerance is marked, in the order tried (``mark``).
MARKS: Final = ("flagged", "said", "ensemble", "covered", "unmarked")
#: A maneuver's warnings that condition its numbers (``pipeline.identify``'s notes), by their words.
CONDITIONS: Final = (identify_notes.PHUGOID_NEAR, identify_notes.LIFT_HELD)


def _fit(o: Outcome) -> tuple[dict[str, Any], dict[str, Any]]:
    """The first identified maneuver of identify's JSON and its (one) model's result."""
    m = next(m for m in o.doc["maneuvers"] if m.get("models"))
    (res,) = m["models"].values()
    return m, res


def sound(o: Outcome) -> bool:
    """Whether the fit is neither flagged nor model-inadequate: the fits whose error bars promise anything."""
    return not _fit(o)[1].get("flags")


def within(o: Outcome, truth: dict[str, float], variant: str) -> bool:
    """Whether every checked derivative is within the issue's tolerance (``TOLERANCE``)."""
    tol = TOLERANCE[variant]
    return o.identified and all(abs(o.derivatives[k] / truth[k] - 1) <= tol for k in CHECKED)


def ensemble_verdicts(fl: Flights, variant: str, out: Path) -> dict[str, dict[str, Any]]:
    """``indicial ensemble`` on the aircraft's tlogs of one variant (its maneuvers at one trim), the steady
    model alone (the fits the fleet checks): summary.json's verdicts of ``PROBLEMS`` for it ({} each where
    the ensemble failed)."""
    from testbed.jsbsim_flights import cli_json

    logs = [str(p) for (_, v, fmt), p in sorted(fl.logs.items()) if v == variant and fmt == "tlog"]
    out.parent.mkdir(parents=True, exist_ok=True)
    cfg = out.parent / f"steady_{variant}.toml"
    cfg.write_text('[estimator]\nmodels = ["steady"]\n', encoding="utf-8")
    _, doc = cli_json(["ensemble", *logs, "--aircraft", str(fl.aircraft), "--out", str(out), "--settings", str(cfg),
                       "--json"])
    verdicts = (doc or {}).get("verdicts") or {}
    return {key: (verdicts.get(key) or {}).get("steady") or {} for key, _ in PROBLEMS}


def mark(o: Outcome, truth: dict[str, float], variant: str, inconsistent: bool) -> str:
    """Why a default fit out of the issue's tolerance is not silently wrong (``MARKS``), or "unmarked":
    flagged or model-inadequate; a warning that conditions its numbers; ``inconsistent``, its maneuvers'
    ensemble finding problem 1; its corrected error bars (2 std) holding the truth of every derivative out
    of tolerance."""
    if not sound(o):
        return "flagged"
    m, res = _fit(o)
    if any(c in w for w in m.get("warnings") or () for c in CONDITIONS):
        return "said"
    if inconsistent:
        return "ensemble"
    off = [k for k in CHECKED if abs(o.derivatives[k] / truth[k] - 1) > TOLERANCE[variant]]
    d = res["derived"]
    if all(d[k]["std_corrected"] is not None and abs(d[k]["value"] - truth[k]) <= 2 * d[k]["std_corrected"]
           for k in off):
        return "covered"
    return "unmarked"


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("aircraft", nargs="*", help=f"JSBSim models (default: the fleet, {', '.join(BY_NAME)})")
    ap.add_argument("--out", type=Path, required=True, help="folder for the logs, TOMLs and truth files")
    args = ap.parse_args(argv)
    for name in args.aircraft or list(BY_NAME):
        fl = make_flights(args.out / name, BY_NAME[name])
        t = fl.truth
        print(f"{name}: {fl.trim.mass / 1000:.2f} t, {fl.trim.airspeed:.1f} m/s, {fl.trim.altitude:.0f} m, "
              f"omega_sp {t.omega_sp:.2f} rad/s, zeta {t.zeta_sp:.2f}; {len(fl.logs)} logs in {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
