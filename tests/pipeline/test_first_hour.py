"""Issue 18, a new user's first hour: every value checked with one line and exit 2, output
paths confined, duplicates and partial logs said, small missing pieces present."""

from __future__ import annotations

import pytest
from indicial.pipeline.cli import main

from ..conftest import ROOT

PRESET = ROOT / "model" / "presets" / "paper-table3.toml"


def one_line_exit_2(argv, capsys, *needles):
    """Run the CLI: exit 2, a single stderr line with every needle, no traceback; returns the line."""
    assert main([str(a) for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err and "internal error" not in err, err
    for n in needles:
        assert n in err, (n, err)
    return err


# -- 1. campaign files cannot write outside --out ------------------------------------------


@pytest.mark.parametrize("name", ["../../escape.bin", "sub/../../escape.bin", "ABS/escape.bin"])
def test_campaign_file_cannot_escape_out(name, tmp_path, capsys):
    name = name.replace("ABS", str(tmp_path))
    camp = tmp_path / "c.toml"
    camp.write_text(f'[[log]]\nfile = "{name}"\nmaneuvers = ["doublet"]\n')
    out = tmp_path / "a" / "b" / "out"
    err = one_line_exit_2(["campaign", camp, "--out", out], capsys, "c.toml", "file", repr(name))
    assert "--out" in err
    assert not (tmp_path / "escape.bin").exists() and not (tmp_path / "a" / "escape.bin").exists()
    assert not out.exists()


def test_campaign_file_through_a_symlink_out_of_out_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / "link").symlink_to(elsewhere)
    camp = tmp_path / "c.toml"
    camp.write_text('[[log]]\nfile = "link/x.bin"\nmaneuvers = ["doublet"]\n')
    one_line_exit_2(["campaign", camp, "--out", out], capsys, "c.toml", "file", "outside --out")
    assert not any(elsewhere.iterdir())


# -- 2. bad values: exit 2, one line naming the option or key, the value and what is allowed --


@pytest.mark.parametrize("body, needles", [
    ("this is [not toml\n", ("not a TOML campaign file",)),
    ('[[log]]\nfile = "a.bin"\nmaneuvers = ["dublet"]\n', ("maneuvers", "'dublet'", "doublet, 3211")),
    ('[[log]]\nfile = "a.bin"\nmaneuvers = ["doublet"]\neffects = { input_dealy = 0.04 }\n',
     ("effects.input_dealy", "unknown effect", "input_delay")),
    ('[[log]]\nfile = "a.bin"\nmaneuvers = ["doublet"]\neffects = { input_delay = -0.05 }\n',
     ("effects.input_delay", "-0.05", "[0, 0.5] s")),
    ('[[log]]\nfile = "a.bin"\nmaneuvers = ["doublet"]\nsigma_w = 50\n', ("sigma_w", "50", "[0, 10] m/s")),
    ('[[log]]\nfile = "a.bin"\nmaneuver = ["doublet"]\n', ("unknown key 'maneuver'", "maneuvers")),
])
def test_bad_campaign_file(body, needles, tmp_path, capsys):
    camp = tmp_path / "c.toml"
    camp.write_text(body)
    one_line_exit_2(["campaign", camp, "--out", tmp_path / "out"], capsys, "c.toml", *needles)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("extra, needles", [
    (["--repeats", "100000"], ("--repeats 100000", "at most 200", "GB", "minutes")),
    (["--repeats", "0"], ("--repeats 0", "at least 1")),
    (["--turbulence", "50"], ("--turbulence 50", "[0, 10] m/s")),
    (["--turbulence", "nan"], ("--turbulence nan", "[0, 10] m/s")),
    (["--effect", "input_delay=-0.05"], ("--effect", "input_delay=-0.05", "[0, 0.5] s")),
    (["--effect", "vane_offset=1000"], ("--effect", "vane_offset=1000", "[-5, 5] m")),
    (["--effect", "unsteady=nan"], ("--effect", "unsteady=nan",)),
    (["--effect", "unsteady=inf"], ("--effect", "unsteady=inf",)),
    (["--effect", "unsteady=1", "--effect", "unsteady=0.5"], ("unsteady", "twice")),
])
def test_simulate_values_are_range_checked(extra, needles, tmp_path, capsys):
    out = tmp_path / "s.bin"
    one_line_exit_2(["simulate", "--maneuver", "doublet", "--format", "bin", "--out", out, *extra], capsys, *needles)
    assert not out.exists()


def test_simulate_out_folder_is_refused(tmp_path, capsys):
    one_line_exit_2(["simulate", "--maneuver", "doublet", "--format", "bin", "--out", tmp_path], capsys,
                    str(tmp_path), "is a folder")
    assert not tmp_path.with_suffix(".bin").exists() and not any(tmp_path.iterdir())


@pytest.mark.parametrize("value", ["0", "-5", "720", "nan"])
def test_throw_deg_out_of_range(value, tmp_path, capsys):
    plane = tmp_path / "plane.toml"
    text = PRESET.read_text()
    assert "throw_deg = 25.0" in text
    plane.write_text(text.replace("throw_deg = 25.0", f"throw_deg = {value}"))
    needles = ("plane.toml", "elevator.throw_deg") + (() if value == "nan" else (value, "(0, 60] deg"))
    one_line_exit_2(["inspect", ROOT / "sample_logs" / "cruise_b.tlog", "--aircraft", plane], capsys, *needles)


def test_aircraft_messages_name_keys_not_internals(tmp_path, capsys):
    plane = tmp_path / "plane.toml"
    text = PRESET.read_text()
    assert "\nrho = " in text
    plane.write_text("\n".join("rho = -1.0" if ln.startswith("rho = ") else ln for ln in text.splitlines()))
    err = one_line_exit_2(["inspect", ROOT / "sample_logs" / "cruise_b.tlog", "--aircraft", plane], capsys,
                          "flight.rho", "-1.0", "kg/m^3")
    assert "self." not in err


def test_misspelled_preset_lists_presets(capsys):
    err = one_line_exit_2(["inspect", ROOT / "sample_logs" / "cruise_b.tlog", "--aircraft", "paper-tabel3"], capsys,
                          "paper-tabel3", "paper-table1", "paper-table3")
    assert "'-'" not in err


def test_aircraft_folder_is_one_readable_line(tmp_path, capsys):
    err = one_line_exit_2(["inspect", ROOT / "sample_logs" / "cruise_b.tlog", "--aircraft", tmp_path], capsys,
                          str(tmp_path), "is a folder", "paper-table3")
    assert "Errno" not in err
