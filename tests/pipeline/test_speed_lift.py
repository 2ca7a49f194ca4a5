"""The lift's own speed term taken as known from the logged airspeed (``[estimator] speed_lift``,
``model.speed_lift``): against the project's 4-state truth, whose alpha equation has it (Z_u u)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from indicial.model import Aircraft
from indicial.model.aircraft import G0
from indicial.model.response import full_parameters
from indicial.model.speed_lift import speed_lift_response
from indicial.model.timesim import time_response
from indicial.pipeline.cli import main
from indicial.pipeline.extract import extract_log
from indicial.pipeline.identify import estimator, speed_lift_reach
from indicial.pipeline.results import Rejected
from indicial.pipeline.settings import Settings
from indicial.pipeline.speed_time import _mean_over, speed_estimate
from indicial.pipeline.transform import transform_record
from indicial.synth.campaign import LogSpec, simulate_log

TRUTH = {"CLa_t": 2.98, "Cmq": -18.42, "Cmde": -2.93, "CLde": 0.71}


def test_the_forcing_is_what_the_four_state_model_adds_to_alpha_and_q() -> None:
    """The 4-state model (solved per frequency, k_phugoid = 1) less the 2-state one, for a 3211, is the
    2-state model's response to -((V / V0)^2 - 1) g / V of the 4-state model's own speed: the gust
    path's time response (``speed_lift_response``) against the 4 x 4 solve."""
    ac = Aircraft.preset("paper-table3")
    p2 = full_parameters(ac, "steady")
    p4 = {**p2, "k_phugoid": 1.0}
    dt = 0.02
    t = np.arange(0.0, 40.0, dt)
    de = 0.03 * sum(sign * ((t > a) & (t < b)) for sign, a, b in ((1, 2.0, 2.6), (-1, 2.6, 3.0), (1, 3.0, 3.2),
                                                                  (-1, 3.2, 3.4)))
    r4, r2 = time_response(ac, p4, de, dt), time_response(ac, p2, de, dt)
    assert r4.airspeed is not None and np.ptp(r4.airspeed) > 1.0  # the speed swings by over 1 m/s
    v = ac.flight.airspeed + r4.airspeed
    y = speed_lift_response(ac, p2, -((v / v[0]) ** 2 - 1.0) * G0 / v, dt)
    for k, diff in (("alpha", r4.alpha - r2.alpha), ("q", r4.q - r2.q)):
        assert np.std(diff - y[k]) < 0.02 * np.std(diff), k  # measured 0.6 % (alpha), 0.8 % (q)


@pytest.fixture(scope="module", params=["ulg", "bin"])
def log(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three 3-2-1-1s on the 4-state truth, each followed by a phugoid period of quiet flight: a ULog the
    fits read alpha and q from, a DataFlash log with the accelerometer too."""
    out = tmp_path_factory.mktemp("speed_lift")
    spec = LogSpec(file=f"phugoid.{request.param}", maneuvers=("3211", "3211", "3211"), effects={"phugoid": 1.0},
                   sigma_w=0.0, seed=7)
    simulate_log(Aircraft.preset("paper-table3"), spec, out)
    return out / spec.file


def _errors(capsys: pytest.CaptureFixture[str], log: Path, tmp_path: Path, speed_lift: bool) -> list[dict[str, float]]:
    cfg = tmp_path / f"lift_{speed_lift}.toml"
    cfg.write_text(f"[estimator]\nspeed_lift = {str(speed_lift).lower()}\n", encoding="utf-8")
    assert main(["identify", str(log), "--aircraft", "paper-table3", "--model", "steady", "--json",
                 "--settings", str(cfg)]) == 0
    doc = json.loads(capsys.readouterr().out)
    fits = [m["models"]["steady"] for m in doc["maneuvers"]]
    assert len(fits) == 3
    assert all(("nz" in f["outputs"]) == (log.suffix == ".bin") for f in fits)
    return [{k: f["params"][k]["value"] / v - 1.0 for k, v in TRUTH.items()} for f in fits]


def test_identify_with_the_speed_lift_recovers_the_lift_terms(capsys: pytest.CaptureFixture[str], log: Path,
                                                             tmp_path: Path) -> None:
    """The 2-state fit without the term puts the sinking of a slowed aircraft into CLde (measured: -26 to
    -33 % on alpha and q alone, -4 to -9 % with nz, CLa_t -1 %); with it, the speed the speed equation fits
    to the logged airspeed (``speed_estimate``), -4 to 0 % on alpha and q, within 2 % with nz (CLa_t within
    0.5 %; measured)."""
    without = _errors(capsys, log, tmp_path, False)
    with_lift = _errors(capsys, log, tmp_path, True)
    for e in without + with_lift:  # the moment terms hold either way
        assert abs(e["Cmq"]) < 0.03 and abs(e["Cmde"]) < 0.02, e
    if log.suffix == ".bin":
        assert np.mean([abs(e["CLde"]) for e in without]) > 0.05, without
        assert all(abs(e["CLde"]) < 0.02 and abs(e["CLa_t"]) < 0.005 for e in with_lift), with_lift
    else:
        assert all(e["CLde"] < -0.2 for e in without), without
        assert all(abs(e["CLde"]) < 0.07 for e in with_lift), with_lift


def test_the_speed_estimate_leaves_the_sensors_noise_out() -> None:
    """``speed_estimate`` (the speed equation fitted to the logged airspeed) against the 4-state model's own
    speed, its airspeed logged with white noise: where the running mean over the band's top period keeps
    the noise's share below that frequency (0.04 m/s rms of 0.2, 0.11 of 0.5 at 2 Hz and 50 Hz), the
    estimate keeps 0.03 and 0.05 (measured), about its noise-free floor of 0.02 (1.5 % of the 1.5 m/s
    swing: the linearised speed equation against the model's own)."""
    ac = Aircraft.preset("paper-table3")
    p4 = {**full_parameters(ac, "steady"), "k_phugoid": 1.0}
    dt = 0.02
    t = np.arange(0.0, 40.0, dt)
    de = 0.03 * sum(sign * ((t > a) & (t < b)) for sign, a, b in ((1, 2.0, 2.6), (-1, 2.6, 3.0), (1, 3.0, 3.2),
                                                                  (-1, 3.2, 3.4)))
    r = time_response(ac, p4, de, dt)
    assert r.airspeed is not None
    v = ac.flight.airspeed + r.airspeed
    rng = np.random.default_rng(1)
    for sigma in (0.0, 0.2, 0.5):
        logged = v + sigma * rng.standard_normal(v.size)
        sensed = {"alpha": r.alpha + np.deg2rad(0.05) * rng.standard_normal(v.size),
                  "q": r.q + np.deg2rad(0.1) * rng.standard_normal(v.size), "de": de}
        est = speed_estimate(sensed, logged, dt)
        assert est is not None
        err = float(np.sqrt(np.mean((est - v) ** 2)))
        running = float(np.sqrt(np.mean((_mean_over(logged, 25) - v) ** 2)))
        assert err < 0.025 * np.ptp(v) + 0.06 * sigma, (sigma, err)
        if sigma >= 0.5:
            assert err < 0.5 * running, (err, running)
    assert speed_estimate({"alpha": r.alpha, "q": r.q}, v, dt) is None  # no elevator: the running mean serves


def test_the_speed_terms_reach_bounds_what_the_second_fit_moves(log: Path) -> None:
    """``speed_lift_reach``: the second fit (the speed term taken off) moves no free parameter by more than
    the bound says, in its conventional std (first order: within 10 % of the bound's margin)."""
    ac = Aircraft.preset("paper-table3")
    settings = Settings().with_models(("steady",))
    checked = 0
    for record in extract_log(log, ac, settings).records:
        rec = transform_record(record, ac, settings)
        if isinstance(rec, Rejected):
            continue
        est = estimator(rec.aircraft_at(ac), "steady", settings, rec.data.outputs)
        first = est.fit(rec.data)
        again = transform_record(record, ac, settings, speed_lift={**est.base, **first.params})
        assert not isinstance(again, Rejected)
        reach = speed_lift_reach(first, rec.data, again.data)
        second = est.fit(again.data)
        moved = max(abs(second.params[k] - first.params[k]) / first.std[k] for k in first.params)
        assert 0.0 < moved <= 1.1 * reach, (moved, reach)
        checked += 1
    assert checked == 3
