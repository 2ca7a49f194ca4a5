"""indicial on logs it did not write: JSBSim's c172p, logged as ArduPlane tlogs by pymavlink.

The logs are flown once per module (testbed/jsbsim_flights.py, ~5 s of CPU); the
truth is JSBSim's own linearisation at trim, reduced to the quasi-steady equivalents of the
model's parameters (docs/JSBSIM_VALIDATION.md). Tolerances are the issues' (#12, #13):
steady Cmq and Cmde within 10 % per maneuver; with CLq, Cmq and Cmde within 5 % per
maneuver, CLde within 25 % pooled over the three maneuvers (one maneuver's CLde scatters by
6-17 % of the truth from noise seed to seed, the pooled one by 4.9 % around -16.5 %:
``python -m bench.jsbsim_table seeds``); diagnose names CLq, and (this file's addition) with a
value within 25 % of the truth.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from testbed.jsbsim_flights import (
    FITS,
    LEAD_S,
    MANEUVERS,
    Estimates,
    Flights,
    cli_json,
    identify,
    make_flights,
    pooled,
)

# One xdist worker for the file (make test: --dist loadgroup): its module fixtures are the expensive part,
# and split over two workers each built them.
pytestmark = pytest.mark.xdist_group("jsbsim")


@pytest.fixture(scope="module")
def flights(tmp_path_factory: pytest.TempPathFactory) -> Flights:
    return make_flights(tmp_path_factory.mktemp("jsbsim"))


@pytest.fixture(scope="module")
def steady(flights: Flights) -> Estimates:
    return identify(flights, FITS["steady"])


@pytest.fixture(scope="module")
def with_clq(flights: Flights) -> Estimates:
    return identify(flights, FITS["steady + CLq"])


def _error(value: float, truth: float) -> float:
    return abs(value / truth - 1.0)


@pytest.mark.parametrize("maneuver", MANEUVERS, ids=lambda m: m.kind)
def test_inspect_finds_each_maneuver_with_its_type(flights: Flights, maneuver) -> None:
    rc, doc = cli_json(["inspect", "--json", str(flights.logs[maneuver.kind])])
    assert rc == 0
    assert {"alpha", "q", "de", "airspeed"} <= set(doc["channels"])
    (found,) = doc["maneuvers"]
    assert found["accepted"], found["reason"]
    assert found["input"] == maneuver.kind
    # the input starts LEAD_S after the log's first sample and lasts length_s (a few samples' slack)
    assert found["input_start_s"] == pytest.approx(LEAD_S, abs=0.1)
    assert found["input_end_s"] - found["input_start_s"] == pytest.approx(maneuver.length_s, abs=0.25)


@pytest.mark.parametrize("name", ["Cmq", "Cmde"])
def test_steady_model_lands_within_10_percent_on_each_maneuver(flights: Flights, steady: Estimates, name: str) -> None:
    truth = flights.truth.params()[name]
    assert set(steady) == {m.kind for m in MANEUVERS}
    for kind, est in steady.items():
        assert _error(est[name][0], truth) < 0.10, f"{kind}: {name} {est[name][0]:.3f} against {truth:.3f}"


@pytest.mark.parametrize("name", ["Cmq", "Cmde"])
def test_with_clq_cmq_and_cmde_within_5_percent_on_each_maneuver(flights: Flights, with_clq: Estimates,
                                                                  name: str) -> None:
    truth = flights.truth.params()[name]
    assert set(with_clq) == {m.kind for m in MANEUVERS}
    for kind, est in with_clq.items():
        assert _error(est[name][0], truth) < 0.05, f"{kind}: {name} {est[name][0]:.3f} against {truth:.3f}"


def test_with_clq_pooled_clde_within_25_percent(flights: Flights, steady: Estimates, with_clq: Estimates) -> None:
    truth = flights.truth.params()["CLde"]
    value, std = pooled(with_clq, "CLde")
    assert _error(value, truth) < 0.25, f"pooled CLde {value:.3f} ± {std:.3f} against {truth:.3f}"
    # and the q term is what moves it: without CLq the missing lift lands on CLde (about half the truth)
    assert pooled(steady, "CLde")[0] < value


def test_diagnose_names_clq(flights: Flights, tmp_path: Path) -> None:
    argv = ["diagnose", "--json", "--aircraft", str(flights.aircraft), "--out", str(tmp_path),
            *(str(p) for p in flights.logs.values())]
    rc, doc = cli_json(argv)
    assert rc == 0
    assert "CLq" in doc["named"]
    (step,) = [s for s in doc["steps"] if s["effect"] == "CLq"]
    value = step["params"]["CLq"]["value"]
    assert _error(value, flights.truth.CLq) < 0.25, f"CLq {value:.3f} against {flights.truth.CLq:.3f}"


@pytest.fixture(scope="module")
def with_imu(tmp_path_factory: pytest.TempPathFactory) -> Flights:
    """The same flights with the accelerometer an ArduPlane tlog carries (RAW_IMU zacc at 50 Hz)."""
    return make_flights(tmp_path_factory.mktemp("jsbsim_imu"), imu=True)


def test_defaults_on_logs_with_the_accelerometer(with_imu: Flights) -> None:
    """Issue 23's target with only ``--aircraft`` (and ``--model steady``): on the noisy logs Cmq and Cmde
    within 5 % and CLde within 25 % on each maneuver. The default fit takes nz as a third output and CLq
    beside it (``[estimator] lift_terms``): the accelerometer measures the lift that alpha alone leaves
    CLq and CLde to trade (alpha and q alone: CLde about half the truth, the steady column above)."""
    est = identify(with_imu, ["--model", "steady"])
    truth = with_imu.truth.params()
    assert set(est) == {m.kind for m in MANEUVERS}
    for kind, e in est.items():
        assert "CLq" in e and "tau_de" in e, f"{kind}: the default fit's free parameters {sorted(e)}"
        errors = {k: e[k][0] / truth[k] - 1.0 for k in ("Cmq", "Cmde", "CLde")}
        shown = ", ".join(f"{k} {100 * v:+.1f} %" for k, v in errors.items())
        assert abs(errors["Cmq"]) < 0.05 and abs(errors["Cmde"]) < 0.05 and abs(errors["CLde"]) < 0.25, \
            f"{kind}: {shown}"


def test_clde_conditional_on_clq_held_is_said(flights: Flights, with_imu: Flights) -> None:
    """Nothing silently wrong: without the accelerometer the default fit holds CLq at the paper's 0 and its
    CLde is about half the truth with an error bar that does not cover it (the steady column above), and
    each such maneuver says so in its warnings (JSON, Parquet, identify's text); with nz, where CLq is fitted
    beside it, none does, nor with --with CLq."""
    from indicial.pipeline.identify import LIFT_HELD

    def warned(fl: Flights, options: list[str]) -> dict[str, bool]:
        rc, doc = cli_json(["identify", "--json", "--aircraft", str(fl.aircraft), *options,
                            *(str(p) for p in fl.logs.values())])
        assert rc == 0
        return {m["input"]: LIFT_HELD in m["warnings"] for m in doc["maneuvers"]}

    assert set(warned(flights, FITS["steady"]).values()) == {True}
    assert set(warned(flights, FITS["steady + CLq"]).values()) == {False}
    assert set(warned(with_imu, FITS["steady"]).values()) == {False}
