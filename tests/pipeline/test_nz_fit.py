"""nz fitted beside alpha and q, through the writers and identify: unbiased, and tighter on the lift terms.

Simulated ULog files of the paper-table3 aircraft (unsteady truth with a pitch-rate lift CLq, still
air) carry sensor_combined.accelerometer_m_s2[2] at 200 Hz, the accelerometer's body-z specific
force with white sensor noise, beside the 50 Hz vane and 200 Hz rates; each log is
identified with ``[estimator] outputs = ["alpha", "q"]`` and with the default ``["alpha", "q", "nz"]``.
Over the seeds the nz estimates of the lift terms (CLa_t, CLde, CLq) lie within 3 standard errors
of the truth, and their scatter is smaller than alpha and q's alone (the ratios are printed). Cmq
and Cmde come out 0.2 % and 0.1 % off the truth (7 standard errors of 150 maneuvers) with alpha
and q alone as well: the log route's own (the same fit on the simulated series itself, no writer,
is unbiased); nz does not move them.

(DataFlash's AOA at 10 Hz is the slowest alpha of the writers: interpolated onto the grid it loses
up to 19 % of its amplitude at a 2.5 Hz band top (``pipeline.usable``), which biases CLa_t, Cmq
and Cmde by ~0.6 % with or without nz; a fast alpha is what this check needs.)
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from indicial.model import Aircraft, FlightPlan, SimulatedSeries, full_parameters, simulate_flight, truth_overrides
from indicial.pipeline.identify import identify_log
from indicial.pipeline.settings import EstimatorOptions, Settings
from indicial.synth.flights import designs_for, pwm_quantised, servo_for, to_flight
from indicial.synth.px4 import DEFAULT_WRITE
from indicial.synth.writers import write_log

FREE = ("CLa_t", "Cmq", "Cmde", "CLde", "CLq")
LIFT = ("CLa_t", "CLde", "CLq")  # the terms nz measures
NZ_NOISE = 0.1  # accelerometer noise [m/s^2] per sample of the 400 Hz simulation
SEEDS = 50
SIGMA_W = 0.0  # still air: the outputs' noise is the sensors', independent across outputs, as the weighting assumes


def _truth(ac: Aircraft) -> dict[str, float]:
    return full_parameters(ac, "steady", truth_overrides({"unsteady": 1.0, "CLq": ac.predicted_CLq}))


def _log(ac: Aircraft, seed: int, path: Path, fmt: str = "ulog", **options) -> Path:
    rng = np.random.default_rng([seed, 7])
    designs = tuple(designs_for(ac, k, rng) for k in ("doublet", "3211", "doublet"))
    servo = servo_for(ac)
    pwm = fmt in ("dataflash", "tlog")  # a PWM servo executes whole microseconds; PX4 logs the float command
    series = simulate_flight(ac, FlightPlan(designs=designs, sigma_w=SIGMA_W, quiet_s=10.0), _truth(ac), seed=seed,
                             actuator=(lambda de: pwm_quantised(servo, de)) if pwm else None)
    chans = dict(series.channels)
    chans["nz"] = chans["nz"] + NZ_NOISE * np.random.default_rng([seed, 11]).standard_normal(series.time_s.size)
    series = SimulatedSeries(time_s=series.time_s, channels=chans, maneuvers=series.maneuvers, truth=series.truth)
    write_log(to_flight(ac, series, seed=seed, sysid_chirps=False), path, fmt, **options)
    return path


def _settings(outputs: tuple[str, ...]) -> Settings:
    return replace(Settings(), estimator=EstimatorOptions(models=("unsteady",), free=FREE, outputs=outputs, timing=()))


@pytest.fixture(scope="module")
def monte_carlo(tmp_path_factory):
    ac = Aircraft.preset("paper-table3")
    out = tmp_path_factory.mktemp("nz")
    est: dict[str, list[dict[str, float]]] = {"alpha+q": [], "alpha+q+nz": []}
    for seed in range(SEEDS):
        path = _log(ac, 500 + seed, out / f"s{seed}.ulg", topics=(*DEFAULT_WRITE, "sensor_combined"))
        for name, outputs in (("alpha+q", ("alpha", "q")), ("alpha+q+nz", ("alpha", "q", "nz"))):
            for m in identify_log(path, ac, _settings(outputs)).maneuvers:
                e = m.estimates["unsteady"]
                assert e.outputs == outputs
                est[name].append({**e.params, **{f"{k}_std": e.std_corrected[k] for k in FREE}})
        path.unlink()
    return ac, {k: {p: np.array([r[p] for r in v]) for p in v[0]} for k, v in est.items()}


@pytest.mark.slow
def test_nz_estimates_are_unbiased_and_tighter(monte_carlo):
    ac, est = monte_carlo
    truth = _truth(ac)
    lines = [f"{SEEDS} seeds, {est['alpha+q+nz']['CLa_t'].size} maneuvers; nz noise {NZ_NOISE} m/s^2",
             f"{'param':<7} {'truth':>8} {'mean a+q':>9} {'std a+q':>8} {'mean +nz':>9} {'std +nz':>8} "
             f"{'ratio':>6} {'z a+q':>6} {'z +nz':>6} {'rep/emp':>7}"]
    ratios = {}
    for k in FREE:
        a, b = est["alpha+q"][k], est["alpha+q+nz"][k]
        se = b.std(ddof=1) / np.sqrt(b.size)
        ratios[k] = b.std(ddof=1) / a.std(ddof=1)
        z = (b.mean() - truth[k]) / se
        za = (a.mean() - truth[k]) / (a.std(ddof=1) / np.sqrt(a.size))
        rep = np.median(est["alpha+q+nz"][f"{k}_std"]) / b.std(ddof=1)
        lines.append(f"{k:<7} {truth[k]:8.4f} {a.mean():9.4f} {a.std(ddof=1):8.4f} {b.mean():9.4f} "
                     f"{b.std(ddof=1):8.4f} {ratios[k]:6.3f} {za:6.2f} {z:6.2f} {rep:7.2f}")
    print("\n" + "\n".join(lines))
    for k in FREE:
        a, b = est["alpha+q"][k], est["alpha+q+nz"][k]
        se = b.std(ddof=1) / np.sqrt(b.size)
        if k in LIFT:
            z = (b.mean() - truth[k]) / se
            assert abs(z) < 3.0, f"{k}: mean {b.mean():.4f}, truth {truth[k]:.4f}, {z:.2f} standard errors"
        else:  # the log route's own 0.1-0.2 % on the moment terms, with or without nz: nz adds none
            assert abs(b.mean() - a.mean()) < 3.0 * se, f"{k}: nz moves the mean {a.mean():.4f} -> {b.mean():.4f}"
    for k in LIFT:
        assert ratios[k] < 1.0, f"{k}: std with nz / without = {ratios[k]:.3f}"


def test_outputs_setting_and_json(tmp_path):
    """alpha+q reproduces the fit without nz exactly; the JSON names the outputs; RAW_IMU (mG) gives nz."""
    ac = Aircraft.preset("paper-table3")
    path = _log(ac, 7, tmp_path / "a.tlog", fmt="tlog", highres_imu=False, raw_imu=True)
    with_nz = identify_log(path, ac, _settings(("alpha", "q", "nz")))
    assert "RAW_IMU.zacc" in with_nz.channel_sources["nz"]
    no_nz = identify_log(path, ac, _settings(("alpha", "q")))
    m3, m2 = with_nz.maneuvers[0], no_nz.maneuvers[0]
    assert m3.estimates["unsteady"].outputs == ("alpha", "q", "nz")
    assert m2.estimates["unsteady"].outputs == ("alpha", "q")
    rec = json.loads(json.dumps(m3.to_dict("a.tlog")))["models"]["unsteady"]
    assert rec["outputs"] == ["alpha", "q", "nz"] and set(rec["fit_percent"]) == {"alpha", "q", "nz"}
    assert set(rec["noise_psd"]) == {"alpha", "q", "nz"} and rec["fit_percent"]["nz"] > 50
    # The fit on alpha and q alone is the one before nz existed: the data without nz give the same numbers.
    from indicial.pipeline.identify import estimator
    d = m3.data
    assert d.nz is not None and m2.data.nz is None
    e2 = estimator(ac.with_flight(replace(ac.flight, airspeed=m2.flight["airspeed_mps"], rho=m2.flight["rho_kgm3"])),
                   "unsteady", _settings(("alpha", "q"))).fit(replace(d, nz=None))
    assert e2.params == m2.estimates["unsteady"].params
    row = no_nz.rows("x")[0]
    assert row["outputs"] == "alpha,q" and np.isnan(row["fit_nz_pct"])
    assert with_nz.rows("x")[0]["outputs"] == "alpha,q,nz"


def test_slow_nz_is_left_out(tmp_path):
    """nz at a rate the band does not allow is left out with a note; alpha and q are fitted."""
    ac = Aircraft.preset("paper-table3")
    path = _log(ac, 8, tmp_path / "b.tlog", fmt="tlog", highres_imu=False, raw_imu=True)
    s = _settings(("alpha", "q", "nz"))
    s = replace(s, band=replace(s.band, max_hz=15.0))  # 60 Hz needed: RAW_IMU's 50 Hz is too slow
    from indicial.pipeline.extract import extract_log
    ext = extract_log(path, ac, s, require=False)  # (alpha's 10 Hz AOA_SSA is too slow for it as well)
    assert "nz" not in ext.grid.values
    assert any(c.startswith("nz (RAW_IMU.zacc") and "too slow" in c for c in ext.checks)
