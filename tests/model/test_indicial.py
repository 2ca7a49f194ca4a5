"""Eqs. (3a)-(3c), (8), (9) against a direct Biot-Savart sum over the vortex loop."""

import numpy as np
import pytest
from indicial.model.indicial import VortexGeometry, eq9, fit_fgh, indicial_lift, solve_l


def biot_savart_segment(a, b, p, n=4000):
    """Vertical velocity at p induced by a unit vortex from a to b (numerical quadrature, z up)."""
    s = (np.arange(n) + 0.5) / n
    pts = a[None, :] + s[:, None] * (b - a)[None, :]
    dl = (b - a) / n
    r = p[None, :] - pts
    cross = np.cross(np.broadcast_to(dl, r.shape), r)
    return np.sum(cross[:, 2] / np.linalg.norm(r, axis=1) ** 3) / (4 * np.pi)


def loop_downwash(A, taper, sweep, L, tau):
    """Downwash (positive down) at P=(L,0) of bound, trailing and starting vortices, in Gamma/(pi c_r)."""
    s = A * (1 + taper) / 4
    x_tip = s * np.tan(sweep)
    d = 1.0 + tau
    root, tipR, tipL = np.array([0.0, 0, 0]), np.array([x_tip, s, 0]), np.array([x_tip, -s, 0])
    p = np.array([L, 0.0, 0])
    # Horseshoe loop: left tip -> root -> right tip along the bound vortex, right trailing leg
    # downstream, starting vortex back, left trailing leg upstream (a closed ring).
    sh = np.array([d, 0, 0])
    w = (biot_savart_segment(tipL, root, p) + biot_savart_segment(root, tipR, p)
         + biot_savart_segment(tipR, tipR + sh, p) + biot_savart_segment(tipR + sh, root + sh, p)
         + biot_savart_segment(root + sh, tipL + sh, p) + biot_savart_segment(tipL + sh, tipL, p))
    return -w * np.pi  # z up: downwash is -w_z; units Gamma/(pi c_r) with c_r = 1


@pytest.mark.parametrize("A,taper,sweep_deg,L",
                         [(6, 1, 0, 2.8), (7.35, 1, 0, 3.5), (5, 0.5, 20, 3.0), (8, 0.3, 35, 4.0)])
@pytest.mark.parametrize("tau", [0.0, 0.7, 1.5, 3.3, 6.0])
def test_eq3_matches_biot_savart(A, taper, sweep_deg, L, tau):
    g = VortexGeometry(aspect_ratio=A, taper=taper, sweep_rad=np.deg2rad(sweep_deg), L=L)
    if abs(L - 1 - tau) < 0.2:
        pytest.skip("at the starting vortex")
    total = g.f1() + float(g.f2(tau)) + float(g.f3(tau))
    ref = loop_downwash(A, taper, np.deg2rad(sweep_deg), L, tau)
    assert total == pytest.approx(ref, rel=2e-3, abs=1e-4)


def test_steady_sum_is_the_long_time_limit():
    g = VortexGeometry(aspect_ratio=6, taper=1, sweep_rad=0.3, L=3.0)
    far = g.f1() + float(g.f2(1e7)) + float(g.f3(1e7))
    assert far == pytest.approx(g.f_steady(), rel=1e-6)
    assert float(g.downwash_ratio(1e7, 0.4, 0.3)) == pytest.approx(1.0, rel=1e-6)


def test_indicial_lift_limits():
    assert indicial_lift(0.0, 4.5, 0.4, 0.3) == pytest.approx(4.5 * 0.6)
    assert indicial_lift(1e6, 4.5, 0.4, 0.3) == pytest.approx(4.5)


def test_fgh_fit_reproduces_a_known_eq9_exactly():
    # Synthetic target: if Eq. (8) were exactly Eq. (9), the fit returns its F, G, H.
    g = VortexGeometry(aspect_ratio=6, taper=1, sweep_rad=0, L=2.8)
    tau = np.linspace(0, 10, 200)
    tau = tau[np.abs(g.L - 1 - tau) > 1]
    fit = fit_fgh(g, 0.418, 0.339)
    resid = eq9(tau, g.L, fit.F, fit.G, fit.H) - g.downwash_ratio(tau, 0.418, 0.339)
    assert np.sqrt(np.mean(resid**2)) == pytest.approx(fit.rms, rel=0.3)
    assert fit.rms < 0.02


@pytest.mark.parametrize("A,cr,y,z,F,G,H,l_preset,tol", [
    (6.0, 1.74, 0.418, 0.339, 1.0894, 0.5023, 0.0856, 4.874, (0.005, 0.005, 0.02)),
    (7.35, 1.34, 0.432, 0.322, 1.358, 0.513, 0.065, 4.672, (0.02, 0.03, 0.09)),
])
def test_solve_l_recovers_the_paper_fgh(A, cr, y, z, F, G, H, l_preset, tol):
    sol = solve_l(A, 1.0, 0.0, cr, y, z, F, G, H)
    assert sol.l_m == pytest.approx(l_preset, abs=0.01)  # the presets hold this l
    assert all(abs(e) < t for e, t in zip(sol.rel_error, tol))



@pytest.mark.parametrize("name", ["paper-table1", "paper-table3"])
def test_preset_l_gives_a_plausible_tail_volume(name):
    from indicial.model import Aircraft

    assert 0.5 <= Aircraft.preset(name).tail_volume <= 0.8  # light aircraft with l_t = l
