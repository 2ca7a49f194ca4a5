"""The discrepancy workflow on logs with one effect hidden in the truth, written by the real writers."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from indicial.model import Aircraft
from indicial.pipeline.diagnose import run_diagnose
from indicial.synth.campaign import LogSpec, simulate_log

#: effect -> (strength hidden in the truth, log format that carries it). Cmadot = -12 is twice
#: the classical tail estimate -2 a_t (S_t/S)(l_t/c)^2 deps/dalpha = -6 of this aircraft; with
#: elevator inputs alone most of it is absorbed into Cmq (the classic confounding), so its log
#: carries twice the maneuvers.
HIDDEN = {
    "unsteady_lift": (1.0, "ulg"),
    "downwash_lag": (1.0, "mcap"),
    "Cmadot": (-12.0, "ulg"),
    "input_delay": (0.06, "tlog"),
    "alpha_sensor_delay": (0.06, "mcap"),
    "q_sensor_delay": (0.06, "bin"),
    "vane_offset": (1.5, "ulg"),
    "alpha_sensor_lag": (0.08, "tlog"),
}
MANEUVERS = ("3211", "chirp", "doublet", "multisine", "3211", "doublet")


@pytest.fixture(scope="module")
def aircraft() -> Aircraft:
    return Aircraft.preset("paper-table3")


def _log(tmp: Path, aircraft: Aircraft, name: str, effects: dict, fmt: str, seed: int) -> Path:
    repeats = 2 if "Cmadot" in effects else 1
    spec = LogSpec(file=f"{name}.{fmt}", maneuvers=MANEUVERS * repeats, effects=effects, sigma_w=0.05, seed=seed)
    simulate_log(aircraft, spec, tmp)
    return tmp / spec.file


@pytest.mark.parametrize("effect", sorted(HIDDEN))
def test_hidden_effect_is_named_first_and_the_gap_shrinks(tmp_path, aircraft, effect):
    value, fmt = HIDDEN[effect]
    path = _log(tmp_path, aircraft, effect, {effect: value}, fmt, seed=100 + sorted(HIDDEN).index(effect))
    result = run_diagnose([path], aircraft, out_dir=tmp_path / "out")
    dg, doc = result.diagnosis, result.to_dict()
    assert dg.named and dg.named[0] == effect, doc["candidates"][:3]
    assert dg.gap_shrink >= 0.7, (dg.misfit_base, dg.misfit_final)
    if effect not in HARD_TO_LOCATE:  # tracked by test_a_weak_effect_is_located_too
        assert doc["where"], "the base model's disagreement must be located"
    assert (tmp_path / "out" / "diagnose.html").exists() and (tmp_path / "out" / "diagnose_overlay.png").exists()


#: Effects named with the gap shrinking, but located in no band since records keep the log's quiet data
#: after the input (issue 22): Cmadot's misfit (1.08 x noise over 12-30 s records; 1.13 and a q band
#: at 2.2 x over the old 10 s records) spreads over more lines of noise and no band reaches 2 x.
HARD_TO_LOCATE = ("Cmadot",)


@pytest.mark.xfail(strict=True, reason="band misfits are diluted by the quiet data of full-length records; "
                                        "locate() should judge bands on the lines the response fills")
@pytest.mark.parametrize("effect", HARD_TO_LOCATE)
def test_a_weak_effect_is_located_too(tmp_path, aircraft, effect):
    value, fmt = HIDDEN[effect]
    path = _log(tmp_path, aircraft, effect, {effect: value}, fmt, seed=100 + sorted(HIDDEN).index(effect))
    assert run_diagnose([path], aircraft).to_dict()["where"]


def test_base_model_data_name_nothing(tmp_path, aircraft):
    path = _log(tmp_path, aircraft, "null", {}, "bin", seed=7)
    result = run_diagnose([path], aircraft)
    dg, doc = result.diagnosis, result.to_dict()
    assert dg.named == (), doc["steps"]
    assert "no significant missing effect" in doc["conclusion"]


def test_hidden_CLq_is_named_with_its_value_and_the_prior_beside_it(tmp_path, aircraft):
    # The tail's CLq of this aircraft (2 V_H CLa_t = 3.85), hidden in a tlog by the real writer.
    value = aircraft.predicted_CLq
    path = _log(tmp_path, aircraft, "clq", {"CLq": value}, "tlog", seed=131)
    dg = run_diagnose([path], aircraft).diagnosis
    assert dg.named[:1] == ("CLq",), dg.to_dict()["candidates"][:3]
    est = dg.steps[0].params["CLq"]
    assert abs(est["value"] - value) < max(3 * est["std"], 0.15 * value), est
    assert est["predicted"] == pytest.approx(aircraft.predicted_CLq)  # the geometry's value, beside the fit
    assert not dg.unphysical


def test_outputs_are_one_set_and_the_page_says_if_the_model_is_adequate(tmp_path, aircraft, monkeypatch):
    from indicial.pipeline import diagnose

    path = _log(tmp_path, aircraft, "delay", {"input_delay": 0.06}, "tlog", seed=11)
    out = tmp_path / "out"
    out.mkdir()
    (out / "diagnose_detectability.png").write_bytes(b"from an older run")
    result = run_diagnose([path], aircraft, out_dir=out)
    doc = result.to_dict()
    page = (out / "diagnose.html").read_text()
    verdict = "adequate: no band both above" if doc["adequate"] else "not adequate: "
    assert f"Misfit left {doc['misfit_final']:.2f} x noise" in page and f"the named model is {verdict}" in page
    assert re.search(r"<td>tau_de = [0-9.]+ ± [0-9.e-]+ s</td>", page)  # the step's value with its unit
    if "detectability" not in doc:  # an older run's figure does not stay beside this run's report
        assert not (out / "diagnose_detectability.png").exists()
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(diagnose, "_html", interrupted)  # Ctrl-C while the page is drawn, after the figures
    other = _log(tmp_path, aircraft, "other", {"input_delay": 0.03}, "tlog", seed=12)  # other figures, other JSON
    with pytest.raises(KeyboardInterrupt):
        run_diagnose([other], aircraft, out_dir=out)
    assert {p.name: p.read_bytes() for p in out.iterdir() if not p.name.startswith(".")} == before
