"""The held input's steps: each step's time refined from the response (model.input_steps).

Data with known truth: the model's own response to a doublet whose edges fall where a 25 Hz log
cannot see them (each known only to within its 40 ms sample interval, the record placing it at the
interval's middle), delayed by 20 ms, with output noise. The delay alone cannot take up edges that
are off by different amounts; refining each step's time can, and the error bars must then cover the
truth.
"""

import numpy as np
import pytest
from indicial.model import PAPER_FOUR, Aircraft, ManeuverData, OutputErrorEstimator, ResponseBasis, evaluate
from indicial.model.input_steps import Steps, shifted_input, solve_shifts
from indicial.model.response import full_parameters

DT_LOG = 0.04  # the log's sample interval [s]
TAU = 0.020  # the surface behind the logged output [s]
#: The doublet's edges as flown [s] and their heights [rad]: 15 ms late, 15 ms early and 5 ms late of
#: the middles of the log intervals they fall in (1.00-1.04, 1.60-1.64, 2.20-2.24 s).
EDGES = np.array([1.035, 1.605, 2.225])
HEIGHTS = np.radians([2.0, -4.0, 2.0])
T_RECORD = 12.0


def _doublet(omega, times):
    return np.sum(HEIGHTS[None, :] * np.exp(-1j * omega[:, None] * times[None, :]), axis=1) / (1j * omega)


@pytest.fixture(scope="module")
def case():
    ac = Aircraft.preset("paper-table1")
    omega = 2 * np.pi * np.arange(2, 40) / T_RECORD  # 0.17-3.2 Hz
    truth = {**full_parameters(ac, "steady"), "tau_de": TAU}
    H = evaluate(ResponseBasis(omega=omega, aircraft=ac), truth).H
    Y_clean = H * _doublet(omega, EDGES)
    rng = np.random.default_rng(7)
    noise = 0.002 * np.sqrt(np.mean(np.abs(Y_clean) ** 2, axis=1, keepdims=True))
    Y = Y_clean + noise * (rng.normal(size=Y_clean.shape) + 1j * rng.normal(size=Y_clean.shape)) / np.sqrt(2)
    middles = (np.floor(EDGES / DT_LOG) + 0.5) * DT_LOG
    steps = np.column_stack([middles, HEIGHTS, np.full(3, DT_LOG / 2)])
    logged = _doublet(omega, middles)
    return ac, truth, middles, ManeuverData(omega=omega, de=logged, Y=Y), ManeuverData(omega=omega, de=logged, Y=Y,
                                                                                          steps=steps)


def _fit(ac, data):
    return OutputErrorEstimator(ac, model="steady", free=(*PAPER_FOUR, "tau_de")).fit(data)


def test_refined_steps_recover_the_truth_the_logged_ones_miss(case):
    ac, truth, middles, as_logged, with_steps = case
    plain, refined = _fit(ac, as_logged), _fit(ac, with_steps)
    assert plain.converged and refined.converged
    keys = ("Cmq", "Cmde", "CLa_t", "CLde")
    off_plain = {k: abs(plain.params[k] / truth[k] - 1) for k in keys}
    off_refined = {k: abs(refined.params[k] / truth[k] - 1) for k in keys}
    # as logged the edges' own errors bias Cmq and Cmde by 4-5 % (0.2 % output noise) ...
    assert off_plain["Cmq"] > 0.03 and off_plain["Cmde"] > 0.03, off_plain
    # ... refined, by a tenth of that at most, and the error bars cover the truth
    assert all(off_refined[k] < 0.1 * max(off_plain[k], 0.01) for k in keys), (off_plain, off_refined)
    z = {k: (refined.params[k] - truth[k]) / refined.std_corrected[k] for k in keys}
    assert all(abs(v) < 3 for v in z.values()), z
    # the delay is the surface's own, plus the edges' mean offset from their middles (no data can part them)
    common = float(np.mean(EDGES - middles))
    assert refined.params["tau_de"] == pytest.approx(TAU + common, abs=3 * refined.std_corrected["tau_de"] + 1e-4)


def test_the_shifts_are_where_the_edges_were(case):
    ac, _, middles, _, with_steps = case
    refined = _fit(ac, with_steps)
    moved = refined.settings["input_steps"]
    shift = np.array(moved["shift_s"])
    # the edges' offsets from their interval's middle, less their mean (the delay's to take)
    true = (EDGES - middles) - np.mean(EDGES - middles)
    np.testing.assert_allclose(shift - np.mean(shift), true, atol=1.5e-3)
    assert np.all(np.abs(shift) <= DT_LOG / 2 + 1e-12)  # inside the intervals the log allows
    assert moved["half_width_s"] == pytest.approx([DT_LOG / 2] * 3)


def test_a_shift_is_the_step_moved():
    """The input with step i moved by d is the transform of the step at t_i + d, exactly."""
    omega = np.linspace(0.3, 20.0, 50)
    steps = Steps(time=np.array([1.0, 2.0]), height=np.array([0.1, -0.1]), sigma=np.full(2, 0.01),
                  seg=np.zeros(2, int))
    base = 0.1 * (np.exp(-1j * omega * 1.0) - np.exp(-1j * omega * 2.0)) / (1j * omega)
    moved, dU = shifted_input(base, omega, np.zeros(omega.size, int), steps, np.array([0.013, -0.007]))
    exact = 0.1 * (np.exp(-1j * omega * 1.013) - np.exp(-1j * omega * 1.993)) / (1j * omega)
    np.testing.assert_allclose(moved, exact, rtol=0, atol=1e-14)
    h = 1e-7  # and its derivative
    plus, _ = shifted_input(base, omega, np.zeros(omega.size, int), steps, np.array([0.013 + h, -0.007]))
    np.testing.assert_allclose((plus - moved) / h, dU[:, 0], rtol=1e-5)


def test_shifts_stay_inside_the_interval_the_log_allows():
    """A response that would put a step 30 ms off its middle (a model that misses something) gets it at
    the interval's edge, not beyond, and the solve says it held it there."""
    omega = 2 * np.pi * np.arange(1, 30) / 10.0
    H = np.vstack([1.0 / (1j * omega + 2.0), 3.0 / (1j * omega + 5.0)])
    steps = Steps(time=np.array([1.0, 1.5]), height=np.array([0.05, -0.05]), sigma=np.full(2, 0.01 / np.sqrt(3)),
                  seg=np.zeros(2, int))
    true_u = 0.05 * (np.exp(-1j * omega * 1.03) - np.exp(-1j * omega * 1.5)) / (1j * omega)
    logged = 0.05 * (np.exp(-1j * omega * 1.0) - np.exp(-1j * omega * 1.5)) / (1j * omega)
    s = solve_shifts(H, logged, H * true_u, np.full(H.shape, 1e4), omega, np.zeros(omega.size, int), steps)
    assert s.shift[0] == pytest.approx(0.01) and s.held[0]
    assert abs(s.shift[1]) < 0.01 and not s.held[1]
