"""Issue 25, a new user's first hour (third round): verdicts that could not be tested say so and why,
outputs checked before the work, skipped files listed per folder, windows on the autopilot's clock."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest
from indicial.pipeline.cli import main
from indicial.pipeline.ensemble_stats import summarise

from ..conftest import SAMPLES, one_line_exit_2

A = SAMPLES / "cruise_a.bin"
NAN = re.compile(r"\bnan\b", re.I)


def rows(inputs, *, flagged=False, models=("steady",)):
    rng = np.random.default_rng(1)
    out = []
    for m in models:
        for i, kind in enumerate(inputs):
            out.append({"model": m, "input": kind, "airspeed_mps": 47.0, "log": "a.bin", "index": i,
                        "flagged": flagged, "Cmq_value": -18 + rng.normal(0, 0.3), "Cmq_std": 0.3,
                        "Cmq_std_corrected": 0.3})
    return pd.DataFrame(out)


# -- 2. a problem that cannot be tested reads "not tested: <reason>" -------------------------


def test_one_input_type_is_not_tested_not_not_found():
    v = summarise(rows(["doublet"] * 6), ["Cmq"])["verdicts"]
    p3 = v["3_input_dependence"]["steady"]
    assert p3["tested"] == [] and p3["not_tested"] == {"Cmq": "one input type (doublet n = 6)"}
    line = v["reading"][2]
    assert "steady: not tested: one input type (doublet n = 6)" in line and "not found" not in line, line
    assert "not found" in v["reading"][0]  # problem 1 was tested (six at one airspeed)


def test_every_fit_flagged_says_why_nothing_was_tested():
    v = summarise(rows(["doublet", "3211", "chirp"], flagged=True), ["Cmq"])["verdicts"]
    for line in v["reading"]:
        assert "steady: not tested: 0 usable fits of 3 (the others flagged; --keep-flagged keeps them)" in line, line
        assert not line.endswith(" - "), line


def test_one_usable_fit_is_not_tested():
    df = rows(["doublet", "3211"])
    df.loc[1, "flagged"] = True
    v = summarise(df, ["Cmq"])["verdicts"]
    assert "not tested: 1 usable fit of 2" in v["reading"][1]


def test_ensemble_of_one_log_reports_untestable_input_dependence(tmp_path, capsys):
    """cruise_a: one doublet pair and one each of 3211, chirp, multisine: problem 3 cannot be tested."""
    out = tmp_path / "ens"
    assert main(["ensemble", str(A), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    p3 = next(line for line in text.splitlines() if line.startswith("Problem 3"))
    assert "not tested: fewer than 2 input types with 2 or more estimates each" in p3 and "not found" not in p3, p3
    html = (out / "report.html").read_text()
    assert not NAN.search(html), NAN.search(html)
    assert "not tested" in html
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdicts"]["3_input_dependence"]["unsteady"]["not_tested"]["Cmq"].startswith("fewer than 2")


# -- 3. outputs checked before the work; one run at a time in an --out folder ------------------


@pytest.fixture
def unwritable(tmp_path):
    """A folder nobody may write in: chmod for a user, the immutable attribute for root (who ignores modes)."""
    import os
    import subprocess

    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() != 0:
        ro.chmod(0o555)
        yield ro
        ro.chmod(0o755)
        return
    if subprocess.run(["chattr", "+i", str(ro)], capture_output=True).returncode != 0:
        pytest.skip("running as root on a file system without chattr +i: no folder root cannot write in")
    try:
        yield ro
    finally:
        subprocess.run(["chattr", "-i", str(ro)], check=True)


def no_fitting(monkeypatch):
    from indicial.pipeline import diagnose, ensemble
    from indicial.pipeline.cli import identify

    def fit(*a, **k):
        raise AssertionError("fitted before the output was checked")

    monkeypatch.setattr(identify, "identify_log", fit)
    monkeypatch.setattr(ensemble, "run_batch", fit)
    monkeypatch.setattr(diagnose, "collect_items", fit)


@pytest.mark.parametrize("argv, needles", [
    (["identify", A, "--out", "{ro}/res.csv"], ("--out {ro}/res.csv", "cannot write there")),
    (["identify", A, "--out", "{ro}/sub/res.parquet"], ("--out {ro}/sub/res.parquet", "cannot write there")),
    (["ensemble", A, "--out", "{ro}/ens"], ("--out {ro}/ens", "cannot write there")),
    (["diagnose", A, "--out", "{ro}"], ("--out {ro}", "cannot write there")),
])
def test_unwritable_out_is_one_line_before_any_fit(argv, needles, unwritable, monkeypatch, capsys):
    no_fitting(monkeypatch)
    fill = [str(a).replace("{ro}", str(unwritable)) for a in argv]
    one_line_exit_2(fill, capsys, *(n.replace("{ro}", str(unwritable)) for n in needles))


@pytest.mark.parametrize("cmd", ["identify", "ensemble", "diagnose"])
def test_out_under_a_file_is_one_line_before_any_fit(cmd, tmp_path, monkeypatch, capsys):
    no_fitting(monkeypatch)
    (tmp_path / "afile").write_text("")
    out = tmp_path / "afile" / ("r.csv" if cmd == "identify" else "dir")
    one_line_exit_2([cmd, A, "--out", out], capsys, f"--out {out}", "afile is a file, not a folder")


def test_second_ensemble_into_the_same_out_is_refused(tmp_path, capsys):
    """Two real processes: the second run into the folder is refused while the first holds it."""
    import subprocess
    import sys
    import time

    out = tmp_path / "ens"
    first = subprocess.Popen([sys.executable, "-m", "indicial.pipeline.cli", "ensemble", str(A), "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lock = out / ".indicial.lock"
    try:
        deadline = time.monotonic() + 30
        while (not (lock.exists() and lock.read_text().strip()) and first.poll() is None
               and time.monotonic() < deadline):
            time.sleep(0.02)
        assert first.poll() is None, "the first run ended before the second started"
        one_line_exit_2(["ensemble", A, "--out", out], capsys, f"--out {out}",
                        f"another indicial run is writing there (pid {first.pid})")
    finally:
        _, err = first.communicate(timeout=120)
    assert first.returncode == 0, err
    assert not lock.exists() and (out / "summary.json").exists()
    assert main(["ensemble", str(A), "--out", str(out)]) == 0  # free again once the first has finished
    capsys.readouterr()


def test_diagnose_into_a_held_folder_is_refused(tmp_path, monkeypatch, capsys):
    from indicial.pipeline.outputs import hold

    no_fitting(monkeypatch)
    with hold(tmp_path / "dg"):
        one_line_exit_2(["diagnose", A, "--out", tmp_path / "dg"], capsys, "another indicial run is writing there")
    assert not (tmp_path / "dg").exists()  # made for the lock, left empty: removed


# -- 4. the files a folder holds that are not read: once per folder, on stderr and in --json ---------


@pytest.fixture
def mixed(tmp_path):
    import shutil

    d = tmp_path / "flights"
    (d / "sub").mkdir(parents=True)
    shutil.copy(A, d / "a.bin")
    shutil.copy(SAMPLES / "cruise_b.tlog", d / "b.tlog.bak")
    (d / "a.txt").write_text("a log renamed by hand, or not\n")
    (d / "notes.md").write_text("# notes\n")
    (d / "sub" / "README").write_text("x\n")
    (d / ".hidden").write_text("x\n")
    return d


@pytest.mark.parametrize("cmd", ["inspect", "identify"])
def test_skipped_files_are_listed_once_per_folder(cmd, mixed, capsys):
    assert main([cmd, str(mixed), "--json"]) == 0
    cap = capsys.readouterr()
    lines = [line for line in cap.err.splitlines() if ": skipped " in line]
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"indicial {cmd}: skipped 4 files in {mixed}: a.txt, b.tlog.bak, notes.md (not a log "
                               "format indicial reads by name: .bin, .tlog"), lines[0]
    assert "; sub/README (is not a DataFlash, tlog, ULog or MCAP log" in lines[0]
    doc = json.loads(cap.out)
    assert doc["skipped"][0] == {"folder": str(mixed), "files": ["a.txt", "b.tlog.bak", "notes.md"],
                                 "reason": doc["skipped"][0]["reason"]}
    assert doc["skipped"][1]["files"] == ["sub/README"]


def test_ensemble_summary_lists_the_skipped_files(mixed, tmp_path, capsys):
    assert main(["ensemble", str(mixed), "--out", str(tmp_path / "ens"), "--json"]) == 0
    cap = capsys.readouterr()
    assert sum("skipped 4 files in" in line for line in cap.err.splitlines()) == 1
    doc = json.loads(cap.out)
    assert [g["files"] for g in doc["skipped"]] == [["a.txt", "b.tlog.bak", "notes.md"], ["sub/README"]]
    assert json.loads((tmp_path / "ens" / "summary.json").read_text())["skipped"] == doc["skipped"]


def test_a_folder_of_logs_only_skips_nothing(tmp_path, capsys):
    import shutil

    shutil.copy(A, tmp_path / "a.bin")
    assert main(["inspect", str(tmp_path), "--json"]) == 0
    cap = capsys.readouterr()
    assert ": skipped " not in cap.err and json.loads(cap.out)["skipped"] == []


# -- 5. --clock log: windows on the autopilot's clock; inspect says where t = 0 is on it -------------


@pytest.fixture(scope="module")
def booted(tmp_path_factory):
    """A tlog by pymavlink's own encoder whose clock starts 600 s after boot (testbed/foreign_logs.py)."""
    from testbed.foreign_logs import FLIGHTS, write_tlog

    f = FLIGHTS["late_3211"]  # a 3-2-1-1 from 1.5 to 3.6 s after the first sample
    return write_tlog(tmp_path_factory.mktemp("clock") / "late.tlog", f.span_s, f.de_dev, seed=0)


def test_inspect_says_where_t0_is_on_the_log_clock(booted, capsys):
    assert main(["inspect", str(booted), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["log_clock"] == "time_boot_ms" and 600.0 <= doc["t0_log_s"] < 600.1
    assert main(["inspect", str(booted)]) == 0
    second = capsys.readouterr().out.splitlines()[1]
    assert second == (f"time: t = 0 is time_boot_ms {doc['t0_log_s'] * 1e3:.0f} ({doc['t0_log_s']:.3f} s on the log's "
                      "clock); --clock log takes --window/--windows times on that clock")


def estimates(argv, capsys):
    assert main([str(a) for a in argv] + ["--json", "--model", "steady"]) == 0
    doc = json.loads(capsys.readouterr().out)
    (m,) = doc["maneuvers"]
    return m["t_start_s"], {k: p["value"] for k, p in m["models"]["steady"]["params"].items()}


def test_a_window_on_the_log_clock_is_the_same_window(booted, capsys, tmp_path):
    assert main(["inspect", str(booted), "--json"]) == 0
    t0 = json.loads(capsys.readouterr().out)["t0_log_s"]
    a, b = 1.4937, 3.6113  # [s from the first sample]
    first = estimates(["identify", booted, "--window", f"{a}:{b}"], capsys)
    on_log = estimates(["identify", booted, "--window", f"{t0 + a!r}:{t0 + b!r}", "--clock", "log"], capsys)
    assert on_log[0] == pytest.approx(first[0], abs=1e-9)
    assert on_log[1] == pytest.approx(first[1], rel=1e-9)
    csv = tmp_path / "w.csv"
    csv.write_text(f"log,t_start_s,t_end_s\n{booted.name},{t0 + a!r},{t0 + b!r}\n")
    by_csv = estimates(["identify", booted, "--windows", csv, "--clock", "log"], capsys)
    assert by_csv[1] == pytest.approx(first[1], rel=1e-9)


def test_a_first_sample_window_given_as_log_clock_is_outside(booted, capsys):
    one_line_exit_2(["identify", booted, "--window", "1.5:3.6", "--clock", "log"], capsys,
                    "--window 1.5:3.6 (--clock log)", "lies outside", "on the log's own clock",
                    "its first sample is at 600.0")


# -- 6. the smaller items ---------------------------------------------------------------------


def test_record_short_of_two_seconds_never_reads_two(tmp_path, capsys):
    """A 3-2-1-1 2.02 s after the first sample has 1.98 s of record before it: not "only 2.0 s ... (normally 2 s)"."""
    from testbed.foreign_logs import DEG, fine_grid, pulses, write_tlog

    t = fine_grid(14.0)
    de = pulses(t, 2.02, [0.9, 0.6, 0.3, 0.3], [2.5 * DEG, -2.5 * DEG, 2.5 * DEG, -2.5 * DEG])
    log = write_tlog(tmp_path / "w.tlog", 14.0, de, seed=3)
    assert main(["inspect", str(log), "--json"]) == 0
    (m,) = json.loads(capsys.readouterr().out)["maneuvers"]
    (w,) = m["warnings"]
    assert re.fullmatch(r"only 1\.9\d s of record before the input, used as trim \(normally 2 s\)", w), w


def test_seconds_short_of_reads_below_the_need():
    from indicial.ingest.signals.vetting import seconds_short_of

    assert [seconds_short_of(x, n) for x, n in [(1.5, 2), (1.96, 2), (1.999, 2), (0.999, 1), (0.3, 1)]] == [
        "1.5", "1.96", "1.999", "0.999", "0.3"]


def test_a_reason_with_a_semicolon_in_its_parenthesis_stays_one():
    from indicial.ingest.signals.vetting import split_reasons
    from indicial.pipeline.ensemble_stats import flagged_fits

    why = "pitch rate not at trim before the input (|q - trim| up to 1.2 deg/s; quiet trim only the last 0.3 s)"
    assert split_reasons(f"{why}; bank 35 deg") == [why, "bank 35 deg"]
    assert split_reasons("") == []
    df = pd.DataFrame([{"log": "a.bin", "index": 0, "model": "steady", "flagged": True,
                        "flags": "residuals not white: alpha p 0.0002 < 0.001 (structure; the model misses)"}])
    assert flagged_fits(df, keep=False, min_fit_percent=50)["fits"][0]["flags"] == [
        "residuals not white: alpha p 0.0002 < 0.001 (structure; the model misses)"]


def test_forced_maneuver_keeps_each_reason_whole():
    from indicial.ingest.signals.maneuvers import Maneuver
    from indicial.pipeline.extract import _forced

    why = "pitch rate not at trim before the input (|q - trim| up to 1.2 deg/s; quiet trim only the last 0.3 s)"
    m = Maneuver(t_start_s=0.0, t_end_s=5.0, input="doublet", amplitude_rad=0.03, accepted=False,
                 reason=f"{why}; bank 35 deg")
    assert _forced(m, True)[1] == (f"kept by force: {why}", "kept by force: bank 35 deg")


def test_report_notes_say_the_warnings_and_every_models_flags():
    from types import SimpleNamespace

    from indicial.pipeline.report_logs import log_rows
    from indicial.pipeline.settings import Settings

    outcome = SimpleNamespace(path="/x/a.bin", ok=True, reason="", partial=False, rejected=(),
                              warnings=("alpha is AOA.AOA (autopilot estimate)",))
    batch = SimpleNamespace(outcomes=[outcome], duplicates=())
    df = pd.DataFrame([{"log": "a.bin", "model": m, "flagged": m == "steady" and i == 0, "format": "dataflash",
                        "airspeed_mps": 47.0, "fit_alpha_pct": 95.0, "fit_q_pct": 98.0, "filled_fraction": 0.0,
                        "index": i} for m in ("steady", "unsteady") for i in range(2)])
    (row,) = log_rows(df, batch, Settings())
    assert row.notes == "1 flagged fit (steady 1); warning: alpha is AOA.AOA (autopilot estimate)", row.notes


def test_a_log_name_the_font_lacks_draws_without_warnings():
    """filterwarnings=error: one "Glyph ... missing from font" warning would fail this test."""
    from indicial.pipeline import plots

    fig, ax = plots._plt().subplots()
    fig.suptitle("飞行日志.bin maneuver 0 ± α")
    ax.set_title("полёт 😀")
    assert plots._png(fig)[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv, needles", [
    (["identify", A, "--band", "-1:2"], ("--band -1:2", "allowed 0 < LO < HI")),
    (["identify", A, "--window", "-2:5"], ("--window -2:5", "before the log's first sample")),
    (["simulate", "--maneuver", "3211", "--format", "bin", "--out", "{tmp}/s.bin", "--seed", "-1"],
     ("--seed -1", "a whole number >= 0")),
])
def test_values_that_start_with_a_dash_get_their_own_message(argv, needles, tmp_path, capsys):
    one_line_exit_2([str(a).replace("{tmp}", str(tmp_path)) for a in argv], capsys, *needles)


def test_band_limit_is_a_quarter_of_the_rate(capsys):
    one_line_exit_2(["identify", SAMPLES / "cruise_b.tlog", "--band", "0.2:3"], capsys,
                    "HI must be at most 2.5 Hz for", "(2.63 Hz with the 5% a stream's rate may fall short)",
                    "alpha is sampled at 10 Hz")


def test_once_twice_and_one_sample():
    from indicial.pipeline.usable import _times

    assert [_times(n) for n in (1, 2, 3)] == ["once", "twice", "3 times"]


def test_inspect_says_one_sample(capsys):
    assert main(["inspect", str(A)]) == 0
    mode = next(line for line in capsys.readouterr().out.splitlines() if line.strip().startswith("MODE"))
    assert mode.endswith(" 1 sample"), mode


def test_progress_of_one_log_says_log(capsys):
    from types import SimpleNamespace

    from indicial.pipeline.cli.progress import Progress

    p = Progress(1)
    p.tty = True
    p.update(SimpleNamespace(path="a.bin", skipped=False, ok=True, reason="", usage_error=False))
    assert "1/1 log," in capsys.readouterr().err


def test_fitted_clq_is_shown_beside_the_geometry(capsys):
    from indicial.model import Aircraft

    assert main(["identify", str(A), "--with", "CLq", "--model", "steady"]) == 0
    out = capsys.readouterr().out
    predicted = Aircraft.preset("paper-table3").predicted_CLq
    assert re.search(rf"CLq +-?[0-9.]+ ±[0-9.]+ \(geometry {predicted:.3f}\)", out), out


def test_a_parameter_held_at_its_physical_limit_says_so_where_it_is_printed(capsys):
    """identify's text marks each parameter the fit holds at its physical limit (the JSON's ``at_limit``: a
    delay or CLq that the data put at 0), and says once what that means; nothing else is marked."""
    from indicial.pipeline.cli.identify import AT_LIMIT, AT_LIMIT_NOTE

    log = SAMPLES / "cruise_b.tlog"  # the accelerometer frees CLq, which the paper's aircraft has at 0
    assert main(["identify", str(log), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    held = [(i, mod, tuple(r["at_limit"])) for i, m in enumerate(doc["maneuvers"]) for mod, r in m["models"].items()]
    assert any(h for _, _, h in held), held
    assert main(["identify", str(log)]) == 0
    out = capsys.readouterr().out
    assert out.count(AT_LIMIT_NOTE) == 1
    rows = [line for line in out.splitlines() if re.match(r"\s+(steady|unsteady)\s+CLa_t", line)]
    assert len(rows) == len(held)
    for line, (_, _, names) in zip(rows, held):
        marked = set(re.findall(rf"(\w+) +-?[0-9.]+ ±[0-9.]+(?: \(geometry [0-9.]+\))? {AT_LIMIT}", line))
        assert marked == set(names), (line, names)


def test_glossary_in_identify_help_and_the_report(tmp_path, capsys):
    assert main(["identify", "--help"]) == 0
    text = capsys.readouterr().out
    for p in ("CLa_t [per rad]", "Cmq [per rad]: pitch damping", "Cmde [per rad]: elevator control power",
              "CLde [per rad]: elevator lift"):
        assert p in text, p
    assert main(["ensemble", str(A), "--out", str(tmp_path / "e")]) == 0
    html = (tmp_path / "e" / "report.html").read_text()
    assert "<li>Cmq [per rad]: pitch damping" in html
    capsys.readouterr()


def test_ensemble_with_no_maneuver_names_no_report(tmp_path, capsys):
    """It said "report: DIR/report.html" and wrote none."""
    from testbed.foreign_logs import fine_grid, write_tlog

    t = fine_grid(20.0)
    log = write_tlog(tmp_path / "quiet.tlog", 20.0, np.zeros_like(t), seed=1)  # trim only: no maneuver
    out = tmp_path / "ens"
    assert main(["ensemble", str(log), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"1 log, 0 maneuvers; no report (no maneuver to report on); summary: {out / 'summary.json'}" in err, err
    assert "report.html" not in err and not (out / "report.html").exists()


@pytest.mark.parametrize("argv, needles", [
    (["identify"], ("indicial identify: the following arguments are required: log", "--help")),
    (["identify", A, "--model", "stedy"], ("argument --model: invalid choice: 'stedy'", "'steady'")),
    (["simulate", "--maneuver", "dublet", "--format", "bin", "--out", "x.bin"], ("--maneuver", "'dublet'")),
])
def test_argparse_errors_are_one_line(argv, needles, capsys):
    """They printed the whole usage block before the error."""
    err = one_line_exit_2(argv, capsys, *needles)
    assert "usage:" not in err


def test_reproduce_says_when_the_paper_shows_no_shift(capsys):
    """Table 4's Cmde: the paper's 'omitted' value is the truth, ours moves 1.7 %: not "same as paper"."""
    from indicial.pipeline.reproduce import shift_direction

    assert shift_direction(-2.93, -2.93, -2.879) == "paper: no shift; ours +1.7 %"
    assert shift_direction(-2.93, -2.93, -2.931) == "no shift, as paper"
    assert shift_direction(2.98, 2.68, 2.669) == "same as paper"
    assert shift_direction(2.98, 2.68, 3.2) == "OPPOSITE to paper"
    assert main(["reproduce", "table4"]) == 0
    out = capsys.readouterr().out
    assert "Cmde   -2.930 |     -2.930     -2.879" in out and "paper: no shift; ours +1.7 %" in out
    assert "units: every parameter per rad" in out


def test_every_option_has_help_and_inspect_offers_no_fit_options():
    import argparse

    from indicial.pipeline.cli.shell import build_parser

    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    missing = [(name, a.option_strings or a.dest) for name, sp in sub.choices.items() for a in sp._actions
               if not a.help]
    assert missing == []
    inspect_options = {o for a in sub.choices["inspect"]._actions for o in a.option_strings}
    assert "--with" not in inspect_options and "--json" in inspect_options


def test_the_ratio_chart_of_an_ensemble_without_ratios_says_so(recwarn):
    """An ensemble of one usable fit (the MD11's fleet logs, whose doublet and chirp are rejected) has no
    ensemble std: the report's ratio chart says why it is empty (as seen in the figure), and draws no legend
    without entries (matplotlib's warning, which the CLI printed on stderr)."""
    import matplotlib

    matplotlib.use("Agg")
    from indicial.pipeline import plots

    png = plots.ratio_chart({"Cmq": {}, "Cmde": {}})
    assert png.startswith(b"\x89PNG")
    assert not [w for w in recwarn if "legend" in str(w.message)], [str(w.message) for w in recwarn]
