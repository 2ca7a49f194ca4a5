"""The fit-quality flags: CIFER's cost, whiteness and sign rules in the text, JSON, rows and ensemble counts."""

import io
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest
from indicial.model import Aircraft
from indicial.pipeline.ensemble_stats import flagged_fits
from indicial.pipeline.identify import identify_log
from indicial.pipeline.results import fit_flags, flags_for
from indicial.pipeline.settings import EstimatorOptions, Settings, SettingsError

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


@pytest.fixture(scope="module")
def chirp_log():
    """cruise_c.ulg: unsteady truth in light turbulence; its chirp shows the steady model's misfit."""
    return identify_log(SAMPLES / "cruise_c.ulg", Aircraft.preset("paper-table3"), Settings())


def test_each_rule_names_itself_and_its_threshold(chirp_log):
    e = chirp_log.maneuvers[1].estimates["unsteady"]
    assert fit_flags(e, 50.0) == ()
    bad = replace(e, cifer_cost_outputs={"alpha": 240.0, "q": 12.0},
                  whiteness={"alpha": {"Q": 1.0, "dof": 8.0, "p": 0.4, "lines": 40.0},
                             "q": {"Q": 60.0, "dof": 8.0, "p": 2e-5, "lines": 40.0}},
                  wrong_sign=("Cmq +3.6 has the wrong sign (pitch damping is negative)",))
    assert fit_flags(bad, 50.0) == (
        "CIFER cost: J alpha 240 > 100 (CIFER's guideline)",
        "residuals not white: q p 2e-05 < 0.001 (structure the model misses)",
        "implausible sign: Cmq +3.6 has the wrong sign (pitch damping is negative)")
    assert fit_flags(bad, 50.0, max_cifer_cost=300, whiteness_alpha=0.0) == (
        "implausible sign: Cmq +3.6 has the wrong sign (pitch damping is negative)",)
    s = Settings(estimator=EstimatorOptions(max_cifer_cost=200.0))
    assert flags_for(bad, s)[0] == "CIFER cost: J alpha 240 > 200"


def test_the_sample_log_flags_the_wrong_model_only(chirp_log):
    """The steady model on the chirp leaves structure in alpha (the paper's unsteady lift); the
    unsteady model, the truth, is flagged nowhere in this log."""
    chirp = chirp_log.maneuvers[0]
    assert chirp.input == "chirp"
    assert any(f.startswith("residuals not white: alpha") for f in chirp.flags["steady"])
    assert all(not m.flags["unsteady"] for m in chirp_log.maneuvers)
    doc = chirp.to_dict("cruise_c.ulg")["models"]["steady"]
    assert doc["flagged"] and set(doc["whiteness"]) == {"alpha", "q"}
    assert set(doc["cifer_cost_outputs"]) == {"alpha", "q"}
    row = chirp_log.rows("x")[0]
    assert row["flagged"] and "residuals not white" in row["flags"]
    for col in ("cifer_cost_alpha", "cifer_cost_q", "whiteness_p_alpha", "whiteness_p_q"):
        assert col in row
    assert row["whiteness_p_alpha"] < 0.001 and row["cifer_cost_alpha"] < 100


def test_summary_counts_the_new_reasons():
    df = pd.DataFrame([
        {"log": "a", "index": 0, "model": "steady", "flagged": True,
         "flags": "CIFER cost: J alpha 240 > 100 (CIFER's guideline); residuals not white: q p 2e-05 < 0.001"},
        {"log": "a", "index": 1, "model": "steady", "flagged": True,
         "flags": "implausible sign: Cmq +3.6 has the wrong sign (pitch damping is negative)"},
        {"log": "a", "index": 2, "model": "unsteady", "flagged": False, "flags": ""},
    ])
    f = flagged_fits(df, keep=False, min_fit_percent=50.0, max_cifer_cost=100.0, whiteness_alpha=0.001)
    assert f["by_reason"] == {"CIFER cost": 1, "residuals not white": 1, "implausible sign": 1}
    assert f["n"] == 2 and f["max_cifer_cost"] == 100.0 and f["whiteness_alpha"] == 0.001


def test_settings_validate_and_hash_the_thresholds():
    with pytest.raises(SettingsError, match="max_cifer_cost"):
        EstimatorOptions(max_cifer_cost=0.0)
    with pytest.raises(SettingsError, match="whiteness_alpha"):
        EstimatorOptions(whiteness_alpha=1.5)
    ac = Aircraft.preset("paper-table3")
    base = Settings().digest(ac)
    assert Settings(estimator=EstimatorOptions(max_cifer_cost=150.0)).digest(ac) != base
    assert Settings(estimator=EstimatorOptions(whiteness_alpha=0.01)).digest(ac) != base


def test_settings_file_keys(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[estimator]\nmax_cifer_cost = 150.0\nwhiteness_alpha = 0.0\n")
    s = Settings.from_toml(p)
    assert s.estimator.max_cifer_cost == 150.0 and s.estimator.whiteness_alpha == 0.0


def test_model_inadequate_is_a_caution_kept_in_the_statistics():
    """cruise_a.bin (unsteady truth): the steady model misses the unsteady lift by more than the noise
    (nz above 1 Hz), so its fits are marked model inadequate; the unsteady model, the truth, on most
    maneuvers is not. The mark is in the text's flags, the JSON and the row, and it does not make the
    row 'flagged': the ensemble keeps the fit and counts it apart."""
    res = identify_log(SAMPLES / "cruise_a.bin", Aircraft.preset("paper-table3"), Settings())
    steady = [m for m in res.maneuvers if m.estimates["steady"].inadequate]
    unsteady = [m for m in res.maneuvers if m.estimates["unsteady"].inadequate]
    assert len(steady) >= 3 and len(unsteady) <= 1, (len(steady), len(unsteady))
    m = steady[0]
    (flag,) = [f for f in m.flags["steady"] if f.startswith("model inadequate")]
    assert "x the noise" in flag and "error bars do not hold" in flag
    doc = m.to_dict("cruise_a.bin")["models"]["steady"]
    assert doc["model_inadequate"] and not doc["flagged"] and doc["adequacy"]
    assert any(not a["adequate"] for a in doc["adequacy"].values())
    rows = [r for r in res.rows("x") if r["index"] == m.index and r["model"] == "steady"]
    assert rows[0]["model_inadequate"] and not rows[0]["flagged"] and rows[0]["noise_misfit_nz"] > 1.5
    df = pd.DataFrame(res.rows("x"))
    f = flagged_fits(df, keep=False, min_fit_percent=50.0, adequacy_alpha=0.01)
    assert f["inadequate"]["steady"] == len(steady) and f["used"]["steady"] == len(res.maneuvers)
    assert "model inadequate" not in f["by_reason"]


def test_rows_follow_the_schema(chirp_log):
    """Every column of a row is the schema's; the fixed ones come first, in ``schema.FIXED``'s order; a part
    written with ``schema.arrow_schema`` reads back as the rows, in the schema's order."""
    from indicial.pipeline import schema
    from indicial.pipeline.store import results_parquet

    rows = chirp_log.rows("x")
    fixed = [c.name for c in schema.FIXED]
    for row in rows:
        assert list(row)[:len(fixed)] == fixed
        assert {schema.column(k).dtype for k in list(row)[len(fixed):]} <= {"float64", "string"}
    steady = next(r for r in rows if r[schema.MODEL] == "steady")
    for k in ("CLa_t", "Cmq", "Z_alpha", "omega_sp_rad_s"):
        assert {schema.value_col(k), schema.std_col(k), schema.std_corrected_col(k)} <= set(steady)
    with pytest.raises(KeyError, match="not in the results schema"):
        schema.column("no_such_column")
    df = pd.DataFrame(rows)
    back = pd.read_parquet(io.BytesIO(results_parquet(df)))
    ordered = df[schema.table_order(df.columns)]
    pd.testing.assert_frame_equal(back, pd.read_parquet(io.BytesIO(ordered.to_parquet(index=False))))
