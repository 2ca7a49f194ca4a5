"""The ensemble's widened error bars (ensemble_stats.scale_factor, ensemble_std): honest error bars are left as
they are, error bars too small by a known factor are widened to cover a truth the widening never sees."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from indicial.pipeline import schema
from indicial.pipeline.ensemble_stats import ALPHA, ensemble_std, scale_factor, summarise, with_ensemble_std
from indicial.pipeline.pooled import weighted

TRUTH = -12.0


def _groups(rng: np.random.Generator, n_groups: int, n: int, reported: float, true_sigma: float,
            bias_sigma: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """n_groups sets of n estimates of TRUTH each: noise of std ``true_sigma`` and, per estimate, a bias of std
    ``bias_sigma`` (as an aircraft's describing function per input), each reporting the error bar ``reported``."""
    v = TRUTH + rng.normal(0, true_sigma, (n_groups, n)) + rng.normal(0, bias_sigma, (n_groups, n))
    return v, np.full((n_groups, n), reported)


def _coverage(v: np.ndarray, s: np.ndarray, alpha: float = ALPHA) -> tuple[float, float]:
    """The share of estimates with TRUTH within 2 of their std, as reported and as widened per group."""
    widened = np.array([s_g * scale_factor(weighted(v_g, s_g)[2], v_g.size, alpha) for v_g, s_g in zip(v, s)])
    return float(np.mean(np.abs(v - TRUTH) <= 2 * s)), float(np.mean(np.abs(v - TRUTH) <= 2 * widened))


def test_honest_error_bars_are_left_as_they_are() -> None:
    """Estimates whose error bars are their own noise fail Cochran's test in about alpha of the groups, and
    only those are widened: the coverage stays the nominal 95 % of 2 std, not inflated."""
    rng = np.random.default_rng(1)
    v, s = _groups(rng, 4000, 3, reported=0.5, true_sigma=0.5)
    widened = [scale_factor(weighted(a, b)[2], a.size) > 1 for a, b in zip(v, s)]
    assert abs(np.mean(widened) - ALPHA) < 0.006
    raw, wide = _coverage(v, s)
    # no more estimates change than are widened: about alpha of them, so the coverage rises by at most that
    assert abs(raw - 0.954) < 0.01 and 0 <= wide - raw <= np.mean(widened) and wide < 0.97


@pytest.mark.parametrize(("n", "least"), [(3, 0.80), (6, 0.92)])
def test_error_bars_that_miss_a_bias_are_widened_to_cover_the_truth(n: int, least: float) -> None:
    """Each input's own bias, three times the noise (the error bars see the noise only): the corrected std
    holds the truth in P(|z| < 2 * 0.5 / sqrt(0.5^2 + 1.5^2)) = 47 % of the estimates; widened by the groups'
    Birge ratio where Cochran's test finds their scatter, in 92 % or more with six maneuvers per group and
    80 % with three (the ratio from two degrees of freedom is rough, and a group that passes the test by
    chance keeps its error bars). The truth never enters the widening (only the estimates' scatter about
    their weighted mean)."""
    from scipy import stats

    rng = np.random.default_rng(2)
    v, s = _groups(rng, 3000, n, reported=0.5, true_sigma=0.5, bias_sigma=1.5)
    raw, wide = _coverage(v, s)
    expected = 2 * stats.norm.cdf(2 * 0.5 / np.hypot(0.5, 1.5)) - 1
    assert abs(raw - expected) < 0.02 and wide >= least, (raw, expected, wide)


def test_scale_factor_edges() -> None:
    assert np.isnan(scale_factor(0.0, 1))
    assert scale_factor(0.5, 3) == 1.0  # scatter within the error bars: never narrowed
    assert scale_factor(50.0, 3) == pytest.approx(5.0)  # sqrt(50 / 2), p far below alpha
    assert scale_factor(50.0, 3, alpha=1e-12) == 1.0  # a stricter test finds nothing


def _table() -> pd.DataFrame:
    """Two models' fits: three at 30 m/s that disagree, one alone at 40 m/s; one flagged fit at 30 m/s."""
    rows = []
    for model, spread in (("steady", 3.0), ("unsteady", 0.0)):
        for i, (u, dv, flagged) in enumerate([(30.0, -spread, False), (30.2, 0.0, False), (29.9, spread, False),
                                             (40.0, 0.0, False), (30.1, 40.0, True)]):
            rows.append({schema.LOG: "a.tlog", schema.INDEX: i, schema.MODEL: model, schema.AIRSPEED_MPS: u,
                         schema.INPUT: "3211", schema.FLAGGED: flagged, schema.CONVERGED: True,
                         **schema.estimate_columns("Cmq", TRUTH + dv, 0.4, 0.5)})
    return pd.DataFrame(rows)


def test_the_results_table_gains_the_widened_std_beside_the_corrected_one() -> None:
    df = with_ensemble_std(_table(), ["Cmq", "Cmde"])  # Cmde: not in the table, no column
    cols = list(df.columns)
    assert cols.index(schema.std_ensemble_col("Cmq")) == cols.index(schema.std_corrected_col("Cmq")) + 1
    assert schema.std_ensemble_col("Cmde") not in df
    wide = df.set_index([schema.MODEL, schema.INDEX])[schema.std_ensemble_col("Cmq")]
    # steady at 30 m/s: values -3, 0, +3 about their mean at std 0.5: Q = 72, widened by sqrt(36) = 6
    assert wide[("steady", 0)] == pytest.approx(0.5 * 6.0) and wide[("steady", 2)] == pytest.approx(3.0)
    assert wide[("unsteady", 0)] == 0.5  # they agree: left as it was
    for model in ("steady", "unsteady"):
        assert np.isnan(wide[(model, 3)])  # alone at its conditions: nothing to check it against
        assert np.isnan(wide[(model, 4)])  # flagged: left out, as the statistics leave it out
    kept = with_ensemble_std(_table(), ["Cmq"], keep_flagged=True)
    assert kept[schema.std_ensemble_col("Cmq")].notna().sum() == 8  # the flagged one joins its group
    # the summary's group figures are the same widening
    by = summarise(_table(), ["Cmq"])["parameters"]["Cmq"]["steady"]["by_condition"]["30 m/s"]
    assert by["scale_factor"] == pytest.approx(6.0) and by["weighted_mean"] == pytest.approx(TRUTH)
    assert by["weighted_mean_std_scaled"] == pytest.approx(6.0 * 0.5 / np.sqrt(3))
    assert list(ensemble_std(_table()[_table()[schema.MODEL] == "unsteady"].iloc[:3], "Cmq")) == [0.5] * 3
