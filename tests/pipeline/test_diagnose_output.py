"""What `indicial diagnose` prints: units on every value, misfits that say what they are, the verdict last."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from indicial.model import Aircraft
from indicial.pipeline.cli import main
from indicial.synth.campaign import LogSpec, simulate_log


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("diag")
    spec = LogSpec(file="vane.ulg", maneuvers=("3211", "chirp", "doublet", "multisine"),
                   effects={"vane_offset": 1.5, "input_delay": 0.04}, sigma_w=0.05, seed=101)
    simulate_log(Aircraft.preset("paper-table3"), spec, tmp)
    return tmp / spec.file


@pytest.fixture(scope="module")
def doc(log: Path) -> dict:
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["diagnose", str(log), "--json"]) == 0
    return json.loads(buf.getvalue())


def test_json_carries_adequacy_the_final_misfit_and_a_units_map(doc: dict) -> None:
    assert set(doc["named"]) == {"vane_offset", "input_delay"}
    assert isinstance(doc["adequate"], bool) and doc["adequate_within"] == 1.5
    worst = max(cell["after"] for row in doc["band_misfit"].values() for cell in row.values())
    # adequate = no output and band both above 1.5 x noise and significant (a chance 1.6 is no missed effect)
    assert doc["adequate"] == (not doc["inadequate_bands"])
    assert all(b["misfit"] > 1.5 and b["p_value"] < doc["alpha"] / 6 for b in doc["inadequate_bands"])
    if worst <= 1.5:
        assert doc["adequate"]
    assert doc["worst_band"]["misfit"] == pytest.approx(worst)
    assert doc["units"]["x_vane"] == "m" and doc["units"]["tau_de"] == "s" and doc["units"]["Cmq"] == "per rad"
    last = doc["conclusion"].rsplit(" Misfit left:", 1)  # the verdict is always the last sentence
    assert len(last) == 2 and "Not seen" not in last[1] and " Misfit left:" + last[1] == " " + doc["verdict"] + "."
    # the verdict gives its reason: the bands missed with their misfit (rad/s and Hz), or why none counts
    if doc["adequate"]:
        assert "is adequate: no band both above 1.5 x the noise and significant at 0.01, the worst" in last[1]
    else:
        o, b = doc["inadequate_bands"][0]["output"], doc["inadequate_bands"][0]["band_rad_s"]
        assert f"is not adequate: {o} {b} rad/s (" in last[1] and " Hz) at " in last[1]


def test_step_misfits_chain_from_the_headline_base_to_its_final(doc: dict) -> None:
    # Issue 18: the headline (2.66 -> 1.17) and the steps (2.82 -> 1.25) were against two noise
    # estimates. Now every misfit is against the same one and the steps run end to end.
    steps = doc["steps"]
    assert steps[0]["misfit_before"] == pytest.approx(doc["misfit_base"], rel=1e-12)
    assert steps[-1]["misfit_after"] == pytest.approx(doc["misfit_final"], rel=1e-12)
    for a, b in zip(steps, steps[1:]):
        assert b["misfit_before"] == pytest.approx(a["misfit_after"], rel=1e-12)
        assert b["cv_misfit_before"] == pytest.approx(a["cv_misfit_after"], rel=1e-12)
    assert all("misfit" in k or k == "noise" for k in doc["misfits"])  # what each is computed over


def test_text_output_labels_units_and_ends_with_the_verdict(log: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["diagnose", str(log)]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    text = "\n".join(out)
    assert " m;" in next(line for line in out if "added vane_offset" in line)  # x_vane = 1.5 ± 0.02 m
    assert " s;" in next(line for line in out if "added input_delay" in line)
    assert "cross-validated" in text and "mean |residual|^2 / noise density" in text
    assert out[-1].startswith("misfit left:") and ("adequate" in out[-1])


def test_the_adequacy_threshold_is_a_diagnose_setting(log: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    strict = tmp_path / "strict.toml"
    strict.write_text("[diagnose]\nadequate_within = 1.0\n")
    assert main(["diagnose", str(log), "--json", "--settings", str(strict)]) == 0
    doc = json.loads(capsys.readouterr().out)
    cells = [(o, b, c) for o, row in doc["band_misfit"].items() for b, c in row.items()]
    missed = {(o, b) for o, b, c in cells if c["after"] > 1.0 and c["p_after"] < doc["alpha"] / len(cells)}
    assert doc["adequate_within"] == 1.0 and doc["adequate"] == (not missed)
    assert {(b["output"], b["band_rad_s"]) for b in doc["inadequate_bands"]} == missed
    bad = tmp_path / "bad.toml"
    bad.write_text("[diagnose]\nadequate_within = 0.5\n")
    assert main(["diagnose", str(log), "--settings", str(bad)]) == 2
    assert "adequate_within" in capsys.readouterr().err
