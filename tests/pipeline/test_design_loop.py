"""The closed loop of issue 14: the unsteady effect the logs cannot see, the flight that would show it,
and the diagnosis that then names it.

paper-table3 with the paper's unsteady truth, three logs written by `indicial simulate` (a 3211, a
chirp and a doublet, 4 maneuvers each): diagnose names nothing and says the unsteady aerodynamics
are predicted but not detectable. `indicial design --discriminate unsteady` on those logs proposes
a flight; flown by `indicial simulate` with its simulate_args and added, diagnose names an indicial
effect with a value consistent with 1 and the gap shrinks. bench/design_loop.py runs it over 20 seeds.
"""

from __future__ import annotations

from indicial.model.detectability import INDICIAL

from testbed.design_loop import closed_loop, succeeded


def test_designed_flight_makes_the_hidden_unsteady_effect_named(tmp_path):
    # Seed 2: a case where the three logs hide the effect. Since diagnose tries every pair when no
    # single effect passes (issue 24), seed 1's logs already name downwash_lag + unsteady_lift (the
    # truth), as do 5 of seeds 1-7; see bench/design_loop.py for how often the loop succeeds.
    r = closed_loop(2, tmp_path)
    assert not set(r["before_named"]) & set(INDICIAL), r["before_conclusion"]
    assert r["before_detectable"] is False and r["before_min_detectable"] > 1.0
    assert "unsteady aerodynamics predicted, not detectable with these data" in r["before_conclusion"]
    assert r["design"]["expected_min_detectable"] <= 1.0
    assert r["indicial_named"], r["after_conclusion"]
    assert succeeded(r), r
