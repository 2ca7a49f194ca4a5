"""Issue 18, a new user's first hour: every value checked with one line and exit 2, output
paths confined, duplicates and partial logs said, small missing pieces present."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from indicial.pipeline.cli import main

from ..conftest import ROOT, one_line_exit_2

PRESET = ROOT / "model" / "presets" / "paper-table3.toml"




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
    # issue 25: the README's options = { encoding = "json" } on a .bin was a TypeError (exit 1)
    ('[[log]]\nfile = "a.bin"\nmaneuvers = ["doublet"]\noptions = { encoding = "json" }\n',
     ("options.encoding", "dataflash writer", "aoa, ekf, wind_ned")),
    ('[[log]]\nfile = "a.mcap"\nmaneuvers = ["doublet"]\noptions = { encodng = "json" }\n',
     ("options.encodng", "mcap writer", "encoding")),
    ('[[log]]\nfile = "a.tlog"\nmaneuvers = ["doublet"]\noptions = { aoa = 1 }\n',
     ("options.aoa = 1", "true or false")),
    ('[[log]]\nfile = "a.txt"\nmaneuvers = ["doublet"]\n', ("file = 'a.txt'", ".bin, .tlog, .ulg, .mcap")),
])
def test_bad_campaign_file(body, needles, tmp_path, capsys):
    camp = tmp_path / "c.toml"
    camp.write_text(body)
    one_line_exit_2(["campaign", camp, "--out", tmp_path / "out"], capsys, "c.toml", *needles)
    assert not (tmp_path / "out").exists()


def test_bad_writer_option_value_names_the_file(tmp_path, capsys):
    camp = tmp_path / "c.toml"
    camp.write_text('[[log]]\nfile = "a.mcap"\nmaneuvers = ["doublet"]\noptions = { encoding = "xml" }\n')
    one_line_exit_2(["campaign", camp, "--out", tmp_path / "out"], capsys, "a.mcap", "encoding='xml'", "ros2")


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


# -- 3. duplicates counted once; partial logs marked and never the typical maneuver ---------


def truncated_copy(src, dst, fraction=0.7):
    data = src.read_bytes()
    dst.write_bytes(data[:int(len(data) * fraction) + 3])  # cut inside a record
    return dst


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("dups")
    src = ROOT / "sample_logs" / "cruise_b.tlog"
    (d / "a.tlog").write_bytes(src.read_bytes())
    (d / "b_copy.tlog").write_bytes(src.read_bytes())
    truncated_copy(src, d / "c_trunc.tlog")
    return d


def test_ensemble_counts_a_duplicate_once_and_marks_partial(campaign_dir, tmp_path, capsys):
    import pandas as pd

    assert main(["ensemble", str(campaign_dir), "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "summary.json").read_text())
    a, b, c = (str(campaign_dir / n) for n in ("a.tlog", "b_copy.tlog", "c_trunc.tlog"))
    assert summary["duplicates"] == [{"log": b, "duplicate_of": a}]
    assert summary["partial_logs"] == [c]
    assert summary["n_logs"] == 2
    df = pd.read_parquet(tmp_path / "results.parquet")
    assert set(df["log"]) == {"a.tlog", "c_trunc.tlog"}  # the copy is not identified again
    n_whole = int(((df["log"] == "a.tlog") & (df["model"] == "steady")).sum())
    n_part = int(((df["log"] == "c_trunc.tlog") & (df["model"] == "steady")).sum())
    assert summary["n_maneuvers"] == n_whole + n_part and 0 < n_part < n_whole
    assert df.groupby("log")["partial"].agg(set).to_dict() == {"a.tlog": {False}, "c_trunc.tlog": {True}}
    for p, per_model in summary["parameters"].items():
        assert all(s["n"] == n_whole + n_part for s in per_model.values()), p
    assert summary["typical_maneuver"]["log"] == "a.tlog"
    assert f"duplicate: {b} has the same content as {a}" in err and f"partial: {c}" in err
    html = (tmp_path / "report.html").read_text()
    assert f"{b}: duplicate of {a}" in html and f"{c}: partial" in html


def test_a_partial_log_is_never_the_typical_maneuver(campaign_dir, tmp_path, capsys):
    assert main(["ensemble", str(campaign_dir / "c_trunc.tlog"), "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["n_maneuvers"] > 0 and summary["typical_maneuver"] is None
    assert (tmp_path / "report.html").exists()


def test_identify_reports_duplicate_and_partial(campaign_dir, tmp_path, capsys):
    assert main(["identify", str(campaign_dir), "--json"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    a, b, c = (str(campaign_dir / n) for n in ("a.tlog", "b_copy.tlog", "c_trunc.tlog"))
    assert doc["duplicates"] == [{"log": b, "duplicate_of": a}]
    assert {m["log"] for m in doc["maneuvers"]} == {a, c}
    assert {m["log"]: m["partial"] for m in doc["maneuvers"]} == {a: False, c: True}
    assert f"{b}: duplicate of {a}" in cap.err and f"{c}: partial" in cap.err


# -- 4. small missing pieces ----------------------------------------------------------------


def test_version(capsys):
    from indicial import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"indicial {__version__}"


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_identify_out_format_by_suffix(suffix, tmp_path, capsys):
    import pandas as pd

    out = tmp_path / f"res{suffix}"
    assert main(["identify", str(ROOT / "sample_logs" / "cruise_b.tlog"), "--out", str(out)]) == 0
    head = out.read_bytes()[:4]
    assert (head == b"PAR1") == (suffix == ".parquet")
    df = pd.read_csv(out) if suffix == ".csv" else pd.read_parquet(out)
    assert {"CLa_t_value", "CLa_t_std_corrected", "partial", "on_bound", "converged"} <= set(df.columns)
    assert len(df) == 2 * len(set(df["index"]))  # every maneuver, both models


def test_identify_out_refused_before_any_work(tmp_path, capsys):
    log = str(ROOT / "sample_logs" / "cruise_b.tlog")
    one_line_exit_2(["identify", log, "--out", tmp_path], capsys, "--out", "is a folder")
    one_line_exit_2(["identify", log, "--out", tmp_path / "res.xlsx"], capsys, "--out", ".parquet, .csv")
    assert not any(tmp_path.iterdir())


def test_identify_empty_folder_is_exit_2(tmp_path, capsys):
    one_line_exit_2(["identify", tmp_path], capsys, "no log files", str(tmp_path))


def test_identify_text_labels_the_std_and_flags_bounds(tmp_path, capsys):
    settings = tmp_path / "s.toml"
    # Cmq held to a box that excludes its value (about -20 per rad) ends every fit on that bound.
    settings.write_text("[estimator.bounds]\nCmq = [-5.0, 5.0]\n")
    assert main(["identify", str(ROOT / "sample_logs" / "cruise_b.tlog"), "--settings", str(settings),
                 "--model", "steady"]) == 0
    out = capsys.readouterr().out
    assert "± corrected std" in out
    fit_lines = [ln for ln in out.splitlines() if ln.strip().startswith("steady")]
    assert fit_lines and all("ON A BOUND: Cmq" in ln for ln in fit_lines)


def test_piping_into_head_is_quiet():
    cmd = f"{sys.executable} -m indicial.pipeline.cli identify sample_logs/cruise_b.tlog sample_logs/cruise_b.tlog " \
          "sample_logs/cruise_c.ulg | head -1"
    r = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], cwd=ROOT, capture_output=True, text=True)
    assert "Traceback" not in r.stderr and "Broken pipe" not in r.stderr and "BrokenPipe" not in r.stderr
    assert r.returncode == 0 and r.stdout.count("\n") == 1


def test_python_warnings_are_one_clean_line(campaign_dir, capsys):
    assert main(["inspect", str(campaign_dir / "c_trunc.tlog")]) == 0
    err = capsys.readouterr().err
    assert err.strip(), "the truncation is said"
    for line in err.strip().splitlines():
        assert line.startswith("indicial inspect: warning: "), line
        assert ".py:" not in line and "UserWarning" not in line


def test_log_whose_alpha_is_all_nan_is_exit_2(tmp_path, capsys):
    import dataclasses

    import numpy as np
    from indicial.model import Aircraft, FlightPlan, full_parameters, simulate_flight
    from indicial.synth.flights import designs_for, to_flight
    from indicial.synth.writers import write_log

    ac = Aircraft.load("paper-table3")
    plan = FlightPlan(designs=(designs_for(ac, "doublet", np.random.default_rng(1)),), sigma_w=0.5, quiet_s=5.0)
    flight = to_flight(ac, simulate_flight(ac, plan, full_parameters(ac, "steady"), seed=1), seed=1,
                       sysid_chirps=False)
    flight = dataclasses.replace(flight, channels={**flight.channels,
                                                   "alpha": np.full_like(flight.channels["alpha"], np.nan)})
    log = tmp_path / "nan_alpha.ulg"
    write_log(flight, log, "ulog")
    one_line_exit_2(["identify", log], capsys, "nan_alpha.ulg", "alpha", "usable")


# -- interrupted runs: one line, exit 130, and the previous output set or the new one -------


def test_interrupt_during_the_report_keeps_the_previous_set(campaign_dir, tmp_path, capsys, monkeypatch):
    from indicial.pipeline import ensemble

    assert main(["ensemble", str(campaign_dir / "a.tlog"), "--out", str(tmp_path)]) == 0
    names = ("results.parquet", "summary.json", "report.html")
    before = {n: (tmp_path / n).read_bytes() for n in names}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(ensemble, "render_report", interrupted)
    capsys.readouterr()
    assert main(["ensemble", str(campaign_dir), "--out", str(tmp_path)]) == 130  # more logs: a different set
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("indicial ensemble: interrupted;") and "parts" in err
    assert {n: (tmp_path / n).read_bytes() for n in names} == before
    assert not list(tmp_path.glob(".staging-*"))
    monkeypatch.undo()
    assert main(["ensemble", str(campaign_dir), "--out", str(tmp_path)]) == 0
    after = {n: (tmp_path / n).read_bytes() for n in names}
    assert all(after[n] != before[n] for n in names)
    assert json.loads(after["summary.json"])["partial_logs"]


def test_interrupt_says_finished_work_is_kept_only_where_it_is(capsys, monkeypatch):
    from indicial.pipeline.cli import identify

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(identify, "identify_log", interrupted)
    assert main(["identify", str(ROOT / "sample_logs" / "cruise_b.tlog")]) == 130
    assert capsys.readouterr().err.strip() == "indicial identify: interrupted"


def test_ctrl_c_at_start_up_is_one_line():
    import signal
    import time

    # A terminal's Ctrl-C reaches a process whose SIGINT is at its default; a shell that ran the suite as a
    # background job would have left it ignored, and the child would never see the signal.
    proc = subprocess.Popen([sys.executable, "-m", "indicial.pipeline.cli", "identify", "sample_logs/cruise_b.tlog"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(0.4)  # inside the imports of numpy, scipy and pandas (about 1.3 s), or just after
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    # 130, or ended by SIGINT itself (-2): seen once on a fresh clone, the one line printed and the
    # process then ended by the signal (CPython can re-deliver an interrupt it took during its own
    # start-up); a shell shows both as $? = 130.
    assert proc.returncode in (130, -signal.SIGINT), (proc.returncode, err)
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("indicial")
    assert "interrupted" in err and "finished work is kept" not in err


def test_ensemble_json_and_jobs_range(campaign_dir, tmp_path, capsys):
    one_line_exit_2(["ensemble", campaign_dir, "--out", tmp_path / "o", "--jobs", "0"], capsys, "--jobs 0", "1-256")
    (tmp_path / "file").write_text("x")
    one_line_exit_2(["ensemble", campaign_dir, "--out", tmp_path / "file"], capsys, "--out", "is a file")
    assert main(["ensemble", str(campaign_dir / "a.tlog"), "--out", str(tmp_path / "o"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)  # one document and nothing else
    # stdout is strict JSON (issue 25): summary.json's NaN (a test on too few inputs) is null there
    assert doc == json.loads((tmp_path / "o" / "summary.json").read_text(), parse_constant=lambda c: None)
