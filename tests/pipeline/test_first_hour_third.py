"""Issue 25, a new user's first hour (third round): verdicts that could not be tested say so and why,
outputs checked before the work, skipped files listed per folder, windows on the autopilot's clock."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
from indicial.pipeline.cli import main
from indicial.pipeline.ensemble_stats import summarise

from ..conftest import SAMPLES

A = SAMPLES / "cruise_a.bin"
NAN = re.compile(r"\bnan\b", re.I)


def rows(inputs, *, flagged=False, models=("steady",)):
    rng = np.random.default_rng(1)
    out = []
    for m in models:
        for i, kind in enumerate(inputs):
            out.append({"model": m, "input": kind, "airspeed_mps": 47.0, "log": "a.bin", "index": i,
                        "flagged": flagged, "Cmq_value": -18 + rng.normal(0, 0.3), "Cmq_std": 0.3,
                        "Cmq_std_corrected": 0.3})
    return pd.DataFrame(out)


# -- 2. a problem that cannot be tested reads "not tested: <reason>" -------------------------


def test_one_input_type_is_not_tested_not_not_found():
    v = summarise(rows(["doublet"] * 6), ["Cmq"])["verdicts"]
    p3 = v["3_input_dependence"]["steady"]
    assert p3["tested"] == [] and p3["not_tested"] == {"Cmq": "one input type (doublet n = 6)"}
    line = v["reading"][2]
    assert "steady: not tested: one input type (doublet n = 6)" in line and "not found" not in line, line
    assert "not found" in v["reading"][0]  # problem 1 was tested (six at one airspeed)


def test_every_fit_flagged_says_why_nothing_was_tested():
    v = summarise(rows(["doublet", "3211", "chirp"], flagged=True), ["Cmq"])["verdicts"]
    for line in v["reading"]:
        assert "steady: not tested: 0 usable fits of 3 (the others flagged; --keep-flagged keeps them)" in line, line
        assert not line.endswith(" - "), line


def test_one_usable_fit_is_not_tested():
    df = rows(["doublet", "3211"])
    df.loc[1, "flagged"] = True
    v = summarise(df, ["Cmq"])["verdicts"]
    assert "not tested: 1 usable fit of 2" in v["reading"][1]


def test_ensemble_of_one_log_reports_untestable_input_dependence(tmp_path, capsys):
    """cruise_a: one doublet pair and one each of 3211, chirp, multisine: problem 3 cannot be tested."""
    out = tmp_path / "ens"
    assert main(["ensemble", str(A), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    p3 = next(line for line in text.splitlines() if line.startswith("Problem 3"))
    assert "not tested: fewer than 2 input types with 2 or more estimates each" in p3 and "not found" not in p3, p3
    html = (out / "report.html").read_text()
    assert not NAN.search(html), NAN.search(html)
    assert "not tested" in html
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdicts"]["3_input_dependence"]["unsteady"]["not_tested"]["Cmq"].startswith("fewer than 2")
