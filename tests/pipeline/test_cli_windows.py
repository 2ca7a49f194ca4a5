"""Issue 12 item 5: maneuver windows by hand (--window, --windows FILE.csv) and --force, at the CLI."""

from __future__ import annotations

import json

import pandas as pd
import pytest
from indicial.pipeline.cli import main

from ..conftest import SAMPLES, one_line_exit_2

LOG = SAMPLES / "cruise_b.tlog"  # the manifest's inputs: 3211, doublet, multisine, chirp, 3211, doublet




@pytest.fixture(scope="module")
def inspected():
    """The inputs inspect finds in the log (s from its first sample), the independent source of the windows."""
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["inspect", str(LOG), "--json"]) == 0
    return json.loads(buf.getvalue())["maneuvers"]


def identify_json(argv, capsys):
    assert main(["identify", *map(str, argv), "--json", "--model", "steady"]) == 0
    return json.loads(capsys.readouterr().out)


def test_window_replaces_detection_and_is_classified(inspected, capsys):
    doublet = inspected[1]
    assert doublet["input"] == "doublet"
    win = f"{doublet['input_start_s']:.2f}:{doublet['input_end_s']:.2f}"
    doc = identify_json([LOG, "--window", win], capsys)
    (m,) = doc["maneuvers"]  # one window: detection's other five maneuvers are gone
    assert m["by_hand"] and m["input"] == "doublet" and m["warnings"] == []
    assert m["t_start_s"] < doublet["input_start_s"] < doublet["input_end_s"] < m["t_end_s"]
    detected = identify_json([LOG], capsys)
    assert len(detected["maneuvers"]) == 6 and not any(d["by_hand"] for d in detected["maneuvers"])
    same = next(d for d in detected["maneuvers"] if d["index"] == 1)
    # the same input by hand gives the same parameters within their error bars
    for k, p in m["models"]["steady"]["params"].items():
        assert abs(p["value"] - same["models"]["steady"]["params"][k]["value"]) < 3 * p["std_corrected"], k
    assert doc["settings_sha"] != detected["settings_sha"]


def test_windows_csv_by_file_name_with_label(inspected, tmp_path, capsys):
    a, c = inspected[0], inspected[3]
    csv = tmp_path / "w.csv"
    csv.write_text("log,t_start_s,t_end_s,label\n"
                   f"cruise_b.tlog,{a['input_start_s']:.2f},{a['input_end_s']:.2f},\n"
                   f"cruise_b.tlog,{c['input_start_s']:.2f},{c['input_end_s']:.2f},multisine\n")
    doc = identify_json([LOG, "--windows", csv], capsys)
    assert [m["input"] for m in doc["maneuvers"]] == ["3211", "multisine"]  # classified; labelled
    other = tmp_path / "w2.csv"
    other.write_text(csv.read_text().replace("multisine", "chirp"))
    assert identify_json([LOG, "--windows", other], capsys)["settings_sha"] != doc["settings_sha"]


@pytest.mark.parametrize("body, needles", [
    ("log,t_start_s,t_end_s,colour\ncruise_b.tlog,1,5,red\n", ["row 1", "unknown column 'colour'"]),
    ("log,t_start_s\ncruise_b.tlog,1\n", ["row 1", "no column 't_end_s'"]),
    ("log,t_start_s,t_end_s\ncruise_b.tlog,1,5\ncruise_b.tlog,ten,20\n", ["row 3", "'ten' is not a number"]),
    ("log,t_start_s,t_end_s\ncruise_b.tlog,8,5\n", ["row 2", "end 5 s must be after start 8 s"]),
    ("log,t_start_s,t_end_s\nother.tlog,1,5\n", ["row 2", "'other.tlog' is not among the logs given"]),
    ("log,t_start_s,t_end_s,label\ncruise_b.tlog,1,5,loop\n", ["row 2", "label 'loop'", "doublet"]),
    ("log,t_start_s,t_end_s\ncruise_b.tlog,1,5\ncruise_b.tlog,4,9\n", ["row 3", "overlaps"]),
    ("log,t_start_s,t_end_s\ncruise_b.tlog,80,500\n", ["row 2", "outside", "whose channels run 0.02-"]),
])
def test_bad_windows_csv_is_one_line_naming_file_and_row(body, needles, tmp_path, capsys):
    csv = tmp_path / "w.csv"
    csv.write_text(body)
    one_line_exit_2(["identify", LOG, "--windows", csv], capsys, str(csv), *needles)


def test_bad_window_option(tmp_path, capsys):
    one_line_exit_2(["identify", LOG, "--window", "3-8"], capsys, "--window 3-8", "START:END")
    one_line_exit_2(["identify", LOG, "--window", "90:120"], capsys, "--window 90:120", "outside", str(LOG))
    one_line_exit_2(["identify", LOG, SAMPLES / "cruise_c.ulg", "--window", "3:8"], capsys,
                    "--window 3:8", "single log", "--windows FILE.csv")
    one_line_exit_2(["diagnose", LOG, "--window=-1:8"], capsys, "--window -1:8", "before the log's first sample")


def test_force_keeps_a_rejected_window_with_its_reasons(tmp_path, capsys):
    # An input 0.5 s after the first sample: too little trim before it to pass vetting.
    plain = identify_json([LOG, "--window", "0.5:6"], capsys)
    assert plain["maneuvers"] == []
    out = tmp_path / "res.parquet"
    assert main(["identify", str(LOG), "--window", "0.5:6", "--force", "--model", "steady", "--json",
                 "--out", str(out)]) == 0
    (m,) = json.loads(capsys.readouterr().out)["maneuvers"]
    assert m["warnings"] and all(w.startswith("kept by force: ") for w in m["warnings"])
    assert "before the input" in m["warnings"][0]
    rows = pd.read_parquet(out)
    assert list(rows["warnings"]) == ["; ".join(m["warnings"])] and rows["by_hand"].all()
    assert main(["identify", str(LOG), "--window", "0.5:6", "--force", "--model", "steady"]) == 0
    assert "warning: kept by force: " in capsys.readouterr().out


def test_ensemble_windows_are_part_of_the_hash(inspected, tmp_path, capsys, monkeypatch):
    """A rerun with other windows into the same --out must not reuse the stored parts."""
    from indicial.pipeline import ensemble

    monkeypatch.setattr(ensemble, "render_report", lambda *a, **k: "<html></html>")  # figures: not tested here
    out = tmp_path / "ens"
    a, b = inspected[1], inspected[5]
    for m in (a, b):
        win = f"{m['input_start_s']:.2f}:{m['input_end_s']:.2f}"
        assert main(["ensemble", str(LOG), "--out", str(out), "--window", win, "--with", "CLq"]) == 0
        df = pd.read_parquet(out / "results.parquet")
        (start,) = set(df["t_start_s"])
        assert start < m["input_start_s"] < df["t_end_s"].iloc[0] and df["by_hand"].all()
    capsys.readouterr()
    one_line_exit_2(["ensemble", LOG, "--out", out, "--window", "95:130"], capsys, "--window 95:130", "outside")


def test_diagnose_takes_windows(inspected, tmp_path, capsys):
    csv = tmp_path / "w.csv"
    rows = [inspected[i] for i in (0, 3, 4)]
    csv.write_text("log,t_start_s,t_end_s\n" + "".join(
        f"{LOG},{m['input_start_s']:.2f},{m['input_end_s']:.2f}\n" for m in rows))
    assert main(["diagnose", str(LOG), "--windows", str(csv), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [m["input"] for m in doc["maneuvers"]] == ["3211", "chirp", "3211"]
