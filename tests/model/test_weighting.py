"""The residuals weighted across outputs (model.weighting): a gust seen by alpha, q and nz at once.

Data with known truth: the 2-state model's own response to a 3211, plus the response of the same
model to a vertical gust (the gust angle enters the aerodynamics as alpha does, and the vane reads
the air's alpha: alpha_vane = alpha_inertial + alpha_g) and a little independent sensor noise. The
gust dominates, so the three outputs' residuals are nearly coherent. Weighted each by its own
density, the fit counts the one gust three times; weighted by the inverse of the residuals'
covariance across outputs it must scatter less about the truth, and its error bars must still
cover it.
"""

import numpy as np
import pytest
from indicial.model import Aircraft, ManeuverData, OutputErrorEstimator, ResponseBasis, evaluate
from indicial.model.response import full_parameters
from indicial.model.timesim import steady_state_space
from indicial.model.weighting import MIN_CORRELATION_EIGENVALUE, Weighting

T_RECORD = 20.0
SEEDS = 40
FREE = ("CLa_t", "Cmq", "Cmde", "CLde", "CLq")


def _gust_response(ac, p, omega):
    """(alpha_vane, q, nz) per unit gust angle [rad] at each frequency, from the model's own A."""
    ss = steady_state_space(ac, p)
    U, x_acc = ac.flight.airspeed, ac.x_acc
    out = np.empty((3, omega.size), dtype=complex)
    for k, w in enumerate(omega):
        x = np.linalg.solve(1j * w * np.eye(2) - ss.A, ss.A[:, 0])  # inertial alpha and q per gust angle
        xdot = 1j * w * x
        out[:, k] = (x[0] + 1.0, x[1], U * (xdot[0] - x[1]) - x_acc * xdot[1])
    return out


@pytest.fixture(scope="module")
def fits():
    ac = Aircraft.preset("paper-table1")
    omega = 2 * np.pi * np.arange(2, 60) / T_RECORD  # 0.1-3 Hz
    truth = full_parameters(ac, "steady", {"CLq": 4.0})
    H = evaluate(ResponseBasis(omega=omega, aircraft=ac), truth, outputs=("alpha", "q", "nz")).H
    u = 0.3  # a 3211 of 0.3 s unit, 1 deg
    edges = np.array([0.0, 3 * u, 5 * u, 6 * u, 7 * u]) + 2.0
    heights = np.radians([1.0, -2.0, 2.0, -2.0, 1.0])
    de = np.sum(heights[None, :] * np.exp(-1j * omega[:, None] * edges[None, :]), axis=1) / (1j * omega)
    Y0 = H * de
    G = _gust_response(ac, truth, omega)
    scale = np.sqrt(np.mean(np.abs(Y0) ** 2, axis=1, keepdims=True))
    rng = np.random.default_rng(11)
    out = {"per_output": [], "across_outputs": []}
    for _ in range(SEEDS):
        c = lambda *s: (rng.normal(size=s) + 1j * rng.normal(size=s)) / np.sqrt(2)  # noqa: E731
        gust = 0.3 * np.radians(1.0) * c(omega.size) / np.sqrt(1.0 + (omega / 2.0) ** 2)  # light, low-passed
        Y = Y0 + G * gust[None, :] + 0.02 * scale * c(3, omega.size)
        data = ManeuverData(omega=omega, de=de, Y=Y[:2], nz=Y[2])
        for key in out:
            est = OutputErrorEstimator(ac, free=FREE, outputs=("alpha", "q", "nz"),
                                       whiteness=False, across_outputs=key == "across_outputs")
            out[key].append(est.fit(data))
    return truth, out


def test_across_outputs_scatters_less_and_its_error_bars_cover_the_truth(fits):
    truth, out = fits
    for key in ("Cmq", "Cmde", "CLa_t"):
        err = {w: np.array([e.params[key] - truth[key] for e in ests]) for w, ests in out.items()}
        rms = {w: float(np.sqrt(np.mean(x**2))) for w, x in err.items()}
        print(key, {w: f"{100 * r / abs(truth[key]):.2f} %" for w, r in rms.items()})
        # the gust counted once: well under the per-output weighting's scatter
        assert rms["across_outputs"] < 0.7 * rms["per_output"], (key, rms)
    across = out["across_outputs"]
    assert all(e.converged for e in across)
    assert across[0].settings["weighting"] == "residual noise covariance across outputs"
    for key in FREE[:4]:
        z = np.array([(e.params[key] - truth[key]) / e.std_corrected[key] for e in across])
        std_ratio = float(np.std([e.params[key] for e in across]) / np.mean([e.std_corrected[key] for e in across]))
        print(key, f"coverage {np.mean(np.abs(z) < 2):.2f}, scatter / mean std {std_ratio:.2f}")
        assert np.mean(np.abs(z) < 2) >= 0.85, (key, z)
        assert 0.7 < std_ratio < 1.4, (key, std_ratio)


def test_the_whitening_is_the_inverse_covariance():
    rng = np.random.default_rng(3)
    mix = np.array([[1.0, 0.0, 0.0], [0.8, 0.6, 0.0], [0.9 + 0.2j, 0.1, 0.4]])
    v = mix @ ((rng.normal(size=(3, 400)) + 1j * rng.normal(size=(3, 400))) / np.sqrt(2))
    seg = np.repeat([0, 1], 200)
    w = Weighting.across_outputs(v, seg, 1.0)
    for i in (0, 1):
        sel = seg == i
        S = v[:, sel] @ v[:, sel].conj().T / 200
        T = w.root[np.flatnonzero(sel)[0]]
        np.testing.assert_allclose(T.conj().T @ T, np.linalg.inv(S), rtol=1e-8, atol=1e-10)
    # applied to a (output, column, line) array: each line's T times each column
    x = rng.normal(size=(3, 5, 400)) + 0j
    np.testing.assert_allclose(w.apply(x)[:, 2, 7], w.root[7] @ x[:, 2, 7], atol=1e-12)
    # collinear residuals (noise-free model error): the correlation is held apart, the weights stay finite
    flat = np.vstack([v[0], 2 * v[0], -v[0]])
    T = Weighting.across_outputs(flat, np.zeros(400, int), 1.0).root[0]
    d = np.sqrt(np.mean(np.abs(flat) ** 2, axis=1))
    lam = np.linalg.eigvalsh(np.linalg.inv(T.conj().T @ T) / np.outer(d, d))
    assert np.isfinite(T).all() and lam.min() > 0.5 * MIN_CORRELATION_EIGENVALUE


def test_the_shift_from_the_per_output_fit_widens_by_what_the_weighting_leaves_out(fits):
    """``with_shift``: the across-output fit's corrected covariance plus d d^T, d its shift from the per-output
    fit of the same data. Where the model holds (here: it made the data), d is noise of covariance
    C_per - C_across, so the widened variances average those of the per-output fit, and the truth stays
    covered; each variance grows by exactly d^2, and the derived quantities' error bars grow with them."""
    truth, out = fits
    ac = Aircraft.preset("paper-table1")
    est = OutputErrorEstimator(ac, free=FREE, outputs=("alpha", "q", "nz"), whiteness=False, across_outputs=True)
    wide = [est.with_shift(a, p) for a, p in zip(out["across_outputs"], out["per_output"])]
    for key in FREE[:4]:
        for a, p, w in zip(out["across_outputs"], out["per_output"], wide):
            d = a.params[key] - p.params[key]
            assert w.settings["weighting_shift"][key] == pytest.approx(d)
            assert w.std_corrected[key] ** 2 == pytest.approx(a.std_corrected[key] ** 2 + d**2)
            assert w.params[key] == a.params[key]
        var_w = np.mean([w.std_corrected[key] ** 2 for w in wide])
        var_p = np.mean([p.std_corrected[key] ** 2 for p in out["per_output"]])
        print(key, f"widened / per-output variance {var_w / var_p:.2f}")
        assert 0.5 < var_w / var_p < 1.5, (key, var_w, var_p)
        z = np.array([(w.params[key] - truth[key]) / w.std_corrected[key] for w in wide])
        assert np.mean(np.abs(z) < 2) >= 0.9, (key, z)
    for w, a in zip(wide, out["across_outputs"]):
        assert all(w.derived.std_corrected[k] >= a.derived.std_corrected[k] - 1e-12 for k in ("M_q", "M_alpha"))
    same = est.with_shift(out["across_outputs"][0], out["across_outputs"][0])
    assert dict(same.std_corrected) == pytest.approx(dict(out["across_outputs"][0].std_corrected))
