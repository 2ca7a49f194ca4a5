"""``--with phugoid`` through the pipeline on the project's own 4-state truth: identify, diagnose, vetting."""

import json
from pathlib import Path

import numpy as np
import pytest
from indicial.ingest.signals import Maneuver
from indicial.model import Aircraft
from indicial.pipeline.cli import main
from indicial.pipeline.diagnose import run_diagnose
from indicial.pipeline.extract import _explained
from indicial.pipeline.settings import Settings
from indicial.pipeline.transform import transform_record
from indicial.synth.campaign import LogSpec, simulate_log

BAND = "0.03:2.0"  # down to the phugoid (0.046 Hz at 47.5 m/s) for both models
TRUTH = {"CLa_t": 2.98, "Cmq": -18.42, "Cmde": -2.93, "CLde": 0.71}


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """Three 3-2-1-1s, each followed by a phugoid period (26 s) of quiet flight, in light turbulence."""
    out = tmp_path_factory.mktemp("phugoid")
    spec = LogSpec(file="phugoid.ulg", maneuvers=("3211", "3211", "3211"), effects={"phugoid": 1.0},
                   sigma_w=0.05, seed=7)
    entry = simulate_log(Aircraft.preset("paper-table3"), spec, out)
    assert entry["truth"]["k_phugoid"] == 1.0 and entry["truth"]["X_u"] < 0
    return out / spec.file, entry["truth"]


def _fits(capsys, path, *extra):
    assert main(["identify", str(path), "--model", "steady", "--band", BAND, "--json", *extra]) == 0
    doc = json.loads(capsys.readouterr().out)
    return [m["models"]["steady"] for m in doc["maneuvers"]]


def test_simulated_log_moves_speed_and_attitude(log, capsys):
    path, _ = log
    assert main(["inspect", str(path), "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["maneuvers"]) == 3


def test_identify_with_phugoid_recovers_the_truth_the_two_state_fit_misses(log, capsys):
    path, truth = log
    two = _fits(capsys, path)
    four = _fits(capsys, path, "--with", "phugoid")
    assert len(two) == len(four) == 3
    for a, b in zip(two, four):
        assert b["outputs"] == ["alpha", "q", "airspeed", "theta"] and a["outputs"] == ["alpha", "q"]
        p = b["params"]
        for k in ("CLa_t", "Cmq", "Cmde"):
            assert p[k]["value"] == pytest.approx(TRUTH[k], rel=0.02), k
            assert abs(p[k]["value"] - TRUTH[k]) < 3 * p[k]["std_corrected"] + 0.005 * abs(TRUTH[k]), k
        assert abs(p["CLde"]["value"] - TRUTH["CLde"]) < 3 * p["CLde"]["std_corrected"]
        assert abs(p["X_u"]["value"] - truth["X_u"]) < 3 * p["X_u"]["std_corrected"]
        assert p["k_phugoid"]["value"] == pytest.approx(1.0, abs=0.1)
        # the 2-state model puts the phugoid's low-frequency alpha into the elevator's lift
        assert a["params"]["CLde"]["value"] < 0.7 * TRUTH["CLde"]
        assert b["fit_percent"]["alpha"] > a["fit_percent"]["alpha"] + 2
        assert b["fit_percent"]["airspeed"] > 85 and b["fit_percent"]["theta"] > 90


def test_diagnose_names_the_phugoid(log):
    path, _ = log
    dg = run_diagnose([path], Aircraft.preset("paper-table3"),
                      settings=Settings().with_band((0.03, 2.0))).diagnosis
    assert dg.named[:1] == ("phugoid",)
    assert dg.misfit_base > 1.3 and dg.misfit_final < 1.1


def test_diagnose_reaches_the_phugoid_by_itself_where_the_speed_moved(log):
    """No --band: the speed moved (a 3211 followed by a phugoid period), so the diagnosis takes the lines
    down to the phugoid, says why, and names it; on a sample log (speed held) the band stays identify's."""
    from indicial.pipeline.diagnose import speed_share
    from indicial.pipeline.extract import extract_log

    path, _ = log
    ac = Aircraft.preset("paper-table3")
    res = run_diagnose([path], ac)
    assert res.slow_lines is not None and res.slow_lines.share >= 0.05
    records = [r for r in extract_log(path, ac).records if r.accepted]
    plain = [transform_record(r, ac, Settings()).band_hz[0] for r in records]  # identify's floors
    durations = [r.time_s[-1] - r.time_s[0] for r in records]
    # down to half the Lanchester frequency (0.023 Hz at 47.5 m/s) or one cycle per record
    assert res.slow_lines.floor_hz <= max(0.5 * 0.046, 1.0 / max(durations)) + 1e-9 < 0.5 * min(plain)
    assert res.diagnosis.named[:1] == ("phugoid",)
    assert "The speed moved" in res.conclusion() and res.conclusion().endswith(res.to_dict()["verdict"] + ".")
    assert res.to_dict()["slow_lines"]["maneuver"].startswith("phugoid.ulg #")
    sample = Path(__file__).parents[2] / "sample_logs" / "cruise_b.tlog"
    shares = [speed_share(r, ac) for r in extract_log(sample, ac).records if r.accepted]
    assert shares and max(s for s in shares if s is not None) < 0.05


def test_with_phugoid_fits_speed_and_attitude_and_keeps_defaults_without():
    s = Settings().with_effects(("phugoid",))
    assert s.estimator.free[-3:] == ("k_phugoid", "X_u", "M_u")
    assert s.estimator.outputs[-2:] == ("airspeed", "theta")
    assert Settings().estimator.outputs == ("alpha", "q", "nz")


def _maneuver(reason):
    return Maneuver(t_start_s=0.0, t_end_s=10.0, input="3211", amplitude_rad=0.03, accepted=False, reason=reason,
                    input_start_s=1.0, input_end_s=3.0)


def test_vetting_keeps_what_the_phugoid_explains_and_says_so():
    speed = "airspeed changed by 14% (limit 10%)"
    rate = "pitch rate not at trim before the input (|q - trim| up to 1.2 deg/s; quiet trim only the last 0.4 s)"
    kept, said = _explained(_maneuver(f"{speed}; {rate}"), True)
    assert kept.accepted and kept.reason == ""
    assert said == (f"{speed}: kept, the phugoid model explains it", f"{rate}: kept, the phugoid model explains it")
    # anything else still rejects it, and without the phugoid nothing changes
    turn = "in a turn: bank up to 30 deg (limit 15 deg)"
    assert not _explained(_maneuver(f"{speed}; {turn}"), True)[0].accepted
    assert not _explained(_maneuver(speed), False)[0].accepted
    assert np.isfinite(kept.t_end_s)
