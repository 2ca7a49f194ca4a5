"""CLq freed where the fit has the accelerometer (``[estimator] lift_terms``), on a log nobody here wrote.

JSBSim's c172p has a CL_q of 5.5 (its linearisation's Z_q), which the paper's model holds at 0. Fitting
alpha, q and nz, the missing lift of q lands on CLde (40-60 % low, 7-9 of its std off); with CLq freed
beside the paper's four, CLde lands within 2 corrected std of the linearisation and CLq within 25 %
(the chirp's 6.57 +- 0.37 against 5.53: its own error bar does not cover it). The logs:
testbed/jsbsim_fleet.py's c172p, noisy, as DataFlash .bin with the IMU's AccZ.
"""

from __future__ import annotations

import pytest
from indicial.model import Aircraft
from indicial.pipeline.identify import identify_log
from indicial.pipeline.settings import EstimatorOptions, Settings

from testbed import jsbsim_fleet as fleet


@pytest.fixture(scope="module")
def c172p(tmp_path_factory: pytest.TempPathFactory) -> fleet.Flights:
    return fleet.make_flights(tmp_path_factory.mktemp("c172p"), fleet.BY_NAME["c172p"], kinds=("3211", "chirp"),
                              variants=("noisy",), formats=("bin",))


@pytest.mark.parametrize("kind", ["3211", "chirp"])
def test_clq_freed_by_nz_brings_clde_to_the_truth(c172p: fleet.Flights, kind: str) -> None:
    ac = Aircraft.load(c172p.aircraft)
    log = c172p.logs[(kind, "noisy", "bin")]
    truth = c172p.truth
    (m,) = identify_log(log, ac, Settings(estimator=EstimatorOptions(models=("steady",)))).maneuvers
    e = m.estimates["steady"]
    assert "nz" in e.outputs and "CLq" in e.params
    z = (e.params["CLde"] - truth.CLde) / e.std_corrected["CLde"]
    assert abs(z) < 2.0, f"{kind}: CLde {e.params['CLde']:.3f} ± {e.std_corrected['CLde']:.3f} against {truth.CLde:.3f}"
    # CLq itself within 25 %; its error bar does not always cover it (the chirp: 6.57 +- 0.37, 2.8 std off)
    assert e.params["CLq"] == pytest.approx(truth.CLq, rel=0.25)
    held = identify_log(log, ac, Settings(estimator=EstimatorOptions(models=("steady",), lift_terms=()))).maneuvers
    h = held[0].estimates["steady"]
    assert "CLq" not in h.params
    z_held = (h.params["CLde"] - truth.CLde) / h.std_corrected["CLde"]
    assert z_held < -4.0, f"{kind}: with CLq held at 0, CLde {h.params['CLde']:.3f} is within {z_held:.1f} std"
