"""Elevator maneuvers flown by JSBSim's Cessna 172P, logged as ArduPlane tlogs by pymavlink.

An independent check of the whole pipeline: the flight dynamics are JSBSim's (a full
non-linear 6-DOF model with its own aerodynamic tables, engine and propeller), the log is
written by pymavlink's own MAVLink 2 encoder (nothing of ``indicial.synth``), and the truth
comes from JSBSim itself: its linearisation at trim (``jsbsim.FGLinearization``), checked
against the coefficients of its aircraft file (docs/JSBSIM_VALIDATION.md says how the
quasi-steady equivalents of the model's parameters follow from it).

    python -m testbed.jsbsim_flights --table     # the validation table (~30 s)
"""

from __future__ import annotations

import argparse
import io
import json
import math
import struct
import sys
import tempfile
from collections.abc import Mapping, Sequence
from contextlib import redirect_stdout
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

FT: Final = 0.3048  # [m]
SLUG: Final = 14.593903  # [kg]
SLUG_FT3: Final = SLUG / FT**3  # [kg/m^3]
RHO_SL: Final = 1.225  # [kg/m^3] ArduPilot's EAS2TAS reference
AIRCRAFT: Final = "c172p"
#: JSBSim's aerosurface_scale for the c172p elevator: command +1 -> +23 deg, -1 -> -28 deg.
DE_UP_DEG, DE_DOWN_DEG = 23.0, 28.0
DE_GAIN: Final = 0.01745  # the aerosurface_scale's gain [rad/deg] (not quite pi/180)
#: PWM throw: a deflection of THROW_DEG is a full servo stroke (SERVO2_MAX or _MIN).
THROW_DEG: Final = 28.0
#: JSBSim's integration rate. Its integrators (Euler for the body rates, Adams-Bashforth 2 for
#: the velocities) let the surface act about half a step early. Cmq and Cmde hardly notice
#: (within 2 % at 400 Hz); CLq, a 4 % share of alpha-dot, does: fitted to noise-free logs
#: with the steady model + CLq, pooled CLq is -42, -20, -8.5, -3.0 % off the truth at 400,
#: 800, 1600, 3200 Hz, the error halving with the step (bench/jsbsim_table.py ablations).
SIM_HZ: Final = 3200
#: The trimmed flight condition (true airspeed, altitude). At 100 kt (trim alpha 0.9 deg) Cmq and
#: Cmde are as good, but the doublet's CLq comes out -60 % (noise-free; the 3211 and the chirp
#: within 2 %), for a reason not found: it depends on amplitude, and it is not the lift table's
#: break at alpha = 0 (a copy of the file with the table straight through 0 gives the same).
#: At 85 kt (alpha 2.5 deg) the three maneuvers agree (docs/JSBSIM_VALIDATION.md, item 4).
TRIM_KTS, TRIM_FT = 85.0, 4000.0
FAST_HZ: Final = 50  # ATTITUDE, AOA_SSA, SERVO_OUTPUT_RAW (a companion-computer link)
IMU_NOISE_MPS2: Final = 0.1  # accelerometer noise of write_tlog(imu=True), per 50 Hz sample [m/s^2]
SLOW_HZ: Final = 10  # VFR_HUD, SCALED_PRESSURE, GLOBAL_POSITION_INT, LOCAL_POSITION_NED
LINK_DELAY_US: Final = 12_000  # ground-station receive time after the vehicle's sample time
UNIX_START_US: Final = 1_767_225_600_000_000  # 2026-01-01T00:00:00Z, the tlog's first receive time
PWM_MIN, PWM_TRIM, PWM_MAX = 1100, 1500, 1900
LEAD_S, TAIL_S = 6.0, 9.0  # quiet trim before and after each maneuver [s]


@dataclass(frozen=True, kw_only=True)
class Maneuver:
    """One elevator input: deviation from the trim deflection [rad] as a function of time."""

    kind: str  # "3211", "doublet", "chirp", "pulse" (one step held unit_s) or "3211+pulse"
    amplitude_rad: float
    unit_s: float = 0.0  # pulse unit (3211, doublet)
    f0_hz: float = 0.0  # chirp start and end frequencies, duration
    f1_hz: float = 0.0
    duration_s: float = 0.0
    pulse_s: float = 0.0  # "3211+pulse": a step of pulse_rad held pulse_s, 5 units after the 3211 (the phugoid's)
    pulse_rad: float = 0.0

    @property
    def length_s(self) -> float:
        return {"3211": 7 * self.unit_s, "doublet": 2 * self.unit_s, "pulse": self.unit_s,
                "3211+pulse": 12 * self.unit_s + self.pulse_s}.get(self.kind, self.duration_s)

    def de(self, t: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Deflection from trim at times ``t`` after the input starts [rad]."""
        a, out = self.amplitude_rad, np.zeros_like(t)
        if self.kind == "chirp":  # linear sweep, zero at both ends
            k = (self.f1_hz - self.f0_hz) / self.duration_s
            phase = 2 * np.pi * (self.f0_hz * t + 0.5 * k * t**2)
            inside = (t >= 0) & (t < self.duration_s)
            out[inside] = a * np.sin(phase[inside])
            return out
        steps = {"3211": [(3, 1.0), (2, -1.0), (1, 1.0), (1, -1.0)], "pulse": [(1, 1.0)],
                 "3211+pulse": [(3, 1.0), (2, -1.0), (1, 1.0), (1, -1.0)]}.get(self.kind, [(1, 1.0), (1, -1.0)])
        start = 0.0
        for width, sign in steps:
            end = start + width * self.unit_s
            out[(t >= start) & (t < end)] = sign * a
            start = end
        if self.kind == "3211+pulse":
            start += 5 * self.unit_s
            out[(t >= start) & (t < start + self.pulse_s)] = self.pulse_rad
        return out


MANEUVERS: Final = (
    Maneuver(kind="3211", amplitude_rad=math.radians(2.0), unit_s=0.35),
    Maneuver(kind="doublet", amplitude_rad=math.radians(2.5), unit_s=0.6),
    Maneuver(kind="chirp", amplitude_rad=math.radians(1.5), f0_hz=0.2, f1_hz=2.0, duration_s=16.0),
)


@dataclass(frozen=True, kw_only=True)
class Trim:
    """The trimmed flight condition and the geometry indicial's aircraft file needs (SI)."""

    airspeed: float  # true airspeed [m/s]
    rho: float  # [kg/m^3]
    alpha: float  # [rad]
    de: float  # trim elevator [rad]
    mass: float  # [kg]
    Iy: float  # [kg m^2]
    S: float  # wing area [m^2]
    b: float  # span [m]
    cbar: float  # mean chord [m]
    S_t: float  # horizontal tail area [m^2]
    l_t: float  # tail arm [m]
    altitude: float  # [m]


@dataclass(frozen=True, kw_only=True)
class Truth:
    """JSBSim's truth at trim, as the quasi-steady equivalents of indicial's parameters.

    From the short-period block of the linearisation (alpha and q rows; alpha, q, de
    columns) and the model's k1, k2, c/2U (docs/JSBSIM_VALIDATION.md):
    CLa_tot = -a11/k1, CLq = (1 - a12)/(k1 c/2U), CLde = -b1/k1, Cma = a21/k2,
    Cmq = a22/(k2 c/2U), Cmde = b2/k2; CLa_t, CLa_w split CLa_tot and Cma over wing and tail.
    """

    CLa_w: float
    CLa_t: float
    deps_dalpha: float
    Cmq: float
    Cmde: float
    CLde: float
    CLq: float
    CLa_tot: float
    Cma: float
    table: dict[str, float]  # the aircraft file's coefficients and the same six from them

    def params(self) -> dict[str, float]:
        return {"CLa_t": self.CLa_t, "Cmq": self.Cmq, "Cmde": self.Cmde, "CLde": self.CLde, "CLq": self.CLq}


# --- JSBSim --------------------------------------------------------------------------------


def _fdm() -> Any:
    import jsbsim

    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model(AIRCRAFT)
    fdm.set_dt(1.0 / SIM_HZ)
    fdm["ic/h-sl-ft"] = TRIM_FT
    fdm["ic/vt-kts"] = TRIM_KTS
    fdm["ic/gamma-deg"] = 0.0
    fdm["ic/psi-true-deg"] = 0.0
    fdm["ic/lat-geod-deg"] = 47.0
    fdm["ic/long-gc-deg"] = 8.0
    fdm["propulsion/set-running"] = -1
    with redirect_stdout(io.StringIO()):  # JSBSim prints its banner and trim report
        fdm.run_ic()
        fdm["fcs/mixture-cmd-norm"] = 1.0
        fdm["fcs/throttle-cmd-norm"] = 0.7
        fdm["simulation/do_simple_trim"] = 1  # full longitudinal trim, straight and level
    return fdm


def _cmd(de_rad: float) -> float:
    """The total normalised command for a deflection (the inverse of the aerosurface_scale)."""
    deg = de_rad / DE_GAIN
    return deg / DE_UP_DEG if deg >= 0 else deg / DE_DOWN_DEG


def trim_of(fdm: Any) -> Trim:
    return Trim(airspeed=fdm["velocities/vt-fps"] * FT, rho=fdm["atmosphere/rho-slugs_ft3"] * SLUG_FT3,
                alpha=fdm["aero/alpha-rad"], de=fdm["fcs/elevator-pos-rad"], mass=fdm["inertia/mass-slugs"] * SLUG,
                Iy=fdm["inertia/iyy-slugs_ft2"] * SLUG * FT**2, S=fdm["metrics/Sw-sqft"] * FT**2,
                b=fdm["metrics/bw-ft"] * FT, cbar=fdm["metrics/cbarw-ft"] * FT, S_t=fdm["metrics/Sh-sqft"] * FT**2,
                l_t=fdm["metrics/lh-ft"] * FT, altitude=fdm["position/h-sl-ft"] * FT)


def _constants(tr: Trim) -> tuple[float, float, float]:
    """k1 [1/s], k2 [1/s^2], c/2U [s] exactly as model.response defines them."""
    U = tr.airspeed
    return (tr.rho * U * tr.S / (2 * tr.mass), tr.rho * U**2 * tr.S * tr.cbar / (2 * tr.Iy), tr.cbar / (2 * U))


def truth_at_trim(fdm: Any, tr: Trim) -> Truth:
    """Quasi-steady equivalents from JSBSim's linearisation, and the aircraft file's values."""
    import jsbsim
    from indicial.model import planform

    lin = jsbsim.FGLinearization(fdm)  # leaves the FDM with dt = 0 (integration suspended): never fly it after
    A, B = np.asarray(lin.system_matrix), np.asarray(lin.input_matrix)
    x, u = list(lin.x_names), list(lin.u_names)
    ia, iq, ide = x.index("Alpha"), x.index("Q"), u.index("DeCmd")
    # DeCmd is the normalised command; at this trim the sum of commands is on the +23 deg
    # branch of the aerosurface_scale, so d(de)/d(cmd) = 23 deg per unit.
    if fdm["fcs/pitch-trim-sum"] <= 0.02:
        raise RuntimeError("trim elevator command on the 0 kink of the aerosurface_scale: B is not per-rad")
    per_rad = 1.0 / (DE_UP_DEG * DE_GAIN)
    a11, a12, a21, a22 = A[ia, ia], A[ia, iq], A[iq, ia], A[iq, iq]
    b1, b2 = B[ia, ide] * per_rad, B[iq, ide] * per_rad
    k1, k2, c2U = _constants(tr)
    CLa_tot, CLq, CLde = -a11 / k1, (1 - a12) / (k1 * c2U), -b1 / k1
    Cma, Cmq, Cmde = a21 / k2, a22 / (k2 * c2U), b2 / k2
    # The model's Cm_alpha is -(l_t/c) sigma (1 - deps) CLa_t, its lift slope CLa_w + sigma (1 - deps) CLa_t:
    # CLa_w follows from the two, deps is the project's planform estimate for that wing.
    lt_c, sigma = tr.l_t / tr.cbar, tr.S_t / tr.S
    CLa_w = CLa_tot + Cma / lt_c
    deps = planform.downwash_gradient(CLa_w, tr.b**2 / tr.S)
    CLa_t = -Cma / (lt_c * sigma * (1 - deps))
    return Truth(CLa_w=CLa_w, CLa_t=CLa_t, deps_dalpha=deps, Cmq=Cmq, Cmde=Cmde, CLde=CLde, CLq=CLq,
                 CLa_tot=CLa_tot, Cma=Cma, table=table_values(fdm, tr))


def table_values(fdm: Any, tr: Trim) -> dict[str, float]:
    """The c172p file's coefficients at trim, and the six equivalents rebuilt from them.

    The file's moments are about the aerodynamic reference point; JSBSim carries them to
    the c.g.; Cmde uses the propeller-induced dynamic pressure (qbar-induced), so its value
    per free-stream qbar is Cmde x qbar_induced/qbar. The rebuilt values leave out the
    transfer to the c.g. and the drag terms: they check the linearisation to a few per cent.
    """
    qbar, qind = fdm["aero/qbar-psf"], fdm["aero/function/qbar-induced-psf"]
    c = {"CLa_table": (0.73 - 0.25) / 0.09,  # CLwbh(alpha) is linear on [0, 0.09] rad
         "CLde": 0.43, "CLadot": 1.7, "CLq": 3.9, "Cma": -1.8, "Cmq": -12.4, "Cmadot": -7.27,
         "Cmde": -1.122 * qind / qbar, "CD": fdm["forces/fwx-aero-lbs"] / fdm["aero/qbar-area"]}
    k1, _, c2U = _constants(tr)
    eps = k1 * c["CLadot"] * c2U  # the 1/(1 - Z_alphadot) factor
    a11 = -k1 * (c["CLa_table"] + c["CD"]) / (1 + eps)
    a12 = (1 - k1 * c["CLq"] * c2U) / (1 + eps)
    b1 = -k1 * c["CLde"] / (1 + eps)
    rebuilt = {"eq_CLa_tot": -a11 / k1, "eq_CLq": (1 - a12) / (k1 * c2U), "eq_CLde": -b1 / k1,
               "eq_Cma": c["Cma"] + c["Cmadot"] * c2U * a11, "eq_Cmq": c["Cmq"] + c["Cmadot"] * a12,
               "eq_Cmde": c["Cmde"] + c["Cmadot"] * c2U * b1}
    return {**c, **rebuilt}


@dataclass(frozen=True, kw_only=True)
class Record:
    """The simulated flight at FAST_HZ (SI, radians)."""

    t: npt.NDArray[np.float64]  # time since boot [s]
    columns: dict[str, npt.NDArray[np.float64]]


_LOGGED: Final = {
    "alpha": "aero/alpha-rad", "q": "velocities/q-rad_sec", "p": "velocities/p-rad_sec",
    "r": "velocities/r-rad_sec", "theta": "attitude/theta-rad", "phi": "attitude/phi-rad",
    "psi": "attitude/psi-rad", "beta": "aero/beta-rad", "de": "fcs/elevator-pos-rad",
    "vt": "velocities/vt-fps", "vn": "velocities/v-north-fps", "ve": "velocities/v-east-fps",
    "vd": "velocities/v-down-fps", "h": "position/h-sl-ft", "lat": "position/lat-geod-deg",
    "lon": "position/long-gc-deg", "p_amb": "atmosphere/P-psf", "T": "atmosphere/T-R",
    "rho": "atmosphere/rho-slugs_ft3", "thr": "fcs/throttle-pos-norm",
    # the specific force along body z at the pilot's eye point [g], -1 in level flight (FRD, as
    # ArduPilot's accelerometers): the IMU of ``write_tlog(imu=True)``, EYE_AHEAD_M ahead of the c.g.
    "nz_g": "accelerations/n-pilot-z-norm",
}
_SCALE: Final = {"vt": FT, "vn": FT, "ve": FT, "vd": FT, "h": FT, "p_amb": 47.880259, "T": 5.0 / 9.0,
                 "rho": SLUG_FT3}


#: JSBSim's standard gravity [m/s^2] (32.174 ft/s^2), which n-pilot-z-norm is scaled by.
G_JSBSIM: Final = 32.174 * FT


def eye_ahead_m(fdm: Any) -> float:
    """The c172p's eye point (where n-pilot-z-norm is taken) ahead of the c.g. [m]: JSBSim's
    structural x points aft."""
    return float((fdm["inertia/cg-x-in"] - fdm["metrics/eyepoint-x-in"]) * 0.0254)


def fly(maneuver: Maneuver, fdm: Any | None = None, *, centred_de: bool = True) -> tuple[Record, Trim, Any]:
    """Trim, then LEAD_S of trim, the input, TAIL_S of trim; sampled at FAST_HZ.

    ``centred_de=False`` logs the deflection held over the step before each sample instead
    (bench/jsbsim_table.py shows what that costs).
    """
    fdm = fdm if fdm is not None else _fdm()
    if fdm.get_delta_t() <= 0:  # e.g. after FGLinearization, which suspends integration: a frozen flight
        raise RuntimeError("JSBSim's integration is suspended (dt = 0); fly a freshly trimmed FDM")
    tr = trim_of(fdm)
    total = LEAD_S + maneuver.length_s + TAIL_S
    n = round(total * SIM_HZ)
    every = SIM_HZ // FAST_HZ
    # The input is held over each integration step at its value mid-step (a zero-order hold
    # of 1/400 s, centred, so the logged deflection has no half-step delay).
    t_mid = (np.arange(n) + 0.5) / SIM_HZ - LEAD_S
    de_dev = maneuver.de(t_mid)
    rows: list[list[float]] = []
    times: list[float] = []
    pos = np.empty(n)  # the deflection JSBSim held over each step
    for i in range(n):
        # the deflection through JSBSim's own elevator channel: pitch-trim + command -> aerosurface_scale
        fdm["fcs/elevator-cmd-norm"] = _cmd(tr.de + de_dev[i]) - fdm["fcs/pitch-trim-cmd-norm"]
        fdm.run()
        pos[i] = fdm["fcs/elevator-pos-rad"]
        if (i + 1) % every == 0:
            times.append((i + 1) / SIM_HZ)
            rows.append([fdm[p] * _SCALE.get(k, 1.0) for k, p in _LOGGED.items()])
    arr = np.asarray(rows)
    columns = {k: arr[:, j] for j, k in enumerate(_LOGGED)}
    # The states are sampled at the end of a step, where the held deflection changes: the value
    # at that instant is the mean of the steps before and after it. The step before alone
    # (fcs/elevator-pos-rad after run()) lags the input by half a step, 1.25 ms, which is
    # +17 % on CLq and +10 % on CLde fitted to JSBSim's own linear model (the report, issue 13).
    k = np.arange(every - 1, n, every)
    columns["de"] = 0.5 * (pos[k] + pos[np.minimum(k + 1, n - 1)]) if centred_de else pos[k]
    return Record(t=np.asarray(times) + 1.0, columns=columns), tr, fdm


# --- the tlog, by pymavlink ------------------------------------------------------------------


def servo_params() -> dict[str, float]:
    """ArduPlane's servo parameters: output 2 is the elevator (SERVO2_FUNCTION = 19)."""
    functions = {1: 4, 2: 19, 3: 70, 4: 21}
    out: dict[str, float] = {}
    for n, f in functions.items():
        out |= {f"SERVO{n}_FUNCTION": f, f"SERVO{n}_MIN": PWM_MIN, f"SERVO{n}_MAX": PWM_MAX,
                f"SERVO{n}_TRIM": PWM_TRIM, f"SERVO{n}_REVERSED": 0}
    return out | {"SYSID_THISMAV": 1, "AHRS_EKF_TYPE": 3, "ARSPD_USE": 1}


def pwm_of(de_rad: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """SERVO2 PWM for a deflection, trailing edge down positive, full stroke = THROW_DEG."""
    cmd = np.clip(np.degrees(de_rad) / THROW_DEG, -1.0, 1.0)
    return np.rint(np.where(cmd >= 0, PWM_TRIM + cmd * (PWM_MAX - PWM_TRIM),
                            PWM_TRIM + cmd * (PWM_TRIM - PWM_MIN))).astype(np.int64)


class _Writer:
    """tlog records: 8-byte big-endian receive time [us], then one MAVLink 2 packet."""

    def __init__(self, f: io.BufferedWriter) -> None:
        from pymavlink.dialects.v20 import ardupilotmega as mav

        self.mav = mav
        self.link = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        self.f = f

    def put(self, boot_s: float, msg: Any) -> None:
        buf = msg.pack(self.link)
        self.link.seq = (self.link.seq + 1) % 256
        self.f.write(struct.pack(">Q", UNIX_START_US + round(boot_s * 1e6) + LINK_DELAY_US) + buf)


def zacc_mg(nz_mps2: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """RAW_IMU's zacc [mG] of a body z specific force [m/s^2], as the int16 field holds it."""
    return np.clip(np.rint(nz_mps2 / (9.80665 / 1000.0)), -32768, 32767).astype(np.int64)


def north_east(c: Mapping[str, npt.NDArray[np.float64]]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The flight's north and east from its first position [m] (a flat earth over a flight's few km)."""
    lat0, lon0 = c["lat"][0], c["lon"][0]
    north = np.radians(c["lat"] - lat0) * 6_371_000.0
    east = np.radians(c["lon"] - lon0) * 6_371_000.0 * math.cos(math.radians(lat0))
    return north, east


def put_preamble(w: _Writer, t0: float, params: Mapping[str, float]) -> Any:
    """A HEARTBEAT and every parameter ahead of the log's first sample ``t0`` [s]; the heartbeat, to resend."""
    m = w.mav
    hb = m.MAVLink_heartbeat_message(m.MAV_TYPE_FIXED_WING, m.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                     m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m.MAV_MODE_FLAG_SAFETY_ARMED
                                     | m.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED, 0, m.MAV_STATE_ACTIVE, 3)
    w.put(t0 - 0.5, hb)
    for i, (name, value) in enumerate(params.items()):
        w.put(t0 - 0.4 + 0.001 * i, m.MAVLink_param_value_message(
            name.encode(), float(value), m.MAV_PARAM_TYPE_REAL32, len(params), i))
    return hb


def put_slow(w: _Writer, ts: float, ms: int, i: int, c: Mapping[str, npt.NDArray[np.float64]], eas: float,
             north: npt.NDArray[np.float64], east: npt.NDArray[np.float64]) -> None:
    """Sample ``i``'s slow streams: VFR_HUD (``eas`` [m/s]), SCALED_PRESSURE, GLOBAL_POSITION_INT,
    LOCAL_POSITION_NED."""
    m = w.mav
    w.put(ts + 0.001, m.MAVLink_vfr_hud_message(
        float(eas), float(np.hypot(c["vn"][i], c["ve"][i])), int(np.degrees(c["psi"][i])) % 360,
        int(round(100 * c["thr"][i])), float(c["h"][i]), float(-c["vd"][i])))
    w.put(ts + 0.0012, m.MAVLink_scaled_pressure_message(
        ms, float(c["p_amb"][i] / 100.0), 0.0, int(round((c["T"][i] - 273.15) * 100))))
    w.put(ts + 0.0014, m.MAVLink_global_position_int_message(
        ms, int(round(c["lat"][i] * 1e7)), int(round(c["lon"][i] * 1e7)), int(round(c["h"][i] * 1000)),
        int(round((c["h"][i] - c["h"][0]) * 1000)), int(round(c["vn"][i] * 100)),
        int(round(c["ve"][i] * 100)), int(round(c["vd"][i] * 100)),
        int(round(np.degrees(c["psi"][i]) * 100)) % 36000))
    w.put(ts + 0.0016, m.MAVLink_local_position_ned_message(
        ms, float(north[i]), float(east[i]), float(-(c["h"][i] - c["h"][0])),
        float(c["vn"][i]), float(c["ve"][i]), float(c["vd"][i])))


def write_tlog(path: Path, rec: Record, seed: int, noise: float = 1.0, *, imu: bool = False) -> None:
    """ArduPlane-style telemetry of ``rec``: ATTITUDE, AOA_SSA, SERVO_OUTPUT_RAW at 50 Hz, the rest slower.

    Sensor noise (seeded): alpha 0.05 deg, attitude 0.03 deg, body rates 0.1 deg/s; PWM is
    an integer microsecond, as a servo output is. ``noise`` scales the sensor noise.
    ``imu`` (off by default: the validation's logs stay as they are) adds RAW_IMU at 50 Hz as
    ArduPilot sends it, zacc [mG] the accelerometer at the eye point (n-pilot-z-norm, with
    IMU_NOISE_MPS2 of noise drawn after the others), the other fields 0.
    """
    rng = np.random.default_rng(seed)
    c = rec.columns
    n = rec.t.size
    alpha_deg = np.degrees(c["alpha"]) + noise * rng.normal(0, 0.05, n)
    q = c["q"] + noise * rng.normal(0, math.radians(0.1), n)
    pitch = c["theta"] + noise * rng.normal(0, math.radians(0.03), n)
    pwm = pwm_of(c["de"])
    eas = c["vt"] * np.sqrt(c["rho"] / RHO_SL)
    north, east = north_east(c)
    with path.open("wb") as f:
        w = _Writer(f)
        m = w.mav
        hb = put_preamble(w, rec.t[0], servo_params())
        slow = FAST_HZ // SLOW_HZ
        if imu:
            zacc = zacc_mg(c["nz_g"] * G_JSBSIM + noise * rng.normal(0, IMU_NOISE_MPS2, n))
        for i in range(n):
            ts, ms = rec.t[i], int(round(rec.t[i] * 1000))
            us = int(round(rec.t[i] * 1e6))
            w.put(ts, m.MAVLink_attitude_message(ms, c["phi"][i], pitch[i], c["psi"][i], c["p"][i], q[i], c["r"][i]))
            w.put(ts + 0.0002, m.MAVLink_aoa_ssa_message(us, alpha_deg[i], math.degrees(c["beta"][i])))
            w.put(ts + 0.0004, m.MAVLink_servo_output_raw_message(
                us & 0xFFFFFFFF, 0, PWM_TRIM, int(pwm[i]), int(PWM_MIN + 800 * c["thr"][i]), PWM_TRIM, 0, 0, 0, 0))
            if imu:
                w.put(ts + 0.0006, m.MAVLink_raw_imu_message(us, 0, 0, int(zacc[i]), 0, 0, 0, 0, 0, 0))
            if i % slow == 0:
                put_slow(w, ts, ms, i, c, eas[i], north, east)
            if i % (FAST_HZ // 2) == 0:
                w.put(ts + 0.0018, m.MAVLink_wind_message(0.0, 0.0, 0.0))  # still air: JSBSim flies no wind
            if i % FAST_HZ == 0:
                w.put(ts + 0.002, hb)


# --- the aircraft file -------------------------------------------------------------------------


def aircraft_text(tr: Any, truth: Any, *, name: str, description: str, notes: tuple[str, str], throw_deg: float,
                  x_acc: float | None = None) -> str:
    """indicial's aircraft file for a trimmed JSBSim aircraft (this module's and jsbsim_fleet's):
    JSBSim's geometry and mass (``tr``: mass, Iy, b, S, cbar, S_t, l_t, airspeed, rho), the truth's
    lift slopes, downwash and quasi-steady coefficients (reference values, the fit frees them), a
    rectangular wing of JSBSim's mean chord, a tail of aspect ratio 4 (not in JSBSim's files; only
    the unsteady model's indicial constants use it), ``x_acc`` the accelerometer ahead of the c.g. [m]."""
    A = tr.b**2 / tr.S
    x_line = "" if x_acc is None else f"x_acc = {float(x_acc)!r}\n"
    tail_A = 4.0
    tail_b = math.sqrt(tail_A * tr.S_t)
    return f"""name = "{name}"
description = "{description}"
notes = ["{notes[0]}",
         "{notes[1]}"]

[mass]
mass = {float(tr.mass)!r}
Iy = {float(tr.Iy)!r}

[wing]
aspect_ratio = {float(A)!r}
taper = 1.0
root_chord = {float(tr.cbar)!r}
area = {float(tr.S)!r}
mean_chord = {float(tr.cbar)!r}
CLa = {float(truth.CLa_w)!r}

[tail]
aspect_ratio = {float(tail_A)!r}
taper = 1.0
root_chord = {float(tr.S_t / tail_b)!r}
area = {float(tr.S_t)!r}
CLa = {float(truth.CLa_t)!r}

[geometry]
l = {float(tr.l_t)!r}
l_t = {float(tr.l_t)!r}
{x_line}
[aero]
deps_dalpha = {float(truth.deps_dalpha)!r}
Cmq = {float(truth.Cmq)!r}
Cmde = {float(truth.Cmde)!r}
CLde = {float(truth.CLde)!r}
Cmadot = 0.0

[flight]
airspeed = {float(tr.airspeed)!r}
rho = {float(tr.rho)!r}

[elevator]
throw_deg = {float(throw_deg)!r}
sign = 1
"""


def aircraft_toml(path: Path, tr: Trim, truth: Truth, x_acc: float | None = None) -> None:
    """indicial's aircraft file for the trimmed c172p (``aircraft_text``); ``x_acc`` (given with the
    IMU's logs) is the accelerometer ahead of the c.g. [m]."""
    path.write_text(aircraft_text(
        tr, truth, name="jsbsim-c172p",
        description=(f"JSBSim c172p trimmed at {tr.airspeed:.2f} m/s, {tr.altitude:.0f} m "
                     "(testbed/jsbsim_flights.py)"),
        notes=("wing taken rectangular with root chord = JSBSim's mean chord; tail A 4 assumed; l = l_t = htailarm",
               "CLa_w, CLa_t, Cmq, Cmde, CLde: quasi-steady equivalents of the linearisation "
               "(docs/JSBSIM_VALIDATION.md)"),
        throw_deg=THROW_DEG, x_acc=x_acc), encoding="utf-8")


@dataclass(frozen=True, kw_only=True)
class Flights:
    """The logs of one run: one tlog per maneuver, the aircraft file, the truth."""

    logs: dict[str, Path]  # maneuver kind -> tlog
    aircraft: Path
    truth: Truth
    trim: Trim


def make_flights(folder: Path, maneuvers: Sequence[Maneuver] = MANEUVERS, *, seed: int = 100, noise: float = 1.0,
                 centred_de: bool = True, imu: bool = False) -> Flights:
    """Fly each maneuver from the same trim and write its tlog, the aircraft TOML and truth.json.

    Maneuver k's sensor noise is seeded ``seed + k`` and scaled by ``noise``; ``centred_de`` as in ``fly``;
    ``imu`` adds the accelerometer (``write_tlog``) and its place (``x_acc``) to the aircraft file.
    """
    folder.mkdir(parents=True, exist_ok=True)
    logs: dict[str, Path] = {}
    # The truth from an FDM of its own: FGLinearization suspends the integration of the FDM it
    # linearises, so a maneuver flown on it afterwards is frozen (the elevator moves, nothing else).
    fdm = _fdm()
    tr = trim_of(fdm)
    truth = truth_at_trim(fdm, tr)
    for k, man in enumerate(maneuvers):
        rec, _, _ = fly(man, _fdm(), centred_de=centred_de)
        logs[man.kind] = folder / f"c172p_{man.kind}.tlog"
        write_tlog(logs[man.kind], rec, seed=seed + k, noise=noise, imu=imu)
    aircraft = folder / "jsbsim_c172p.toml"
    aircraft_toml(aircraft, tr, truth, x_acc=eye_ahead_m(fdm) if imu else None)
    (folder / "truth.json").write_text(json.dumps({"truth": asdict(truth), "trim": asdict(tr)}, indent=1))
    return Flights(logs=logs, aircraft=aircraft, truth=truth, trim=tr)


# --- the table -----------------------------------------------------------------------------------


def cli_json(argv: list[str]) -> tuple[int, Any]:
    """Run indicial's CLI in-process; its exit code and parsed JSON stdout."""
    from indicial.pipeline.cli import main

    out = io.StringIO()
    with redirect_stdout(out):
        rc = main(argv)
    text = out.getvalue()
    return rc, (json.loads(text) if text.strip() else None)


#: The columns of the validation table: label and the identify options that give it.
FITS: Final = {"steady": ["--model", "steady"], "steady + CLq": ["--model", "steady", "--with", "CLq"],
               "unsteady": ["--model", "unsteady"]}
TABLE_PARAMS: Final = ("CLa_t", "Cmq", "Cmde", "CLde", "CLq")

Estimates = dict[str, dict[str, tuple[float, float]]]  # maneuver kind -> parameter -> (value, std)


def identify(fl: Flights, options: Sequence[str]) -> Estimates:
    """``indicial identify --json`` on every log: each maneuver's (value, std) of each free parameter."""
    argv = ["identify", "--json", "--aircraft", str(fl.aircraft), *options, *(str(p) for p in fl.logs.values())]
    rc, doc = cli_json(argv)
    if rc != 0 or doc is None:
        raise RuntimeError(f"indicial {' '.join(argv)} exited {rc}")
    out: Estimates = {}
    for m in doc["maneuvers"]:
        (res,) = m["models"].values()
        out[m["input"]] = {k: (v["value"], v["std"]) for k, v in res["params"].items()}
    return out


def pooled(est: Estimates, name: str) -> tuple[float, float]:
    """The maneuvers' inverse-variance weighted mean of one parameter, and its std."""
    vals = np.array([e[name][0] for e in est.values()])
    w = 1.0 / np.array([e[name][1] for e in est.values()]) ** 2
    return float(np.sum(w * vals) / np.sum(w)), float(1.0 / math.sqrt(np.sum(w)))


def table_markdown(fl: Flights) -> str:
    """Truth, steady, steady + CLq and unsteady, per maneuver and pooled (markdown)."""
    truth = fl.truth.params()
    fits = {label: identify(fl, opts) for label, opts in FITS.items()}
    lines = ["| maneuver | parameter | truth | " + " | ".join(FITS) + " |",
             "|---|---|---|" + "---|" * len(FITS)]

    def cell(v: float, sd: float, t: float) -> str:
        return f"{v:.3f} ± {sd:.3f} ({100 * (v / t - 1):+.1f} %)"

    for kind in [*fl.logs, "pooled"]:
        for name in TABLE_PARAMS:
            cells = []
            for est in fits.values():
                if not est or name not in next(iter(est.values())):
                    cells.append("(not in the model)")
                    continue
                v, sd = pooled(est, name) if kind == "pooled" else est[kind][name]
                cells.append(cell(v, sd, truth[name]))
            lines.append(f"| {kind} | {name} | {truth[name]:.3f} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="print the validation table (markdown)")
    ap.add_argument("--out", type=Path, help="keep the logs in this folder")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.out or Path(tmp)
        fl = make_flights(folder)
        print(json.dumps({"truth": asdict(fl.truth), "trim": asdict(fl.trim)}, indent=1))
        if args.table:
            print(table_markdown(fl))
    return 0


if __name__ == "__main__":
    sys.exit(main())
