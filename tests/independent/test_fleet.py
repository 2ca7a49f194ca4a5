"""indicial on aircraft nobody here designed: a fast subset of JSBSim's fleet (issue 22 item 7).

testbed/jsbsim_fleet.py trims JSBSim's own aircraft, takes the truth from its
linearisation, flies maneuvers sized to each short period and logs them as an autopilot would
(held servo output in integer PWM, the surface 10-40 ms behind it), as tlogs (pymavlink's encoder)
and DataFlash .bin files (the module's own writer). Here: one light and one heavy aircraft, the
3211 (and the light and the heavy one's chirps), both formats, clean and noisy; ``bench.fleet`` runs the whole
fleet (docs/FLEET.md).

Tolerances are the issue's: with only ``--aircraft FILE`` (no windows, no settings) and
``--model steady`` every maneuver is identified, and M_alpha, M_q, M_de, Z_alpha are within 5 % of
the truth on clean logs and 10 % on noisy ones. Cases that fail on today's code are marked
``xfail(strict=True)`` with the reason measured (docs/FLEET.md); a fix that makes one pass turns
the mark into a failure, to be removed.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from testbed import jsbsim_fleet as fleet

# One xdist worker for the file (make test: --dist loadgroup): its module fixtures are the expensive part,
# and split over two workers each built them.
pytestmark = pytest.mark.xdist_group("fleet")

LIGHT, MIDDLE, HEAVY = "J3Cub", "737", "B747"
CASES = {LIGHT: ("3211", "chirp"), MIDDLE: ("3211",), HEAVY: ("3211", "chirp")}

#: Today's failures (``python -m bench.fleet``, docs/FLEET.md), by (aircraft, maneuver, variant, format).
_J3CUB = ("J3Cub chirp: identified (M_q, M_de within 4.7 %, Z_alpha within 1.1 %), but M_alpha 7.8-16.7 % low "
          "(tlog and bin alike); docs/FLEET.md's study: half the amplitude brings the clean chirp to +1.6 % (JSBSim's "
          "J3Cub is not linear over the input: its propwash pitching-moment table kinks at alpha -0.57 deg, 0.28 deg "
          "above the 60 kt trim, its lift table at 0), and the linear twin (the truth's own 2-state model, logged "
          "alike) comes out within 0.6 %")
_J3CUB_3211 = ("J3Cub clean 3211: M_q -6.0 % on the airspeed's own time (the default, pipeline.speed_time), -4.8 % on "
               "the clock ([records] airspeed_time = false), +1.1 % at half the amplitude (docs/FLEET.md's study): "
               "JSBSim's J3Cub is not linear over the input (its tables kink at alpha -0.57 and 0 deg), and its "
               "elevator's moment is that of the propeller-induced dynamic pressure (qbar-induced-psf), which does "
               "not fall with the free stream's as the time map assumes; the 2-state twin whose derivatives follow "
               "the logged speed comes out +1.3 % on the airspeed's time, +2.5 % on the clock")
XFAIL: dict[tuple[str, str, str, str], str] = {
    **{(LIGHT, "chirp", v, f): _J3CUB for v in ("clean", "noisy") for f in ("tlog", "bin")},
    **{(LIGHT, "3211", "clean", f): _J3CUB_3211 for f in ("tlog", "bin")}}


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> dict[str, fleet.Flights]:
    root = tmp_path_factory.mktemp("fleet")
    return {name: fleet.make_flights(root / name, fleet.BY_NAME[name], kinds=kinds) for name, kinds in CASES.items()}


def _cases() -> list:
    out = []
    for name, kinds in CASES.items():
        for kind in kinds:
            for variant in ("clean", "noisy"):
                for fmt in ("tlog", "bin"):
                    key = (name, kind, variant, fmt)
                    marks = [pytest.mark.xfail(strict=True, reason=XFAIL[key])] if key in XFAIL else []
                    out.append(pytest.param(key, id="-".join(key), marks=marks))
    return out


@pytest.mark.parametrize("case", _cases())
def test_identified_within_the_issue_tolerance(flights: dict[str, fleet.Flights], case: tuple[str, ...]) -> None:
    name, kind, variant, fmt = case
    fl = flights[name]
    out = fleet.identify_log(fl.logs[(kind, variant, fmt)], fl.aircraft)
    assert out.identified, f"{name} {kind} {variant} {fmt}: nothing identified: {out.reason}"
    truth = fl.truth.dimensional()
    errors = {k: out.derivatives[k] / truth[k] - 1.0 for k in fleet.CHECKED}
    shown = ", ".join(f"{k} {100 * e:+.1f} %" for k, e in errors.items())
    assert all(abs(e) < fleet.TOLERANCE[variant] for e in errors.values()), f"{name} {kind} {variant} {fmt}: {shown}"


def _params(out: fleet.Outcome) -> dict[str, float]:
    (res,) = next(m for m in out.doc["maneuvers"] if m.get("models"))["models"].values()
    return {k: float(v["value"]) for k, v in res["params"].items() if v.get("value") is not None}


def test_heavy_chirp_on_the_airspeeds_own_time(flights: dict[str, fleet.Flights], tmp_path: Path) -> None:
    """The B747's 75 s chirp swings its speed by some 4 % (its slow first cycles excite the phugoid):
    the derivatives scale with V and V^2, and a fit on the clock averages a response whose gain falls
    as the aircraft slows. On the airspeed's own time (``pipeline.speed_time``, the default) the clean
    chirp's Cmq and Cmde come out within 2 % and the fitted delay near the surface's 20 ms lag; on the
    clock (``[records] airspeed_time = false``) Cmq is 5.8 % low, CLde 38 % and the delay 12 ms
    (measured; a 2-state twin whose derivatives follow JSBSim's logged speed gives the same)."""
    fl = flights[HEAVY]
    log = fl.logs[("chirp", "clean", "tlog")]
    clock = tmp_path / "clock.toml"
    clock.write_text("[records]\nairspeed_time = false\n", encoding="utf-8")
    on_tau, on_clock = (_params(fleet.identify_log(log, fl.aircraft, ("--model", "steady", *extra)))
                        for extra in ((), ("--settings", str(clock))))
    t = fl.truth
    err = {k: on_tau[k] / getattr(t, k) - 1 for k in ("Cmq", "Cmde", "CLde")}
    err_clock = {k: on_clock[k] / getattr(t, k) - 1 for k in ("Cmq", "Cmde", "CLde")}
    assert abs(err["Cmq"]) < 0.02 and abs(err["Cmde"]) < 0.02 and abs(err["CLde"]) < 0.25, err
    assert 0.015 < on_tau["tau_de"] < 0.035, on_tau["tau_de"]  # the surface lags the output by 20 ms
    # what the time map takes away: on the clock the stiff terms barely move, the weak ones do
    assert err_clock["Cmq"] < -0.04 and err_clock["CLde"] < -0.3 and on_clock["tau_de"] < 0.015, (err_clock, on_clock)


def test_truth_is_the_aircrafts_own(flights: dict[str, fleet.Flights]) -> None:
    """The two aircraft are a light and a heavy one, each with a stable, distinct short period."""
    light, heavy = flights[LIGHT], flights[HEAVY]
    assert light.trim.mass < 1000 < 100_000 < heavy.trim.mass
    for fl in (light, heavy):
        t = fl.truth
        assert t.M_alpha < 0 and t.M_q < 0 and t.M_de < 0 and t.Z_alpha < 0
        assert t.omega_sp > 0 and t.zeta_sp > 0
        assert t.de_slope > 0 and t.throw_deg > 0
    assert light.truth.omega_sp > 3 * heavy.truth.omega_sp
    # the pulse unit follows the short period
    assert heavy.maneuvers["3211"].unit_s > 3 * light.maneuvers["3211"].unit_s


def test_truncation_against_the_phugoid_it_leaves_out() -> None:
    """``truncation``: zero for a short period decoupled from speed; for a textbook 4-state aircraft
    (speed, alpha, q, theta) the phugoid's share of q/de at omega falls as (omega_ph / omega)^2, so
    it is about four times smaller an octave up; and it is what |H_2 / H_long - 1| is at that line."""
    Zu, Xu, Xa, g, U = -0.2, -0.04, 5.0, 9.81, 50.0
    Za, Ma, Mq, Zde, Mde = -2.0, -20.0, -4.0, -0.2, -18.0
    #          u           alpha      q     theta
    A = np.array([[Xu, Xa, 0.0, -g], [Zu / U, Za, 1.0, 0.0], [0.0, Ma, Mq, 0.0], [0.0, 0.0, 1.0, 0.0]])
    b = np.array([0.0, Zde, Mde, 0.0])
    wsp = math.sqrt(Za * Mq - Ma)
    lon, short = [0, 1, 2, 3], [1, 2]
    decoupled = A.copy()
    decoupled[1, 0] = decoupled[0, 1] = 0.0
    assert fleet.truncation(decoupled, b, lon, short, wsp) < 1e-12
    low = fleet.truncation(A, b, lon, short, wsp, band=(0.25, 0.25), points=1)
    high = fleet.truncation(A, b, lon, short, wsp, band=(0.5, 0.5), points=1)
    assert 0.01 < low and 3.0 < low / high < 5.0
    w = 0.25 * wsp
    h2 = np.linalg.solve(1j * w * np.eye(2) - A[np.ix_(short, short)], b[short])
    hl = np.linalg.solve(1j * w * np.eye(4) - A, b)[short]
    assert low == pytest.approx(float(np.max(np.abs(h2 / hl - 1))), rel=1e-12)


def test_bin_reads_with_pymavlink(flights: dict[str, fleet.Flights]) -> None:
    """The DataFlash writer's output is what pymavlink's DFReader reads, record for record."""
    from indicial.ingest.ardupilot import import_mavutil

    mavutil = import_mavutil()
    fl = flights[HEAVY]
    path = fl.logs[("3211", "noisy", "bin")]
    tlog = fl.logs[("3211", "noisy", "tlog")]
    df = mavutil.mavlink_connection(str(path))
    counts: dict[str, int] = {}
    params: dict[str, float] = {}
    pitch, rcou, gyr = [], [], []
    ch = fl.plane.servo.channel
    while (msg := df.recv_msg()) is not None:
        t = msg.get_type()
        counts[t] = counts.get(t, 0) + 1
        if t == "PARM":
            params[msg.Name] = msg.Value
        elif t == "ATT":
            pitch.append(msg.Pitch)
        elif t == "RCOU":
            rcou.append(getattr(msg, f"C{ch}"))
        elif t == "IMU":
            gyr.append((msg.TimeUS, msg.GyrY))
    assert {"FMT", "PARM", "MSG", "MODE", "IMU", "ATT", "AOA", "RCOU", "ARSP", "BARO"} <= set(counts)
    assert counts["IMU"] == counts["ATT"] == counts["AOA"] == counts["RCOU"]
    assert params[f"SERVO{ch}_FUNCTION"] == 19
    assert params[f"SERVO{ch}_TRIM"] == fl.plane.servo.pwm_trim
    # the same samples as the tlog's SERVO_OUTPUT_RAW and ATTITUDE (which pymavlink also reads)
    tl = mavutil.mavlink_connection(str(tlog))
    servo, att = [], []
    while (msg := tl.recv_msg()) is not None:
        if msg.get_type() == "SERVO_OUTPUT_RAW":
            servo.append(getattr(msg, f"servo{ch}_raw"))
        elif msg.get_type() == "ATTITUDE":
            att.append(math.degrees(msg.pitch))
    df.close()
    tl.close()
    assert rcou == servo
    np.testing.assert_allclose(pitch, att, atol=0.006)  # ATT.Pitch is in centidegrees
    t_us = np.array([g[0] for g in gyr])
    assert np.all(np.diff(t_us) == round(1e6 / fl.plane.log_hz))


def test_logs_hold_the_servo_output(flights: dict[str, fleet.Flights], tmp_path: Path) -> None:
    """The elevator PWM changes only on the autopilot's loop ticks and is an integer; the maneuver
    is where the generator put it (inspect, on the light aircraft's clean 3211)."""
    from testbed.jsbsim_flights import cli_json

    fl = flights[LIGHT]
    rc, doc = cli_json(["inspect", "--json", str(fl.logs[("3211", "clean", "tlog")])])
    assert rc == 0
    assert {"alpha", "q", "de", "airspeed"} <= set(doc["channels"])
    starts = [m["input_start_s"] for m in doc["maneuvers"]]
    assert any(abs(s - fl.lead_s) < 0.15 for s in starts), (starts, fl.lead_s)


@pytest.mark.parametrize("reversed_", [False, True])
def test_surface_follows_the_integer_pwm_it_logs(reversed_: bool) -> None:
    """The airframe gets the whole microseconds the log holds: each surface level is the trim's plus
    the deflection of the logged PWM's change from the trim's pulse (the two slopes either side of
    SERVOn_TRIM), so the log carries no rounding error an autopilot's servo does not have. A slow
    chirp of under 4 us either side of the trim's pulse: an unrounded surface would differ from it by
    up to half a us."""
    servo = fleet.Servo(pwm_min=1000, pwm_trim=1520, pwm_max=2000, reversed=reversed_)
    plane = fleet.Plane(model="test", kts=100, ft=0, log_hz=50, loop_hz=100, lag_s=0.0, servo=servo)
    throw, de_trim = 20.0, math.radians(-0.0123)
    man = fleet.Maneuver(kind="chirp", amplitude_rad=math.radians(0.15), f0_hz=0.3, f1_hz=1.0, duration_s=4.0)
    n = 6 * fleet.SIM_HZ
    out, surface = fleet.servo_and_surface(plane, de_trim, man, 1.0, n, throw)
    pwm = fleet.pwm_of(plane, throw, out)
    per_tick = fleet.SIM_HZ // plane.loop_hz
    held = surface[::per_tick]  # the surface over each loop tick (no lag): the tick's output
    trim_pwm = int(fleet.pwm_of(plane, throw, np.array([de_trim]))[0])
    expect = de_trim + fleet.deflection_of(plane, throw, pwm[: held.size] - trim_pwm, trim_pwm)
    np.testing.assert_allclose(held, expect, rtol=0, atol=1e-15)
    # the chirp crosses several microseconds, both sides of SERVOn_TRIM
    assert np.ptp(pwm) >= 6 and pwm.min() < servo.pwm_trim < pwm.max()
    # the level per microsecond follows the side of SERVOn_TRIM the pulse is on
    up = 1 if not reversed_ else -1
    step_hi = fleet.deflection_of(plane, throw, np.array([up]), 1700)[0]
    step_lo = fleet.deflection_of(plane, throw, np.array([up]), 1300)[0]
    assert step_hi == pytest.approx(math.radians(throw / 480)) and step_lo == pytest.approx(math.radians(throw / 520))
    # at trim the surface is the trim's exactly
    assert np.all(surface[: per_tick * 100] == de_trim)


def test_the_steps_refined_on_the_linear_twin_of_a_doublet(tmp_path: Path) -> None:
    """The T37's doublet through the truth's own 2-state model (JSBSim's linearisation: nothing the model
    lacks), logged as the fleet logs it (100 Hz, the output held at 400 Hz, 10 ms lag, integer PWM): its
    three edges fall 0, 4.4 and 9.4 ms before their samples, which no single delay takes up. As logged the
    derivatives are 7-9 % off; with each step's time refined from the response (the default) within 3 %,
    the fitted delay the surface's 10 ms, and the fit says where it put each step."""
    plane = fleet.BY_NAME["T37"]
    fdm = fleet.trimmed(plane)
    tr = fleet.trim_of(fdm, plane.model)
    truth = fleet.truth_at_trim(fdm, tr)
    aircraft = tmp_path / "T37.toml"
    fleet.aircraft_toml(aircraft, tr, truth)
    man = fleet.maneuvers(truth)["doublet"]
    rec = fleet.linear_twin(plane, truth, man, fleet.fly(plane, truth, man))
    log = tmp_path / "twin.tlog"
    fleet.write_tlog(log, plane, rec, fleet.sense(plane, truth, rec, 0, 0.0))
    off = tmp_path / "as_logged.toml"
    off.write_text("[estimator]\nrefine_steps = false\n", encoding="utf-8")
    T = truth.dimensional()
    refined, as_logged = (fleet.identify_log(log, aircraft, ("--model", "steady", *extra))
                          for extra in ((), ("--settings", str(off))))
    err = {k: refined.derivatives[k] / T[k] - 1 for k in ("M_alpha", "M_q", "M_de")}
    err_logged = {k: as_logged.derivatives[k] / T[k] - 1 for k in ("M_alpha", "M_q", "M_de")}
    assert all(abs(e) < 0.03 for e in err.values()), err
    assert all(abs(e) > 0.06 for e in err_logged.values()), err_logged
    model = next(m for m in refined.doc["maneuvers"] if m.get("models"))["models"]["steady"]
    assert model["params"]["tau_de"]["value"] == pytest.approx(plane.lag_s, abs=0.002)
    steps = model["input_steps"]
    # half the 100 Hz interval, on the airspeed's own time (pipeline.speed_time): times V / V_mean, which the
    # logged speed's float resolution holds within 1e-5 of 1 on the twin's constant speed
    assert len(steps["shift_s"]) == 3 and all(h == pytest.approx(0.005, rel=1e-4) for h in steps["half_width_s"])
    logged = next(m for m in as_logged.doc["maneuvers"] if m.get("models"))["models"]["steady"]
    assert logged["input_steps"] is None  # refine_steps = false: the input as logged


def test_trim_stays_trimmed_with_a_turboprop() -> None:
    """Flown with no input from its trim, the DHC6 (two turboprops) stays there: JSBSim's trim and the
    elevator map's FCS steps left its engines at a spool state of their own (N1 falling from 94.5 to 60 %
    on the next step, the thrust halving), and the aircraft flew a 1.4 m/s, 1.2 deg phugoid through
    every quiet trim until ``elevator_map`` settled the engines at the trim's controls."""
    plane = fleet.BY_NAME["DHC6"]
    fdm = fleet.trimmed(plane)
    truth = fleet.truth_at_trim(fdm, fleet.trim_of(fdm, plane.model))
    man = fleet.maneuvers(truth)["doublet"]
    rec = fleet.fly(plane, truth, replace(man, amplitude_rad=0.0))
    c = rec.columns
    speed_change = float(np.ptp(c["vt"]))
    q_deg_s = math.degrees(float(np.max(np.abs(c["q"]))))
    theta_deg = math.degrees(float(np.ptp(c["theta"])))
    assert speed_change < 0.1 and q_deg_s < 0.1 and theta_deg < 0.1, (speed_change, q_deg_s, theta_deg)


@pytest.mark.parametrize(("name", "inconsistent"), [(LIGHT, True), ("c172p", False)])
def test_the_ensemble_sees_an_aircraft_that_is_not_linear_over_its_maneuvers(name: str, inconsistent: bool,
                                                                           tmp_path: Path) -> None:
    """No residual test of the J3Cub doublet's own fit sees its non-linearity (its describing function fits its
    noisy data to the noise; docs/FLEET_COVERAGE.md: Cmq 21 standard errors off over 8 seeds, every fit sound),
    but its 3211, doublet and chirp at one trim disagree beyond their corrected error bars: ``indicial
    ensemble`` with only --aircraft finds problem 1 in its pitching-moment derivatives. The c172p's three,
    linear over the same inputs, agree (docs/FLEET.md's last table: the J3Cub alone of the fleet).

    Its results table's widened error bars (``<param>_std_ensemble``, the Birge ratio where the maneuvers
    disagree) then hold JSBSim's truth in more (maneuver, derivative) pairs than the corrected std do, and
    lose none; the c172p's are its corrected std unchanged."""
    from indicial.pipeline import schema
    from indicial.pipeline.store import read_results

    from testbed.jsbsim_flights import cli_json

    fl = fleet.make_flights(tmp_path / name, fleet.BY_NAME[name], variants=("noisy",), formats=("tlog",))
    cfg = tmp_path / "steady.toml"
    cfg.write_text('[estimator]\nmodels = ["steady"]\n', encoding="utf-8")
    rc, doc = cli_json(["ensemble", *map(str, fl.logs.values()), "--aircraft", str(fl.aircraft),
                        "--out", str(tmp_path / "ensemble"), "--settings", str(cfg), "--json"])
    assert rc == 0 and doc["n_maneuvers"] == 3
    v = doc["verdicts"]["1_scatter_under_similar_conditions"]["steady"]
    assert set(v["tested"]) >= {"Cmq", "Cmde"}
    assert v["present"] is inconsistent, v
    if inconsistent:
        assert {"Cmq", "Cmde"} & set(v["parameters"]), v
    df = read_results(tmp_path / "ensemble" / "results.parquet")
    t = fl.truth
    truth = {"Cmq": t.Cmq, "Cmde": t.Cmde, "CLde": t.CLde, "CLa": t.CLa_tot, **t.dimensional()}
    held = {}
    for col in (schema.std_corrected_col, schema.std_ensemble_col):
        held[col] = {(i, k) for k, tv in truth.items() for i, (value, std) in
                     enumerate(zip(df[schema.value_col(k)], df[col(k)])) if abs(value - tv) <= 2 * std}
    if inconsistent:
        assert held[schema.std_corrected_col] < held[schema.std_ensemble_col], held
    else:
        for k in truth:
            assert list(df[schema.std_ensemble_col(k)]) == list(df[schema.std_corrected_col(k)]), k


def test_a_short_period_near_the_phugoid_is_said(flights: dict[str, fleet.Flights], tmp_path: Path) -> None:
    """The MD11's short period lies 7 times above its phugoid, and the truth's own 2-state block is 5.9 % off
    its whole longitudinal linearisation (``truncation``): its 3211's fit says so, with about that share
    (3 (omega_ph / omega_sp)^2 from Lanchester's phugoid and the fitted short period), where the B747's and
    the 737's (ratios 15 and 18, truncation 1.1 and 0.8 %) say nothing."""
    import re

    md11 = fleet.make_flights(tmp_path, fleet.BY_NAME["MD11"], kinds=("3211",), variants=("clean",),
                              formats=("tlog",))
    assert md11.truth.truncation > 0.04

    def notes(fl: fleet.Flights, log: Path) -> list[str]:
        o = fleet.identify_log(log, fl.aircraft)
        assert o.identified, o.reason
        (m,) = [m for m in o.doc["maneuvers"] if m.get("models")]
        return [w for w in m["warnings"] if "times the phugoid's frequency" in w]

    (said,) = notes(md11, md11.logs[("3211", "clean", "tlog")])
    share = float(re.search(r"leaves out about (\d+) %", said).group(1)) / 100
    assert 0.67 * md11.truth.truncation < share < 1.5 * md11.truth.truncation, (share, md11.truth.truncation)
    for name in (MIDDLE, HEAVY):
        fl = flights[name]
        assert fl.truth.truncation < 0.02
        assert notes(fl, fl.logs[("3211", "clean", "tlog")]) == []


def test_no_fit_of_the_light_aircraft_out_of_tolerance_goes_unmarked(tmp_path: Path) -> None:
    """Nothing silently wrong on the fleet's kinked aircraft: each of the J3Cub's default fits outside the
    issue's tolerance (its strict xfails above, and its doublets) is flagged or model-inadequate, carries a
    warning that conditions it, sits in a set of maneuvers the ensemble finds inconsistent (problem 1), or has
    corrected error bars that hold the truth (``jsbsim_fleet.mark``; bench.fleet counts the whole fleet)."""
    fl = fleet.make_flights(tmp_path / LIGHT, fleet.BY_NAME[LIGHT], formats=("tlog",))
    truth = fl.truth.dimensional()
    inconsistent = {v: bool(fleet.ensemble_verdicts(fl, v, tmp_path / f"ensemble_{v}")[fleet.PROBLEMS[0][0]]
                            .get("present")) for v in ("clean", "noisy")}
    marks = {}
    for (kind, variant, _), log in fl.logs.items():
        o = fleet.identify_log(log, fl.aircraft)
        assert o.identified, o.reason
        if not fleet.within(o, truth, variant):
            marks[(kind, variant)] = fleet.mark(o, truth, variant, inconsistent[variant])
    assert len(marks) >= 3, marks  # the doublets and the noisy chirp at least (docs/FLEET.md)
    assert "unmarked" not in marks.values(), marks
