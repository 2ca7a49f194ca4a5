"""The designed chirp as the autopilots' parameters: ArduPlane's system-ID mode and PX4's fixed-wing
autotune excitation, written as the ground stations' parameter files.

ArduPlane (``SID_*``; the fixed-wing pitch loop takes the chirp too, not only the quadplane's): the
chirp's record ``SID_T_REC`` [s] starts with two cycles at ``SID_F_START_HZ`` (a dwell of
2 / SID_F_START_HZ), then sweeps exponentially to ``SID_F_STOP_HZ`` in the rest of the record; the
magnitude fades in over ``SID_T_FADE_IN`` and out over ``SID_T_FADE_OUT``, both inside the record
(``model.inputs.ardupilot_chirp``). ``SID_AXIS`` 11 (mixer pitch) adds the chirp to the elevator
output, ``SID_MAGNITUDE`` a fraction of full travel (the mixer's 0-1). The design's sweep over
``duration_s`` is what comes after the dwell, so ``SID_T_REC = duration_s + 2 / f_start``: the
exponential law after the dwell is the design's.

PX4 (``FW_AT_SYSID_*``, the fixed-wing autotune): ``FW_AT_SYSID_TYPE`` 2 is the logarithmic sweep
(1 linear) from ``FW_AT_SYSID_F0`` to ``FW_AT_SYSID_F1`` over ``FW_AT_SYSID_TIME`` [s], started
at phase 0, without fade or dwell (``model.inputs.px4_sweep``); its log law is the design's
exponential one. PX4 injects it into the pitch-rate setpoint, scaled by pi / (8 FW_P_TC);
``FW_AT_SYSID_AMP`` (up to PX4 1.16; 1.17 removed it and finds the amplitude itself) is set so
that the setpoint's amplitude is the pitch rate the design's elevator amplitude gives at the
band's lower edge (open loop, FW_P_TC 0.4 s assumed): an assumption, since the elevator the
rate loop then commands depends on its gains. Check the flown input with ``indicial inspect
--design``.

Files: Mission Planner ``.parm`` (``NAME,VALUE`` lines, ``#`` comments) for ArduPilot and
QGroundControl ``.params`` (a ``#`` header, then ``vehicle-id<TAB>component-id<TAB>name<TAB>value<TAB>type``
lines, type 9 a float and 6 an int32) for PX4.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from indicial.model import Aircraft, InputDesign, full_parameters
from indicial.model.timesim import time_response

#: FW_P_TC assumed for FW_AT_SYSID_AMP [s] (PX4's default)
PX4_PITCH_TC_S = 0.4
_INT_PARAMS = frozenset({"SID_AXIS", "FW_AT_SYSID_TYPE", "FW_AT_AXES", "FW_AT_APPLY"})


def _chirp_only(design: InputDesign, firmware: str) -> None:
    if design.kind != "chirp":
        raise ValueError(f"the design is a {design.kind}; {firmware} flies chirps only (design a chirp for it)")


def ardupilot_params(design: InputDesign, throw_rad: float) -> dict[str, float]:
    """ArduPlane's SID_* values that fly ``design``'s sweep (see the module notes)."""
    _chirp_only(design, "ArduPilot's system-ID mode")
    f0, f1 = design.band_hz
    return {"SID_AXIS": 11, "SID_MAGNITUDE": round(float(design.amplitude / throw_rad), 4),
            "SID_F_START_HZ": round(f0, 4), "SID_F_STOP_HZ": round(f1, 4),
            "SID_T_FADE_IN": round(design.fade_s, 2), "SID_T_REC": round(design.duration_s + 2.0 / f0, 2),
            "SID_T_FADE_OUT": round(design.fade_s, 2)}


def px4_params(design: InputDesign, throw_rad: float, aircraft: Aircraft | None = None) -> dict[str, float]:
    """PX4's FW_AT_* values for ``design``'s sweep (see the module notes; the amplitude needs ``aircraft``)."""
    _chirp_only(design, "PX4's fixed-wing autotune")
    f0, f1 = design.band_hz
    out: dict[str, float] = {"FW_AT_AXES": 2, "FW_AT_APPLY": 0,
                             "FW_AT_SYSID_TYPE": 2 if design.chirp_law == "exponential" else 1,
                             "FW_AT_SYSID_F0": round(f0, 4), "FW_AT_SYSID_F1": round(f1, 4),
                             "FW_AT_SYSID_TIME": round(design.duration_s, 1)}
    if aircraft is not None:
        out["FW_AT_SYSID_AMP"] = round(px4_amplitude(aircraft, design), 3)
    return out


def px4_amplitude(aircraft: Aircraft, design: InputDesign) -> float:
    """FW_AT_SYSID_AMP: the pitch-rate amplitude [rad/s] of the design's elevator sine at the lower band
    edge (open loop), over PX4's scale pi / (8 FW_P_TC)."""
    dt = 0.01
    f0 = design.band_hz[0]
    t = np.arange(0.0, 12.0 / f0 + 10.0, dt)
    x = design.amplitude * np.sin(2 * np.pi * f0 * t)
    q = time_response(aircraft, full_parameters(aircraft, "steady"), x, dt).q
    q_amp = float(np.max(np.abs(q[t > 6.0 / f0])))
    return q_amp / (np.pi / (8.0 * PX4_PITCH_TC_S))


def _fmt(name: str, v: float) -> str:
    return str(int(v)) if name in _INT_PARAMS else f"{float(v):.6g}"


def write_parm(path: Path, params: Mapping[str, float], comment: str = "") -> None:
    """A Mission Planner parameter file (``NAME,VALUE`` per line)."""
    lines = [f"# {c}" for c in comment.splitlines() if c] + [f"{k},{_fmt(k, v)}" for k, v in params.items()]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_qgc_params(path: Path, params: Mapping[str, float], comment: str = "", *, vehicle_id: int = 1,
                     component_id: int = 1) -> None:
    """A QGroundControl parameter file (tab-separated vehicle-id, component-id, name, value, type)."""
    head = ["# Onboard parameters for Vehicle 1", "#"] + [f"# {c}" for c in comment.splitlines() if c]
    head += ["#", "# Vehicle-Id Component-Id Name Value Type"]
    rows = [f"{vehicle_id}\t{component_id}\t{k}\t{_fmt(k, v)}\t{6 if k in _INT_PARAMS else 9}"
            for k, v in params.items()]
    path.write_text("\n".join(head + rows) + "\n", encoding="utf-8")


def read_params(path: Path) -> dict[str, float]:
    """The parameters of a ``.parm`` (comma) or ``.params`` (tab) file, as written above."""
    out: dict[str, float] = {}
    for raw in path.read_text(encoding="utf-8").splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if "\t" in line:
            parts = line.split("\t")
            if len(parts) != 5:
                raise ValueError(f"{path}: {line!r}: expected vehicle-id, component-id, name, value, type")
            out[parts[2]] = float(parts[3])
        else:
            name, sep, value = line.partition(",")
            if not sep:
                raise ValueError(f"{path}: {line!r}: expected NAME,VALUE")
            out[name.strip()] = float(value)
    return out


def write_design_params(path: Path, design: InputDesign, aircraft: Aircraft, summary: str) -> dict[str, float]:
    """The design's parameter file by suffix: ``.parm`` ArduPilot, ``.params`` PX4 (QGroundControl)."""
    suffix = path.suffix.lower()
    throw = aircraft.elevator_throw_rad
    if suffix == ".parm":
        params = ardupilot_params(design, throw)
        note = ("ArduPlane system-ID chirp (indicial design): mixer pitch; SID_T_REC includes the two-cycle "
                "dwell at SID_F_START_HZ and the fades")
        write_parm(path, params, f"{note}\n{summary}")
    elif suffix == ".params":
        params = px4_params(design, throw, aircraft)
        note = ("PX4 fixed-wing autotune sweep (indicial design): pitch only, gains not applied; "
                f"FW_AT_SYSID_AMP assumes FW_P_TC {PX4_PITCH_TC_S:g} s (PX4 <= 1.16; later versions size it)")
        write_qgc_params(path, params, f"{note}\n{summary}")
    else:
        raise ValueError(f"--out {path}: write .parm (ArduPilot, Mission Planner) or .params (PX4, "
                         "QGroundControl); --json for the design itself")
    return params
