"""`indicial design`'s flights as the pipeline and the autopilots take them (issue 24 items 4-5): the
printed simulate command runs as printed (a preset, an aircraft file), every designed maneuver is
accepted by inspect, the parameter files' format and values round-trip, the firmware laws fly the
design's band and duration, and inspect --design compares."""

from __future__ import annotations

import json
import shlex
from dataclasses import replace
from importlib import resources

import numpy as np
import pytest
from indicial.ingest.signals import detect_maneuvers
from indicial.model import Aircraft, full_parameters
from indicial.model.inputs import ardupilot_chirp, ardupilot_frequency, px4_sweep
from indicial.model.timesim import time_response
from indicial.pipeline.autopilot_params import ardupilot_params, px4_params, read_params, write_design_params
from indicial.pipeline.cli.shell import main
from indicial.pipeline.design import chirp_band, compare_flown, design_flight
from indicial.pipeline.inspection import inspect_log


@pytest.fixture(scope="module")
def designed():
    ac = Aircraft.load("paper-table3")
    return ac, design_flight(ac, "downwash_lag", kinds=("chirp",))


def _run_printed(cmd: str) -> int:
    argv = shlex.split(cmd)
    assert argv[0] == "indicial"
    return main(argv[1:])


def test_the_printed_command_runs_and_every_designed_maneuver_is_accepted(designed, tmp_path, monkeypatch, capsys):
    ac, d = designed
    toml = tmp_path / "my plane.toml"  # an aircraft file written from the preset's TOML, a space in its path
    toml.write_text(resources.files("indicial.model.presets").joinpath("paper-table3.toml").read_text("utf-8"),
                    encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    for arg in ("paper-table3", str(toml)):
        dd = replace(d, aircraft_arg=arg)
        assert dd.simulate_args[:2] == ["--aircraft", arg]
        assert _run_printed(dd.simulate_command("designed.bin")) == 0
        found = inspect_log(tmp_path / "designed.bin", ac)
        assert len(found.maneuvers) == d.repeats
        assert all(m.accepted for m in found.maneuvers), [m.reason for m in found.maneuvers]
        (tmp_path / "designed.bin").unlink()
    assert 0.8 <= d.power <= 1.0 and d.to_dict(ac.elevator_throw_rad)["power"] == d.power


def test_parameter_files_round_trip(designed, tmp_path):
    ac, d = designed
    parm = tmp_path / "sid.parm"
    written = write_design_params(parm, d.input, ac, d.summary())
    lines = [x for x in parm.read_text().splitlines() if not x.startswith("#")]
    assert all(x.count(",") == 1 for x in lines) and lines[0] == "SID_AXIS,11"
    assert read_params(parm) == pytest.approx(written)
    assert written == ardupilot_params(d.input, ac.elevator_throw_rad)
    qgc = tmp_path / "at.params"
    written = write_design_params(qgc, d.input, ac, d.summary())
    text = qgc.read_text().splitlines()
    assert text[0].startswith("#") and "# Vehicle-Id Component-Id Name Value Type" in text
    rows = [x.split("\t") for x in text if not x.startswith("#")]
    assert all(len(r) == 5 and r[:2] == ["1", "1"] for r in rows)
    types = {r[2]: r[4] for r in rows}
    assert types["FW_AT_SYSID_TYPE"] == "6" and types["FW_AT_SYSID_F0"] == "9"
    assert read_params(qgc) == pytest.approx(written)
    assert written["FW_AT_SYSID_TYPE"] == 2 and written["FW_AT_SYSID_TIME"] == pytest.approx(d.input.duration_s)
    with pytest.raises(ValueError, match=r"\.parm"):
        write_design_params(tmp_path / "x.txt", d.input, ac, "")


def _flown(ac, x, dt):
    q = time_response(ac, full_parameters(ac, "steady"), x, dt).q
    return q


def test_the_firmware_chirps_fly_the_designed_band_and_duration(designed):
    ac, d = designed
    lo, hi = d.input.band_hz
    p = ardupilot_params(d.input, ac.elevator_throw_rad)
    dt = 0.02
    t = np.arange(0.0, 4.0 + p["SID_T_REC"] + 10.0, dt)
    amp = p["SID_MAGNITUDE"] * ac.elevator_throw_rad
    kw = dict(t_rec=p["SID_T_REC"], f_start=p["SID_F_START_HZ"], f_stop=p["SID_F_STOP_HZ"])
    x = ardupilot_chirp(t, 4.0, magnitude=amp, fade_in=p["SID_T_FADE_IN"], fade_out=p["SID_T_FADE_OUT"], **kw)
    dwell = 2.0 / lo
    f = ardupilot_frequency(np.array([0.0, dwell, p["SID_T_REC"]]), **kw)
    assert f == pytest.approx([lo, lo, hi], rel=1e-3)  # the sweep after the dwell is the design's
    assert p["SID_T_REC"] - dwell == pytest.approx(d.input.duration_s, abs=0.01)
    grid = _Grid(t, x)
    found = detect_maneuvers(t, x, _flown(ac, x, dt))
    assert len(found) == 1 and found[0].accepted, found
    assert compare_flown(d.to_dict(ac.elevator_throw_rad), found, grid) == ["matches the design"]
    q = px4_params(d.input, ac.elevator_throw_rad)
    law = "logarithmic" if q["FW_AT_SYSID_TYPE"] == 2 else "linear"
    y = px4_sweep(t, 4.0, duration=q["FW_AT_SYSID_TIME"], f0=q["FW_AT_SYSID_F0"], f1=q["FW_AT_SYSID_F1"],
                  amplitude=d.input.amplitude, law=law)
    sel = (t >= 4.0) & (t <= 4.0 + q["FW_AT_SYSID_TIME"])
    b0, b1 = chirp_band(t[sel], y[sel])
    assert abs(b0 - lo) <= 0.2 * lo and abs(b1 - hi) <= 0.2 * hi


class _Grid:
    def __init__(self, t, de):
        self.time_s, self._de = t, de

    def __getitem__(self, k):
        assert k == "de"
        return self._de


def test_inspect_design_says_what_differs(designed, tmp_path, capsys):
    ac, d = designed
    doc = tmp_path / "design.json"
    doc.write_text(json.dumps(d.to_dict(ac.elevator_throw_rad)))
    log = tmp_path / "other.tlog"
    assert main(["simulate", "--maneuver", "chirp", "--band", "0.2:1.0", "--duration", "20", "--amplitude", "1.0",
                 "--repeats", "1", "--format", "tlog", "--out", str(log)]) == 0
    capsys.readouterr()
    rc = main(["inspect", str(log), "--design", str(doc)])
    out = capsys.readouterr().out
    assert rc != 0 and "differs:" in out and "band" in out and "duration" in out and "amplitude" in out
