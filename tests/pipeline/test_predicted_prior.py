"""A fit that frees CLq reports the geometry's CLq beside it, in the JSON and the Parquet rows."""

import pytest
from indicial.model import Aircraft
from indicial.pipeline.identify import identify_log
from indicial.pipeline.settings import EstimatorOptions, Settings

from ..conftest import SAMPLES


def test_identify_shows_the_predicted_CLq_beside_the_fitted_one():
    aircraft = Aircraft.preset("paper-table3")
    settings = Settings(estimator=EstimatorOptions(models=("steady",), free=("CLa_t", "Cmq", "Cmde", "CLde", "CLq")))
    res = identify_log(SAMPLES / "cruise_a.bin", aircraft, settings)
    assert res.maneuvers
    doc = res.maneuvers[0].to_dict("cruise_a.bin")["models"]["steady"]["params"]
    assert doc["CLq"]["predicted"] == pytest.approx(aircraft.predicted_CLq)
    assert "predicted" not in doc["CLde"]
    row = res.rows("digest")[0]
    assert row["CLq_predicted"] == pytest.approx(aircraft.predicted_CLq)
    # a fit without CLq carries no prior column; with the accelerometer's nz the default fit frees CLq
    # ([estimator] lift_terms) and shows the prior too
    plain = identify_log(SAMPLES / "cruise_a.bin", aircraft,
                         Settings(estimator=EstimatorOptions(models=("steady",), lift_terms=())))
    assert "CLq_predicted" not in plain.rows("digest")[0]
    default = identify_log(SAMPLES / "cruise_a.bin", aircraft, Settings(estimator=EstimatorOptions(models=("steady",))))
    assert "nz" in default.maneuvers[0].estimates["steady"].outputs
    assert default.rows("digest")[0]["CLq_predicted"] == pytest.approx(aircraft.predicted_CLq)
