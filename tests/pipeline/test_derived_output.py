"""The derived quantities and the filled share in every output of identify: JSON, Parquet, text,
the report's per-log table; and the text names the aircraft."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from indicial.model import Aircraft, full_parameters
from indicial.model.derived import QUANTITIES, derive
from indicial.pipeline.cli import main
from indicial.pipeline.cli.identify import print_result
from indicial.pipeline.identify import identify_log
from indicial.pipeline.report_logs import LogRow, columns
from indicial.pipeline.settings import Settings

from ..conftest import SAMPLES

LOG = SAMPLES / "cruise_b.tlog"


@pytest.fixture(scope="module")
def json_and_table(tmp_path_factory):
    out = tmp_path_factory.mktemp("derived") / "r.parquet"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["identify", str(LOG), "--json", "--out", str(out)]) == 0
    return json.loads(buf.getvalue()), pd.read_parquet(out)


def test_json_carries_derived_per_model_and_the_aircraft(json_and_table):
    doc, _ = json_and_table
    assert doc["aircraft"] == {"name": "paper-table3", "kind": "preset", "source": "preset paper-table3",
                               "default": True}
    ac = Aircraft.preset("paper-table3")
    for m in doc["maneuvers"]:
        assert m["filled_fraction"] == 0.0
        for model, fit in m["models"].items():
            d = fit["derived"]
            assert set(d) == {*QUANTITIES, "roots", "units", "notes"}
            for k in QUANTITIES:
                assert set(d[k]) == {"value", "std", "std_corrected"}
                assert d[k]["value"] is not None and d[k]["std_corrected"] >= 0  # the samples oscillate
            # the values are those of the parameters shown, at the maneuver's flight condition
            at = ac.with_flight(replace(ac.flight, airspeed=m["flight"]["airspeed_mps"], rho=m["flight"]["rho_kgm3"]))
            params = {**full_parameters(at, model), **{k: v["value"] for k, v in fit["params"].items()}}
            free = list(fit["params"])
            ref = derive(at, model, params, free, np.zeros((len(free),) * 2), np.zeros((len(free),) * 2))
            assert d["M_alpha"]["value"] == pytest.approx(ref.values["M_alpha"], rel=1e-9)
            assert d["zeta_sp"]["value"] == pytest.approx(ref.values["zeta_sp"], rel=1e-9)
            assert (model == "unsteady") == any("quasi-steady" in n for n in d["notes"])


def test_parquet_rows_carry_derived_and_filled_fraction(json_and_table):
    doc, df = json_and_table
    for k in QUANTITIES:
        assert {f"{k}_value", f"{k}_std", f"{k}_std_corrected"} <= set(df.columns)
    assert "filled_fraction" in df and (df["filled_fraction"] == 0.0).all()
    first = doc["maneuvers"][0]["models"]["steady"]["derived"]
    row = df[(df["index"] == doc["maneuvers"][0]["index"]) & (df["model"] == "steady")].iloc[0]
    assert row["omega_sp_rad_s_value"] == first["omega_sp_rad_s"]["value"]
    assert row["M_q_std_corrected"] == first["M_q"]["std_corrected"]


@pytest.mark.parametrize("given, words", [
    (None, "aircraft: paper-table3 (a built-in preset standing in for your aircraft; give --aircraft FILE.toml)"),
    ("paper-table3", "aircraft: paper-table3 (built-in preset)"),
    ("FILE", "aircraft: paper-table3 (file "),
])
def test_text_names_the_aircraft_and_shows_the_derived(tmp_path, capsys, given, words):
    argv = ["identify", str(LOG), "--model", "steady"]
    if given == "FILE":
        plane = tmp_path / "mine.toml"
        plane.write_text((Path(__file__).resolve().parents[2] / "model" / "presets" / "paper-table3.toml").read_text())
        argv += ["--aircraft", str(plane)]
    elif given:
        argv += ["--aircraft", given]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0].startswith(words), out.splitlines()[0]
    if given == "FILE":
        assert "mine.toml" in out.splitlines()[0]
    assert "short period" in out and "M_alpha" in out and "1/s^2" in out and "delta method" in out
    assert "filled across gaps" not in out  # nothing filled in the samples


def test_filled_fraction_reaches_json_rows_text_and_the_report(capsys):
    res = identify_log(LOG, Aircraft.preset("paper-table3"), Settings().with_models(("steady",)))
    assert all(m.filled_fraction == 0.0 for m in res.maneuvers)  # the default, until the lead sets it
    filled = replace(res, maneuvers=(replace(res.maneuvers[0], filled_fraction=0.12), *res.maneuvers[1:]))
    assert filled.maneuvers[0].to_dict("x")["filled_fraction"] == 0.12
    assert [r["filled_fraction"] for r in filled.rows("sha")][:2] == [0.12, 0.0]
    print_result("x.tlog", filled)
    out = capsys.readouterr().out
    assert out.count("12 % of the record filled across gaps") == 1
    heads = columns()
    row = LogRow(log="x.tlog", format="tlog", identified=6, rejected=0, airspeed_mps=47.5, fit_alpha_pct=95.0,
                 fit_q_pct=98.0, notes="", filled_fraction=0.12)
    assert dict(zip(heads, row.cells()))["most filled across gaps [%]"] == "12"
    assert dict(zip(heads, replace(row, filled_fraction=float("nan")).cells()))["most filled across gaps [%]"] == "-"
