"""End to end over sample_logs/: inspect, identify, and the samples' regeneration."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
from indicial.model import Aircraft
from indicial.pipeline.cli import main
from indicial.pipeline.identify import identify_log
from indicial.synth.campaign import load_campaign, simulate_log

from ..conftest import SAMPLES

FORMATS = {".bin": "dataflash", ".tlog": "tlog", ".ulg": "ulog", ".mcap": "mcap"}


def test_manifest_has_enough_maneuvers_in_every_format(manifest):
    assert sum(len(e["maneuvers"]) for e in manifest["logs"]) >= 24
    assert {e["format"] for e in manifest["logs"]} == {"dataflash", "tlog", "ulog", "mcap"}
    assert sum(p.stat().st_size for p in SAMPLES.iterdir()) <= 8 * 2**20
    for e in manifest["logs"]:
        assert hashlib.sha256((SAMPLES / e["file"]).read_bytes()).hexdigest() == e["sha256"]


@pytest.mark.parametrize("index", range(5))
def test_inspect_reports_channels_and_maneuvers(manifest, capsys, index):
    entry = manifest["logs"][index]
    assert main(["inspect", str(SAMPLES / entry["file"]), "--json", "--aircraft", "paper-table3"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == entry["format"]
    assert {"alpha", "q", "de", "airspeed", "rho"} <= set(doc["channels"])
    for ch in doc["channels"].values():
        assert ch["rate_hz"] > 0 and ch["unit"] and ch["source"]
    found = [m for m in doc["maneuvers"] if m["accepted"]]
    truth = entry["maneuvers"]
    assert len(found) == len(truth)
    for m, t in zip(found, truth):
        assert m["input"] == t["input"]
        # The record starts in quiet trim before the input and ends once the response settled.
        assert t["t_start_s"] - 0.5 <= m["t_start_s"] <= t["t_start_s"] + 0.1
        assert t["t_end_s"] <= m["t_end_s"] <= t["t_end_s"] + 4.5
        assert abs(m["flight"]["airspeed_mps"] - entry["airspeed_mps"]) < 0.5


def test_identify_recovers_the_truth_with_the_unsteady_model(manifest):
    aircraft = Aircraft.preset("paper-table3")
    z = {"steady": [], "unsteady": []}
    for entry in manifest["logs"]:
        res = identify_log(SAMPLES / entry["file"], aircraft)
        assert len(res.maneuvers) == len(entry["maneuvers"])
        for m in res.maneuvers:
            for model, est in m.estimates.items():
                assert est.converged
                z[model].append([(est.params[k] - entry["truth"][k]) / est.std_corrected[k]
                                 for k in ("CLa_t", "Cmq", "Cmde", "CLde")])
    zu, zs = np.array(z["unsteady"]), np.array(z["steady"])
    # Unsteady truth: the unsteady model's errors are noise of about the reported size...
    assert np.all(np.abs(zu.mean(axis=0)) < 1.0) and np.all(np.sqrt((zu**2).mean(axis=0)) < 1.6)
    # ...and the quasi-steady model is biased in the paper's directions (CLa_t low, Cmq more negative, CLde high).
    assert zs[:, 0].mean() < -3 and zs[:, 1].mean() < -3 and zs[:, 3].mean() > 1


def test_identify_cli_json_contract(sample_paths, capsys, tmp_path):
    out = tmp_path / "r.parquet"
    assert main(["identify", str(sample_paths[1]), "--json", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    m = doc["maneuvers"][0]
    assert {"log", "index", "t_start_s", "t_end_s", "input", "flight", "models"} <= set(m)
    assert set(m["flight"]) == {"airspeed_mps", "rho_kgm3", "altitude_m", "airspeed_time_drift"}
    p = m["models"]["unsteady"]["params"]["Cmq"]
    assert set(p) == {"value", "std", "std_corrected"}
    import pandas as pd

    df = pd.read_parquet(out)
    assert set(df["model"]) == {"steady", "unsteady"} and len(df) == 2 * len(doc["maneuvers"])
    assert df["log_sha256"].str.len().eq(64).all() and df["settings_sha"].nunique() == 1


def test_samples_regenerate_byte_for_byte(tmp_path, manifest):
    aircraft, specs = load_campaign(SAMPLES / "campaign.toml")
    spec = next(s for s in specs if s.file.endswith(".tlog"))
    entry = simulate_log(aircraft, spec, tmp_path)
    assert entry["sha256"] == next(e["sha256"] for e in manifest["logs"] if e["file"] == spec.file)
