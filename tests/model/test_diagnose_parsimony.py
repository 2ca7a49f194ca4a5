"""Several effects hidden at once: the diagnosis names them all, prefers fewer parameters, says what
it cannot tell apart. The full pair sweep is ``python -m bench.diagnose_pairs`` (docs/DIAGNOSE_PAIRS.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from indicial.model import Aircraft, ManeuverData, full_parameters, time_response, truth_overrides
from indicial.model.diagnose import diagnose
from indicial.model.inputs import InputDesign, render
from indicial.pipeline.diagnose import run_diagnose
from indicial.pipeline.diagnose_text import conclusion
from indicial.synth.campaign import LogSpec, simulate_log

#: Strengths as bench/diagnose_pairs.py hides them (the single-effect tests' values).
STRENGTH = {"unsteady_lift": 1.0, "downwash_lag": 1.0, "input_delay": 0.06,
            "vane_offset": 1.5}
KINDS = ("3211", "doublet", "chirp", "3211", "doublet", "chirp")


@pytest.fixture(scope="module")
def ac() -> Aircraft:
    return Aircraft.preset("paper-table3")


def maneuvers(ac: Aircraft, effects: dict[str, float], seed: int) -> list:
    """Six maneuvers flown with ``effects`` in the truth; sensor noise 0.05 deg, 0.1 deg/s; 0.1-2 Hz."""
    truth = full_parameters(ac, "steady", truth_overrides(effects))
    rng = np.random.default_rng(seed)
    dt, items = 0.02, []
    for kind in KINDS:
        d = InputDesign(kind=kind, amplitude=np.deg2rad(2.0), pulse_s=0.4, duration_s=14.0, band_hz=(0.1, 2.0))
        t = np.arange(0, d.length_s + 10, dt)
        de, _ = render(d, t, 1.0)
        r = time_response(ac, truth, de, dt)
        noise = np.deg2rad([0.05, 0.1])[:, None] * rng.standard_normal((2, t.size))
        f = np.fft.rfftfreq(t.size, dt)
        band = (f >= 0.1) & (f <= 2.0)
        X = np.fft.rfft(np.vstack([de, np.stack([r.alpha, r.q]) + noise]), axis=-1)[:, band] * dt
        items.append((ManeuverData(omega=2 * np.pi * f[band], de=X[0], Y=X[1:]), ac))
    return items


def test_issue_case_input_delay_and_vane_offset_in_three_logs(tmp_path: Path, ac: Aircraft) -> None:
    # Issue 13's case: one 3211, one chirp, one doublet log, an input delay and a vane offset hidden
    # together. One at a time, a q-sensor delay fits best (delaying q against alpha looks like
    # alpha reading a little q ahead of it); the greedy search named q_sensor_delay, unsteady_lift
    # and a third surrogate. The pair search finds the two that are there.
    effects = {"input_delay": 0.02, "vane_offset": 1.0}
    paths = []
    for kind in ("3211", "chirp", "doublet"):
        spec = LogSpec(file=f"{kind}.tlog", maneuvers=(kind,) * 4, effects=effects, sigma_w=0.0, seed=2)
        simulate_log(ac, spec, tmp_path)
        paths.append(tmp_path / spec.file)
    dg = run_diagnose(paths, ac).diagnosis
    assert set(dg.named) == {"input_delay", "vane_offset"}, dg.to_dict()["candidates"][:3]
    params = {p: v["value"] for s in dg.steps for p, v in s.params.items()}
    assert params["tau_de"] == pytest.approx(0.02, abs=0.003)
    assert params["x_vane"] == pytest.approx(1.0, abs=0.15)
    assert dg.adequate and dg.misfit_final < 1.5


@pytest.mark.parametrize("pair", [("unsteady_lift", "input_delay"), ("downwash_lag", "vane_offset")])
def test_two_effects_hidden_at_once_are_both_named(ac: Aircraft, pair: tuple[str, str]) -> None:
    dg = diagnose(maneuvers(ac, {e: STRENGTH[e] for e in pair}, seed=5))
    assert set(dg.named) == set(pair), dg.to_dict()["candidates"][:3]
    assert dg.adequate, dg.band_misfit


def test_three_effects_hidden_at_once_are_all_named(ac: Aircraft) -> None:
    trio = ("input_delay", "vane_offset", "unsteady_lift")
    dg = diagnose(maneuvers(ac, {e: STRENGTH[e] for e in trio}, seed=5))
    assert set(dg.named) == set(trio), dg.to_dict()["candidates"][:3]
    assert dg.gap_shrink >= 0.9


def test_equal_sensor_delays_are_an_input_delay_and_the_shorter_explanation_wins(ac: Aircraft) -> None:
    # tau_alpha = tau_q delays both outputs alike, which is exactly an input delay: one parameter
    # explains what the two sensor delays explain with two. The two-parameter set fits no better,
    # so it must not win; and the identity is reported.
    dg = diagnose(maneuvers(ac, {"alpha_sensor_delay": 0.05, "q_sensor_delay": 0.05}, seed=5))
    assert dg.named == ("input_delay",), dg.to_dict()["steps"]
    assert dg.steps[0].params["tau_de"]["value"] == pytest.approx(0.05, abs=0.003)
    sums = [e for e in dg.equivalences if e["kind"] == "sum"]
    assert any(set(e["effects"]) == {"alpha_sensor_delay", "q_sensor_delay", "input_delay"} for e in sums), sums
    identity = next(e for e in sums if set(e["effects"]) == {"alpha_sensor_delay", "q_sensor_delay", "input_delay"})
    assert identity["r2"] > 0.9999  # exact: d/dtau of e^{-s tau} on both outputs is the sum of the two
    assert all(c == pytest.approx(1.0, abs=1e-6) for c in identity["coefficients"].values())
    assert "alpha_sensor_delay + q_sensor_delay ≈ input_delay" in conclusion(dg)
