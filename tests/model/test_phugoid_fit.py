"""Fitting the 4-state model to records that end mid-phugoid: the record transient, and the truth recovered."""

import numpy as np
import pytest
from indicial.ingest.signals import maneuver_spectra
from indicial.model import (
    Aircraft,
    FlightPlan,
    ManeuverData,
    OutputErrorEstimator,
    ResponseBasis,
    evaluate,
    full_parameters,
    simulate_flight,
    time_response,
    truth_overrides,
)
from indicial.model.inputs import InputDesign
from indicial.pipeline.transform import end_trim

CHANNELS = ("de", "alpha", "q", "airspeed", "theta")
FOUR = ("CLa_t", "Cmq", "Cmde", "CLde")


@pytest.fixture(scope="module")
def ac():
    return Aircraft.preset("paper-table3")


def _grid(duration, lo=0.03, hi=1.5):
    f = np.arange(1, int(hi * duration) + 1) / duration
    return f[f >= lo]


def test_record_transform_is_the_response_plus_its_transient(ac):
    """A 30 s record of a 10 s pulse ends with the phugoid swinging (its decay takes minutes): its
    finite Fourier transform on the 1/T grid is H de + T (x(0) - x(T)), with the line through the
    ends' means, where that trim is taken, coming off too (``evaluate``'s transient_ends)."""
    p = full_parameters(ac, "steady", truth_overrides({"phugoid": 1.0}))
    dt = 0.02
    t = np.arange(0.0, 30.0 + dt / 2, dt)
    de = np.where((t > 2.0) & (t < 12.0), np.deg2rad(0.3), 0.0)
    r = time_response(ac, p, de, dt)
    x = np.stack([r.airspeed, r.alpha, r.theta, r.q])  # (u, alpha, theta, q): no sensor effects in p
    assert abs(r.airspeed[-1]) > 0.3 * np.max(np.abs(r.airspeed))  # still swinging at the end
    f = _grid(t[-1] - t[0])
    outputs = ("alpha", "q", "airspeed", "theta")
    b = ResponseBasis(omega=2 * np.pi * f, aircraft=ac)
    dx = np.repeat((x[:, 0] - x[:, -1])[:, None], f.size, axis=1)
    values = {"de": de, "alpha": r.alpha, "q": r.q, "airspeed": r.airspeed, "theta": r.theta}
    for mode in ("mean", "endpoints"):
        spec = maneuver_spectra(t, values, f, detrend=mode, trim_end_s=0.02)
        Y = np.stack([spec[o] for o in outputs])
        ends = end_trim(t, mode, 0.02)
        m = evaluate(b, p, outputs=outputs, transient=dx, transient_ends=np.full(f.size, ends))
        with_transient = np.abs(Y - m.H * spec["de"] - m.transient) / np.abs(Y).max(axis=1, keepdims=True)
        without = np.abs(Y - m.H * spec["de"]) / np.abs(Y).max(axis=1, keepdims=True)
        assert with_transient.max() < 0.01, mode
        assert without.max() > 0.2, mode


def _record(ac, design, *, seconds, sigma_w=0.0, seed=2, trim="mean"):
    """A simulated record with the 4-state truth, transformed as the pipeline does."""
    truth = full_parameters(ac, "steady", truth_overrides({"phugoid": 1.0}))
    plan = FlightPlan(designs=(design,), quiet_s=seconds, lead_s=2.0, sigma_w=sigma_w, rate_hz=50.0, pilot=False)
    s = simulate_flight(ac, plan, truth, seed=seed)
    sel = (s.time_s >= 1.0) & (s.time_s <= 1.0 + seconds)
    t = s.time_s[sel]
    f = _grid(t[-1] - t[0])
    spec = maneuver_spectra(t, {k: s.channels[k][sel] for k in CHANNELS}, f, detrend=trim)
    return truth, ManeuverData(omega=2 * np.pi * f, de=spec["de"], Y=np.stack([spec["alpha"], spec["q"]]),
                               airspeed=spec["airspeed"], theta=spec["theta"], end_trim=end_trim(t, trim, 0.5))


@pytest.mark.parametrize("trim", ["mean", "endpoints"])
def test_phugoid_fit_recovers_the_truth_where_the_two_state_fit_is_biased(ac, trim):
    """A 3-2-1-1 in a 24 s record (the phugoid, period 26 s, swinging at its end), sensor noise only."""
    design = InputDesign(kind="3211", amplitude=np.deg2rad(2.0), pulse_s=0.25)
    truth, data = _record(ac, design, seconds=24.0, trim=trim)
    two = OutputErrorEstimator(ac, model="steady", free=FOUR).fit(data)
    four = OutputErrorEstimator(ac, model="steady", free=(*FOUR, "k_phugoid", "X_u", "M_u"),
                                outputs=("alpha", "q", "airspeed", "theta")).fit(data)
    assert four.converged and four.settings["record_transients"]
    assert four.outputs == ("alpha", "q", "airspeed", "theta") and two.outputs == ("alpha", "q")
    for k in (*FOUR, "k_phugoid"):
        err = four.params[k] - truth[k]
        assert abs(err) < 3 * four.std_corrected[k] + 1e-3 * abs(truth[k]), k
        # The mean trim leaves the transform exact; the line through the ends' means is taken from noisy
        # data the model cannot follow (measured: CLde +6 %, X_u -28 %, within their error bars)
        if trim == "mean" or k != "CLde":
            assert abs(err) < 0.05 * abs(truth[k]), k
    assert abs(four.params["X_u"] - truth["X_u"]) < 3 * four.std_corrected["X_u"]
    if trim == "mean":
        assert four.params["X_u"] == pytest.approx(truth["X_u"], rel=0.05)
    # the 2-state model, blind to the speed, puts the phugoid into the elevator's lift
    assert abs(two.params["CLde"] - truth["CLde"]) > 0.2 * truth["CLde"]
    assert abs(two.params["CLde"] - truth["CLde"]) > 3 * two.std_corrected["CLde"]
    assert four.fit_percent["alpha"] > two.fit_percent["alpha"] + 5


def test_long_pulse_only_the_phugoid_fit_can_use(ac):
    """A pulse held half a phugoid period: the 2-state fit fails outright, the 4-state one recovers the short period."""
    from indicial.synth.flights import designs_for

    design = designs_for(ac, "pulse", np.random.default_rng(1))
    assert design.kind == "pulse" and 8.0 < design.pulse_s < 14.0  # pi / (sqrt(2) g / U) = 10.8 s at 47.5 m/s
    truth, data = _record(ac, design, seconds=40.0)
    two = OutputErrorEstimator(ac, model="steady", free=FOUR).fit(data)
    four = OutputErrorEstimator(ac, model="steady", free=(*FOUR, "k_phugoid", "X_u", "M_u"),
                                outputs=("alpha", "q", "airspeed", "theta")).fit(data)
    for k in ("CLa_t", "Cmq", "Cmde"):
        assert four.params[k] == pytest.approx(truth[k], rel=0.05), k
        assert abs(four.params[k] - truth[k]) < 3 * four.std_corrected[k], k
    assert four.params["X_u"] == pytest.approx(truth["X_u"], rel=0.05)
    assert four.fit_percent["airspeed"] > 95 and four.fit_percent["q"] > 90
    assert two.fit_percent["alpha"] < 50 and abs(two.params["Cmq"] / truth["Cmq"] - 1) > 0.2


def test_two_state_fit_leaves_airspeed_and_theta_out(ac):
    design = InputDesign(kind="3211", amplitude=np.deg2rad(2.0), pulse_s=0.25)
    _, data = _record(ac, design, seconds=24.0)
    est = OutputErrorEstimator(ac, model="steady", outputs=("alpha", "q", "airspeed", "theta")).fit(data)
    assert est.outputs == ("alpha", "q") and "record_transients" not in est.settings
