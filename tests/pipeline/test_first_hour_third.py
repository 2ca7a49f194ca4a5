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
    """A tlog by pymavlink's own encoder whose clock starts 600 s after boot (tests/ingest/foreign_logs.py)."""
    from tests.ingest.foreign_logs import FLIGHTS, write_tlog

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
