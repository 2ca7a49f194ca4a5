"""identify weighted across outputs: each fit is made per output too and the shift joins its error bars."""

from __future__ import annotations

import json

import pytest
from indicial.pipeline.cli import main

from ..conftest import SAMPLES


def _fits(argv: list[str], capsys: pytest.CaptureFixture[str]) -> list[dict]:
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    return [m["models"]["steady"] for m in doc["maneuvers"] if m.get("models")]


def test_the_shift_is_that_from_the_default_fit_and_joins_the_error_bar(tmp_path, capsys):
    """The shift each across-output fit reports is its distance from the per-output fit, the default,
    of the same record (a second run here, not the first's own numbers), and its corrected std holds it."""
    cfg = tmp_path / "across.toml"
    cfg.write_text('[estimator]\nnoise_weighting = "across_outputs"\nmodels = ["steady"]\n', encoding="utf-8")
    log = str(SAMPLES / "cruise_d.mcap")
    across = _fits(["identify", log, "--json", "--settings", str(cfg)], capsys)
    per = _fits(["identify", log, "--json", "--model", "steady"], capsys)
    assert len(across) == len(per) >= 3
    for a, p in zip(across, per):
        assert p["weighting_shift"] is None
        shift = a["weighting_shift"]
        assert set(shift) == set(a["params"])
        for k, d in shift.items():
            assert d == pytest.approx(a["params"][k]["value"] - p["params"][k]["value"], rel=1e-6, abs=1e-9)
            assert a["params"][k]["std_corrected"] >= abs(d)
        moved = [k for k, d in shift.items() if abs(d) > 1e-6 * abs(a["params"][k]["value"])]
        assert moved  # the two weightings do differ on these logs


def test_without_the_shift_the_same_fit_keeps_its_own_error_bars(tmp_path, capsys):
    """``weighting_shift = false``: the same across-output estimates, their corrected std without d (the
    shifted run's std^2 = this one's + d^2), no shift in the JSON."""
    log = str(SAMPLES / "cruise_d.mcap")
    fits = {}
    for shift in (True, False):
        cfg = tmp_path / f"across_{shift}.toml"
        cfg.write_text('[estimator]\nnoise_weighting = "across_outputs"\nmodels = ["steady"]\n'
                       f"weighting_shift = {str(shift).lower()}\n", encoding="utf-8")
        fits[shift] = _fits(["identify", log, "--json", "--settings", str(cfg)], capsys)
    for a, b in zip(fits[True], fits[False]):
        assert b["weighting_shift"] is None
        for k, d in a["weighting_shift"].items():
            assert b["params"][k]["value"] == pytest.approx(a["params"][k]["value"], rel=1e-12)
            assert a["params"][k]["std_corrected"] ** 2 == pytest.approx(
                b["params"][k]["std_corrected"] ** 2 + d**2, rel=1e-6)
