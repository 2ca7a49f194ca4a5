"""Issue 18 items 3 and 6 at the CLI: --free/--fix/--band, flagged fits and --keep-flagged, inspect of
folders, simulate --encoding, progress, extensionless logs in folders, topic maps naming absent topics."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest
from indicial.model import Aircraft
from indicial.model.response import PARAMETERS
from indicial.pipeline.cli import main
from indicial.synth.campaign import LogSpec, simulate_log

from ..conftest import SAMPLES, one_line_exit_2

LOG = SAMPLES / "cruise_b.tlog"




def identify_json(argv, capsys):
    assert main(["identify", *map(str, argv), "--json", "--model", "steady"]) == 0
    return json.loads(capsys.readouterr().out)


# -- --free, --fix, --band ------------------------------------------------------------------


def test_free_fix_and_band_reach_the_fit(capsys, tmp_path):
    base = identify_json([LOG], capsys)
    doc = identify_json([LOG, "--free", "CLa_t,Cmq", "--free", "Cmde", "--band", "0.3:1.5"], capsys)
    for m in doc["maneuvers"]:
        # --free names the aerodynamic parameters; the timing (tau_de) is estimated beside them unless
        # fixed, and CLq where the fit has the accelerometer's nz ([estimator] lift_terms)
        fit = m["models"]["steady"]
        assert set(fit["params"]) == {"CLa_t", "Cmq", "Cmde", "tau_de"} | ({"CLq"} if "nz" in fit["outputs"] else set())
        lo, hi = m["band_hz"]
        assert 0.3 <= lo < hi <= 1.5
    assert doc["settings_sha"] != base["settings_sha"]
    # A value fixed where the free fit put it gives the free fit back; fixed far from it the fit
    # matches the measurements worse: the value reached the fit.
    chirp = "--window", "50:64"
    free = identify_json([LOG, *chirp], capsys)["maneuvers"][0]["models"]["steady"]
    c = free["params"]["CLde"]["value"]
    at_own = identify_json([LOG, *chirp, "--fix", f"CLde={c!r}"], capsys)["maneuvers"][0]["models"]["steady"]
    assert "CLde" not in at_own["params"]
    for k, p in at_own["params"].items():
        assert p["value"] == pytest.approx(free["params"][k]["value"], rel=1e-3), k
    out = tmp_path / "fix.csv"
    assert main(["identify", str(LOG), *chirp, "--fix", "CLde=8", "--model", "steady", "--out", str(out)]) == 0
    far = pd.read_csv(out)
    assert "CLde_value" not in far
    assert far["fit_alpha_pct"].iloc[0] < free["fit_percent"]["alpha"] - 1
    assert far["fit_q_pct"].iloc[0] < free["fit_percent"]["q"]


@pytest.mark.parametrize("argv, needles", [
    (["--free", "CLa_t,Cmx"], ["--free CLa_t,Cmx", "unknown parameter Cmx", "allowed:", *PARAMETERS]),
    (["--fix", "Cmq"], ["--fix Cmq", "NAME=VALUE", "CLa_t"]),
    (["--fix", "Cmq=fast"], ["--fix Cmq=fast", "'fast' is not a number", "per rad"]),
    (["--fix", "Cmq=50"], ["--fix Cmq=50", "allowed -200 to 20", "bounds of Cmq"]),
    (["--fix", "Cmq=nan"], ["--fix Cmq=nan", "allowed"]),
    (["--fix", "Cmq=-20", "--fix", "Cmq=-21"], ["Cmq is given twice"]),
    (["--free", "Cmq", "--fix", "Cmq=-20"], ["--fix Cmq", "nothing would be left free"]),
    (["--band", "2:1"], ["--band 2:1", "0 < LO < HI"]),
    (["--band", "0:1"], ["--band 0:1", "0 < LO < HI"]),
    (["--band", "low:high"], ["--band low:high", "LO:HI in Hz"]),
    # The same rule as a log too slow for the default band: the rate >= 4 x the band's top (5 % slack).
    (["--band", "0.2:3"], ["--band 0.2:3", "at most 2.5 Hz", "alpha is sampled at 10 Hz", "cruise_b.tlog"]),
])
def test_fit_options_are_range_checked(argv, needles, capsys):
    one_line_exit_2(["identify", LOG, *argv], capsys, *needles)


def test_fit_options_on_ensemble_and_diagnose(tmp_path, capsys):
    one_line_exit_2(["ensemble", LOG, "--out", tmp_path, "--band", "0.2:3"], capsys, "--band 0.2:3", "at most")
    one_line_exit_2(["diagnose", LOG, "--fix", "tau_de=0.01"], capsys, "--fix tau_de=0.01", "nominal", "Cmq")
    one_line_exit_2(["diagnose", LOG, "--free", "nope"], capsys, "--free nope", "allowed:")


# -- flagged fits ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def rough_batch(tmp_path_factory):
    """A calm log and a very rough one (severe turbulence, 8 m/s RMS): the rough log's fits are flagged."""
    d = tmp_path_factory.mktemp("rough")
    ac = Aircraft.preset("paper-table3")
    simulate_log(ac, LogSpec(file="good.tlog", maneuvers=("doublet", "3211"), sigma_w=0.1, seed=2), d)
    simulate_log(ac, LogSpec(file="rough.tlog", maneuvers=("doublet", "doublet"), sigma_w=8.0, seed=3), d)
    (d / "steady.toml").write_text('[estimator]\nmodels = ["steady"]\n')  # one model keeps the runs short
    return d


def test_identify_flags_poor_fits_in_text_and_json(rough_batch, capsys):
    doc = identify_json([rough_batch / "rough.tlog"], capsys)
    fits = [m["models"]["steady"] for m in doc["maneuvers"]]
    assert fits and all(f["flagged"] for f in fits)
    for f in fits:  # every flag is true of the fit itself
        low = [k for k, v in f["fit_percent"].items() if v < 50]
        assert any(fl.startswith("fit below 50%") for fl in f["flags"]) == bool(low)
        assert any(fl.startswith("on a bound") for fl in f["flags"]) == bool(f["on_bound"])
        assert ("not converged" in f["flags"]) == (not f["converged"])
    assert main(["identify", str(rough_batch / "rough.tlog"), "--model", "steady"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("steady")]
    assert lines and all("[FLAGGED: " in ln for ln in lines)
    good = identify_json([rough_batch / "good.tlog"], capsys)
    assert not any(m["models"]["steady"]["flagged"] for m in good["maneuvers"])


def test_flagged_fits_are_left_out_of_the_ensemble_unless_kept(rough_batch, tmp_path, capsys, monkeypatch):
    from indicial.pipeline import ensemble

    # The report's figures are two thirds of a run and not what is tested here (summary.json is).
    monkeypatch.setattr(ensemble, "render_report", lambda *a, **k: "<html></html>")
    out = tmp_path / "ens"
    steady = ["--settings", str(rough_batch / "steady.toml")]
    assert main(["ensemble", str(rough_batch), "--out", str(out), *steady]) == 0
    err = capsys.readouterr().err
    df = pd.read_parquet(out / "results.parquet")
    summary = json.loads((out / "summary.json").read_text())
    flagged = summary["flagged_fits"]
    assert df["flagged"].any() and not df[df["log"] == "good.tlog"]["flagged"].any()
    assert flagged["excluded"] and flagged["n"] == int(df["flagged"].sum())
    assert {f["log"] for f in flagged["fits"]} == {"rough.tlog"}
    assert flagged["by_model"] == df[df["flagged"]].groupby("model").size().to_dict()
    assert flagged["min_fit_percent"] == 50.0 and "fit below 50%" in flagged["by_reason"]
    for model, g in df.groupby("model"):
        assert summary["parameters"]["Cmq"][model]["n"] == int((~g["flagged"]).sum())
    assert f"flagged: {flagged['n']} fits" in err and "left out of the statistics" in err
    assert main(["ensemble", str(rough_batch), "--out", str(out), "--keep-flagged", *steady]) == 0
    kept = json.loads((out / "summary.json").read_text())
    assert not kept["flagged_fits"]["excluded"] and kept["flagged_fits"]["n"] == flagged["n"]
    for model, g in df.groupby("model"):
        assert kept["parameters"]["Cmq"][model]["n"] == len(g)
    assert kept["settings_sha"] != summary["settings_sha"]
    assert "kept in the statistics" in capsys.readouterr().err


def test_percent_fit_threshold_is_a_setting(rough_batch, tmp_path, capsys):
    s = tmp_path / "s.toml"
    s.write_text("[estimator]\nmin_fit_percent = 0.0\n")
    doc = identify_json([rough_batch / "rough.tlog", "--settings", s], capsys)
    assert not any(fl.startswith("fit below") for m in doc["maneuvers"] for fl in m["models"]["steady"]["flags"])
    s.write_text("[estimator]\nmin_fit_percent = 100.0\n")
    one_line_exit_2(["identify", LOG, "--settings", s], capsys, "min_fit_percent", "[0, 100)")


# -- inspect of folders, extensionless logs, simulate --encoding, progress, topic maps ------------


def test_inspect_a_folder_lists_every_log(tmp_path, capsys):
    shutil.copy(LOG, tmp_path / "a.tlog")
    shutil.copy(SAMPLES / "cruise_c.ulg", tmp_path / "flight")  # no extension: found by its content
    (tmp_path / "NOTES").write_text("not a log\n")
    assert main(["inspect", str(tmp_path), "--json"]) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert [(d["file"], d["format"]) for d in doc["logs"]] == [(str(tmp_path / "a.tlog"), "tlog"),
                                                                (str(tmp_path / "flight"), "ulog")]
    assert all(d["maneuvers"] for d in doc["logs"]) and doc["failed"] == []
    assert f"skipped 1 file in {tmp_path}: NOTES (is not a " in cap.err
    assert main(["inspect", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert f"{tmp_path / 'a.tlog'}: tlog" in text and f"{tmp_path / 'flight'}: ulog" in text
    doc = identify_json([tmp_path], capsys)
    assert {m["log"] for m in doc["maneuvers"]} == {str(tmp_path / "a.tlog"), str(tmp_path / "flight")}


def test_simulate_mcap_encoding(tmp_path, capsys):
    from mcap.reader import make_reader

    out = tmp_path / "j.mcap"
    assert main(["simulate", "--maneuver", "doublet", "--format", "mcap", "--encoding", "json", "--repeats", "1",
                 "--out", str(out)]) == 0
    with out.open("rb") as fh:
        channels = make_reader(fh).get_summary().channels.values()
    assert channels and {c.message_encoding for c in channels} == {"json"}
    assert main(["inspect", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["maneuvers"][0]["input"] == "doublet"
    one_line_exit_2(["simulate", "--maneuver", "doublet", "--format", "tlog", "--encoding", "json",
                     "--out", tmp_path / "x.tlog"], capsys, "--encoding json", "--format mcap only")


def test_progress_on_stderr_once_work_takes_a_while(tmp_path, capsys, monkeypatch):
    from indicial.pipeline.cli import progress

    # work quicker than AFTER_S prints no progress (a long AFTER_S here: the test must not depend on
    # how loaded the machine is)
    monkeypatch.setattr(progress, "AFTER_S", 600.0)
    assert main(["identify", str(LOG), "--model", "steady"]) == 0
    assert "indicial: 1/1" not in capsys.readouterr().err
    monkeypatch.setattr(progress, "AFTER_S", 0.0)
    assert main(["identify", str(LOG), "--model", "steady"]) == 0
    assert "indicial: 1/1 cruise_b.tlog: ok" in capsys.readouterr().err
    assert main(["simulate", "--maneuver", "doublet", "--format", "tlog", "--repeats", "1",
                 "--out", str(tmp_path / "s.tlog")]) == 0
    assert "indicial simulate: simulating 1 doublet maneuver ... 0 s" in capsys.readouterr().err


def test_topic_map_naming_a_topic_not_in_the_log(tmp_path, capsys):
    mcap = SAMPLES / "cruise_d.mcap"
    tm = tmp_path / "map.toml"
    tm.write_text('[nz]\ntopic = "/fmu/out/no_such_topic"\nfield = "z"\n')
    assert main(["inspect", str(mcap), "--json", "--topic-map", str(tm)]) == 0
    warnings = json.loads(capsys.readouterr().out)["warnings"]
    assert any("'/fmu/out/no_such_topic'" in w and "nz" in w for w in warnings)
    # alpha needed and nowhere else: the log is written without its vane topic
    log = tmp_path / "novane.mcap"
    topics = ["vehicle_angular_velocity", "vehicle_attitude", "airspeed_validated", "actuator_servos",
              "vehicle_air_data"]
    simulate_log(Aircraft.preset("paper-table3"),
                 LogSpec(file=log.name, maneuvers=("doublet",), sigma_w=0.1, options={"topics": topics}), tmp_path)
    tm.write_text('[alpha]\ntopic = "/fmu/out/airflow_aoa_v9"\nfield = "aoa_rad"\n')
    one_line_exit_2(["identify", log, "--topic-map", tm], capsys, "alpha", "'/fmu/out/airflow_aoa_v9'",
                    "not in this log")
