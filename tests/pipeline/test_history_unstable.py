"""A fitted model with an unstable mode (a 4-state fit's phugoid, ``identify --with phugoid`` on a short
record) has no settled response to draw: its curve in the maneuver's time history is left empty (NaN),
the others drawn, and nothing else is lost (it was an internal error, exit 1)."""

import numpy as np
import pytest
from indicial.model import Aircraft
from indicial.model.response import full_parameters
from indicial.model.timesim import UnstableModelError, phugoid_settle_time
from indicial.pipeline import history


def test_an_unstable_fit_gets_no_curve_and_the_stable_one_is_drawn():
    ac = Aircraft.preset("paper-table3")
    stable = full_parameters(ac, "steady")
    # the phugoid driven unstable: speed damping of the wrong sign, well past the physics' range
    unstable = {**full_parameters(ac, "steady"), "k_phugoid": 1.0, "X_u": 0.5, "M_u": 0.05}
    with pytest.raises(UnstableModelError):  # the parameters meant to be unstable are
        phugoid_settle_time(ac, unstable)
    t = np.arange(0, 10, 0.02)
    de = np.where((t > 2) & (t < 3), 0.02, 0.0)
    values = {"de": de, "alpha": 0.5 * de, "q": 0.1 * de}
    h = history.fitted_history(t, values, ac, {"steady": stable, "phugoid": unstable}, trim_mode="endpoints",
                               trim_end_s=0.5)
    assert np.all(np.isnan(h.fitted["phugoid"]))
    assert np.all(np.isfinite(h.fitted["steady"])) and np.ptp(h.fitted["steady"][1]) > 0
