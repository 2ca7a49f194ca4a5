"""``[band] over_phugoid``: the 2-state fits' band starts above the phugoid (``pipeline.band.record_band``)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from indicial.model.inputs import InputDesign, render
from indicial.pipeline.band import record_band
from indicial.pipeline.settings import Settings
from indicial.pipeline.settings_file import SettingsError


def _chirp() -> tuple[np.ndarray, np.ndarray]:
    dt = 0.02
    t = np.arange(0.0, 40.0, dt)
    de, _ = render(InputDesign(kind="chirp", amplitude=0.02, duration_s=30.0, band_hz=(0.05, 2.0)), t, 2.0)
    return t, de


def _with(k: float) -> Settings:
    s = Settings()
    return replace(s, band=replace(s.band, over_phugoid=k))


def test_the_floor_lifts_a_band_that_reaches_below_it_and_only_that() -> None:
    t, de = _chirp()
    lanchester = 0.05  # Hz: a chirp from 0.05 Hz reaches down to the phugoid
    lo, hi = record_band(t, de, Settings(), lanchester_hz=lanchester)
    assert lo < 2 * lanchester  # off by default: the input and min_cycles set it
    lo4, hi4 = record_band(t, de, _with(4.0), lanchester_hz=lanchester)
    assert lo4 == pytest.approx(4 * lanchester) and hi4 == hi
    assert record_band(t, de, _with(0.5), lanchester_hz=lanchester) == (lo, hi)  # below the band: no change
    # the phugoid fitted (--with phugoid): its own floor, half the phugoid, whatever over_phugoid says
    assert record_band(t, de, _with(4.0), phugoid_hz=lanchester, lanchester_hz=lanchester)[0] < lanchester
    assert record_band(t, de, _with(4.0)) == (lo, hi)  # no phugoid frequency given: nothing to scale


@pytest.mark.parametrize("bad", [-1.0, float("inf"), float("nan")])
def test_a_floor_that_is_no_multiple_is_refused(bad: float) -> None:
    with pytest.raises(SettingsError, match="over_phugoid"):
        _with(bad)
