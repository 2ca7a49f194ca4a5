"""Aircraft files checked for plausibility: every real aircraft passes, a key off by 10^3 is one
line, exit 2, naming the key (through the CLI)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from indicial.model import Aircraft, AircraftConfigError
from indicial.pipeline.cli import main

ROOT = Path(__file__).resolve().parents[2]
PRESETS = ROOT / "model" / "presets"


def _plane(name: str, mass: str, Iy: float, wing: str, tail: str, l: float, l_t: float, U: float, rho: float,
           Cmq: float = -15.0) -> str:
    """An aircraft file with every constant given (no planform estimates: the test is the checks)."""
    return f"""name = "{name}"
[mass]
{mass}
Iy = {Iy}
[wing]
{wing}
CLa = 5.0
y = 0.4
z = 0.33
F = 1.1
G = 0.5
H = 0.08
[tail]
{tail}
CLa = 3.5
y = 0.38
z = 0.37
[geometry]
l = {l}
l_t = {l_t}
[aero]
deps_dalpha = 0.4
Cmq = {Cmq}
Cmde = -1.5
CLde = 0.5
[flight]
airspeed = {U}
rho = {rho}
"""


#: Aircraft the bounds must admit, from a 3 kg foam UAV to a B747 (public figures, rounded).
OTHERS = {
    # 3 kg foam UAV: S 0.3 m^2, A 7 (b 1.45 m), Iy 0.1 kg m^2, 0.7 m tail arm.
    "foam-uav": _plane("foam-uav", "mass = 3.0", 0.1, "aspect_ratio = 7.0\nroot_chord = 0.207\narea = 0.3",
                       "aspect_ratio = 4.0\nroot_chord = 0.112\narea = 0.05", 0.72, 0.7, 18.0, 1.2),
    # ASK 21-like two-seat glider: 600 kg, S 17.95 m^2, b 17 m, tapered; T-tail 1.9 m^2 at 5.5 m.
    "glider": _plane("glider", "mass = 600.0", 1500.0,
                     "aspect_ratio = 16.1\ntaper = 0.4\nroot_chord = 1.5\narea = 17.95",
                     "aspect_ratio = 5.4\ntaper = 0.6\nroot_chord = 0.74\narea = 1.9", 5.6, 5.5, 28.0, 1.2),
    # Human-powered (Daedalus-like): 104 kg on 30 m^2, b 34 m, Iy guessed from a k of 1.2 m.
    "hpa": _plane("hpa", "mass = 104.0", 150.0, "aspect_ratio = 38.5\ntaper = 0.5\nroot_chord = 1.17\narea = 30.0",
                  "aspect_ratio = 5.0\nroot_chord = 0.85\narea = 3.6", 4.1, 4.0, 7.0, 1.2),
    # B747-100: 300 t, S 511 m^2, A 6.96, taper 0.25, Iy 4.1e7 kg m^2, mean chord 8.32 m, tail 136 m^2 at 31.6 m.
    "b747": _plane("b747", "mass = 300000.0", 4.1e7,
                   "aspect_ratio = 6.96\ntaper = 0.25\nsweep_deg = 37.5\nroot_chord = 14.8\narea = 511.0\n"
                   "mean_chord = 8.32", "aspect_ratio = 3.6\ntaper = 0.25\nsweep_deg = 32\nroot_chord = 9.9\n"
                   "area = 136.0", 32.0, 31.6, 250.0, 0.41, Cmq=-20.0),
}


@pytest.mark.parametrize("name", ["paper-table1", "paper-table3"])
def test_presets_pass(name):
    Aircraft.preset(name)


@pytest.mark.parametrize("name", list(OTHERS))
def test_foam_uav_to_b747_pass(tmp_path, name):
    p = tmp_path / f"{name}.toml"
    p.write_text(OTHERS[name])
    Aircraft.from_toml(p)


def test_jsbsim_c172p_file_passes(tmp_path):
    """The aircraft file the independent JSBSim check writes (testbed/jsbsim_flights.py)."""
    pytest.importorskip("jsbsim")
    from testbed import jsbsim_flights as jf

    fdm = jf._fdm()
    tr = jf.trim_of(fdm)
    jf.aircraft_toml(tmp_path / "c172p.toml", tr, jf.truth_at_trim(fdm, tr))
    Aircraft.from_toml(tmp_path / "c172p.toml")


def _fleet():
    try:
        from testbed.jsbsim_fleet import FLEET
    except ImportError:  # jsbsim or the fleet module absent
        return []
    return list(FLEET)


@pytest.mark.parametrize("plane", _fleet(), ids=lambda p: p.model)
def test_jsbsim_fleet_files_pass(tmp_path, plane):
    """The aircraft files of the JSBSim fleet (testbed/jsbsim_fleet.py), 0.44 to 250 t."""
    from testbed import jsbsim_fleet as jf

    fdm = jf.trimmed(plane)
    tr = jf.trim_of(fdm, plane.model)
    jf.aircraft_toml(tmp_path / "plane.toml", tr, jf.truth_at_trim(fdm, tr))
    Aircraft.from_toml(tmp_path / "plane.toml")


def _edit(text: str, key: str, factor: float) -> str:
    """TEXT with [section] key multiplied by FACTOR (the first line of that key in that section)."""
    sec, name = key.split(".")
    head = text.index(f"[{sec}]")
    m = re.compile(rf"^{name} = ([0-9.e+-]+)", re.M).search(text, head)
    assert m, key
    return text[:m.start(1)] + repr(float(m.group(1)) * factor) + text[m.end(1):]


T3 = (PRESETS / "paper-table3.toml").read_text()
T1_MASS = (PRESETS / "paper-table1.toml").read_text().replace("weight = 13090.0", f"mass = {13090.0 / 9.80665!r}")
T1_MEAN = (PRESETS / "paper-table1.toml").read_text().replace("area = 17.11 ", "area = 17.11\nmean_chord = 1.74 ")
T3_NO_LT = re.sub(r"^l_t = .*\n", "", T3, flags=re.M)
UAV = OTHERS["foam-uav"]
B747 = OTHERS["b747"]


@pytest.mark.parametrize("base, key, factor", [
    (T3, "mass.weight", 1e3), (T3, "mass.weight", 1e-3), (T1_MASS, "mass.mass", 1e3), (B747, "mass.mass", 1e-3),
    (UAV, "mass.mass", 1e3),
    (T3, "mass.Iy", 1e3), (T3, "mass.Iy", 1e-3), (UAV, "mass.Iy", 1e3), (B747, "mass.Iy", 1e-3),
    (T3, "wing.area", 1e3), (T3, "wing.area", 1e-3), (UAV, "wing.area", 1e3), (B747, "wing.area", 1e-3),
    (T3, "wing.root_chord", 1e3), (UAV, "wing.root_chord", 1e3), (B747, "wing.root_chord", 1e-3),
    (T1_MEAN, "wing.mean_chord", 1e3), (B747, "wing.mean_chord", 1e-3),
    (T3, "wing.aspect_ratio", 1e3), (T3, "tail.aspect_ratio", 1e-3),
    (T3, "tail.area", 1e3), (UAV, "tail.area", 1e-3), (B747, "tail.area", 1e3),
    (T3, "tail.root_chord", 1e3), (B747, "tail.root_chord", 1e-3),
    (T3, "geometry.l_t", 1e3), (UAV, "geometry.l_t", 1e-3), (T3, "geometry.l", 1e3),
    (T3_NO_LT, "geometry.l", 1e3), (B747, "geometry.l", 1e-3),
])
def test_a_key_off_by_a_thousand_is_one_line_naming_it(tmp_path, capsys, base, key, factor):
    plane = tmp_path / "plane.toml"
    plane.write_text(_edit(base, key, factor))
    assert main(["identify", str(tmp_path / "no-such.bin"), "--aircraft", str(plane)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "plane.toml" in err, err
    # the key named, and no other suspect: the key in every failed check and in none that passed
    assert f"key {key!r}" in err and "(or " not in err, err
    with pytest.raises(AircraftConfigError) as exc:
        Aircraft.from_toml(plane)
    assert exc.value.key == key
