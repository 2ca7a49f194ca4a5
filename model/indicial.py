"""Indicial lift and downwash of a tapered, swept wing (the paper's Eqs. 1, 3, 8 and 9).

Lengths are in wing root chords and time is chords travelled, tau = U t / c_r:

- ``L = l / c_r``: wing root quarter chord to the tail control point P;
- ``s = A (1 + taper) / 4``: the semispan;
- ``D = L - 1 - tau``: the starting vortex (shed one chord behind the quarter chord at
  tau = 0, moving with the stream) to P.

The single-vortex loop is a swept bound vortex at the quarter chord (f1), two trailing
legs of length 1 + tau (f2), and a starting vortex of opposite sign parallel to the bound
vortex (f3). Downwash at P is w = Gamma / (pi c_r) (f1 + f2 + f3).

Eq. (9) approximates the normalised Eq. (8) by
``1 - F / (L - 1 - tau) - G exp(-2 H tau)``; ``fit_fgh`` finds F, G, H for a geometry and
``solve_l`` the tail distance l whose fitted F, G, H best match given ones (the paper does
not state l for either aircraft).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
FloatArray = npt.NDArray[np.float64]


def indicial_lift(tau: ArrayLike, cla: float, y: float, z: float) -> FloatArray:
    """Eq. (1): lift response to a unit step in angle of attack [per rad].

    Parameters
    ----------
    tau : array
        Chords travelled, U t / c_r [-].
    cla : float
        Steady lift slope (CL_alpha)_ss [per rad].
    y, z : float
        Indicial constants of the surface [-].
    """
    return cla * (1.0 - y * np.exp(-2.0 * z * np.asarray(tau, dtype=float)))


def _segment_term(d: FloatArray, s: float, sweep_rad: float) -> FloatArray:
    """Biot-Savart factor of a swept spanwise vortex at distance d ahead of P (Eqs. 3a, 3c).

    Returns 1/(2d) (sign(d) tan L + [s sec^2 L - d tan L] / sqrt([s/cos L - d sin L]^2 + [d cos L]^2)).
    The sign(d) on tan L makes the formula hold when P is ahead of the vortex (d < 0); for an
    unswept wing it changes nothing.
    """
    tl, cl, sl = np.tan(sweep_rad), np.cos(sweep_rad), np.sin(sweep_rad)
    root = np.sqrt((s / cl - d * sl) ** 2 + (d * cl) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (np.sign(d) * tl + (s / cl**2 - d * tl) / root) / (2.0 * d)


def _trailing_term(x: FloatArray, s: float, sweep_rad: float) -> FloatArray:
    """One end of the trailing legs in Eq. (3b): (x - s tan L) / sqrt((x - s tan L)^2 + s^2)."""
    e = x - s * np.tan(sweep_rad)
    return e / np.sqrt(e**2 + s**2)


@dataclass(frozen=True, kw_only=True)
class VortexGeometry:
    """The single-vortex loop of one wing, lengths in root chords.

    Parameters
    ----------
    aspect_ratio : float
        Wing aspect ratio A [-].
    taper : float
        Taper ratio lambda [-].
    sweep_rad : float
        Quarter-chord sweep [rad].
    L : float
        Distance from the wing root quarter chord to the control point P [root chords], > 1.
    """

    aspect_ratio: float
    taper: float
    sweep_rad: float
    L: float

    def __post_init__(self) -> None:
        if not self.aspect_ratio > 0:
            raise ValueError(f"{self.aspect_ratio=} must be positive")
        if not 0 < self.taper <= 1.5:
            raise ValueError(f"{self.taper=} must be in (0, 1.5]")
        if not abs(self.sweep_rad) < np.deg2rad(70):
            raise ValueError(f"{self.sweep_rad=} must be below 70 deg in magnitude")
        if not self.L > 1.0:
            raise ValueError(f"{self.L=} must exceed one root chord (P behind the starting vortex)")

    @property
    def s(self) -> float:
        """Semispan in root chords, A (1 + taper) / 4."""
        return self.aspect_ratio * (1.0 + self.taper) / 4.0

    def f1(self) -> float:
        """Eq. (3a): the bound vortex."""
        return float(_segment_term(np.asarray(self.L, dtype=float), self.s, self.sweep_rad))

    def f2(self, tau: ArrayLike) -> FloatArray:
        """Eq. (3b): the two trailing legs of length 1 + tau."""
        d = self.L - 1.0 - np.asarray(tau, dtype=float)
        return (_trailing_term(np.asarray(self.L), self.s, self.sweep_rad)
                - _trailing_term(d, self.s, self.sweep_rad)) / (2.0 * self.s)

    def f3(self, tau: ArrayLike) -> FloatArray:
        """Eq. (3c): the starting vortex (opposite sign), singular at tau = L - 1."""
        d = self.L - 1.0 - np.asarray(tau, dtype=float)
        return -_segment_term(d, self.s, self.sweep_rad)

    def f_steady(self) -> float:
        """f1 + f2(inf) + f3(inf): the steady-state sum (f3(inf) = 0)."""
        return self.f1() + float((_trailing_term(np.asarray(self.L), self.s, self.sweep_rad) + 1.0) / (2.0 * self.s))

    def downwash_ratio(self, tau: ArrayLike, y: float, z: float) -> FloatArray:
        """Eq. (8) divided by (d eps / d alpha)_ss: indicial downwash normalised to 1 at tau -> inf."""
        tau = np.asarray(tau, dtype=float)
        total = self.f1() + self.f2(tau) + self.f3(tau)
        return (1.0 - y * np.exp(-2.0 * z * tau)) * total / self.f_steady()


def eq9(tau: ArrayLike, L: float, F: float, G: float, H: float) -> FloatArray:
    """Eq. (9) divided by (d eps / d alpha)_ss: 1 - F / (L - 1 - tau) - G exp(-2 H tau)."""
    tau = np.asarray(tau, dtype=float)
    with np.errstate(divide="ignore"):
        return 1.0 - F / (L - 1.0 - tau) - G * np.exp(-2.0 * H * tau)


@dataclass(frozen=True, kw_only=True)
class FGHFit:
    """F, G, H of Eq. (9) fitted to Eq. (8) for one geometry.

    ``rms`` is the root-mean-square misfit over the fitted points; ``tau_max`` the end of the
    fitted range and ``exclude`` the half-width of the neighbourhood of the singularity
    (tau = L - 1) left out [chords].
    """

    F: float
    G: float
    H: float
    L: float
    rms: float
    tau_max: float
    exclude: float


#: Fit range of Eq. (9) against Eq. (8) [chords travelled]. The downwash settles within a few
#: tens of chords; beyond that both forms are 1 and add nothing. Not stated by the paper.
TAU_MAX = 10.0
#: Half-width of the neighbourhood of the starting-vortex singularity left out of the fit [chords].
EXCLUDE = 1.0


def fit_fgh(geom: VortexGeometry, y: float, z: float, *, tau_max: float = TAU_MAX,
            exclude: float = EXCLUDE, n: int = 2000) -> FGHFit:
    """Least-squares fit of Eq. (9) to Eq. (8): F, G linear, H by a bounded 1-D search.

    Parameters
    ----------
    geom : VortexGeometry
        Wing geometry and control-point distance.
    y, z : float
        The wing's indicial lift constants (Eq. 1).
    tau_max : float
        End of the fitted range [chords].
    exclude : float
        Points with |tau - (L - 1)| < exclude are left out [chords].
    n : int
        Number of fit points.
    """
    tau = np.linspace(0.0, tau_max, n)
    tau = tau[np.abs(geom.L - 1.0 - tau) >= exclude]
    target = geom.downwash_ratio(tau, y, z)
    sing = -1.0 / (geom.L - 1.0 - tau)

    def solve(h: float) -> tuple[np.ndarray, float]:
        basis = np.column_stack([sing, -np.exp(-2.0 * h * tau)])
        coef, *_ = np.linalg.lstsq(basis, target - 1.0, rcond=None)
        r = basis @ coef - (target - 1.0)
        return coef, float(np.sqrt(np.mean(r**2)))

    from scipy import optimize  # here, not at import: an aircraft file with F, G, H never needs it

    res = optimize.minimize_scalar(lambda h: solve(h)[1], bounds=(1e-3, 5.0), method="bounded",
                                   options={"xatol": 1e-8})
    (F, G), rms = solve(float(res.x))
    return FGHFit(F=float(F), G=float(G), H=float(res.x), L=geom.L, rms=rms, tau_max=tau_max, exclude=exclude)


@dataclass(frozen=True, kw_only=True)
class LSolution:
    """The control-point distance whose fitted F, G, H best reproduce given ones."""

    l_m: float  # wing root quarter chord to P [m]
    fit: FGHFit  # F, G, H at that l
    target: tuple[float, float, float]  # the F, G, H it was asked to match
    rel_error: tuple[float, float, float]  # (fitted - target) / target for F, G, H


def solve_l(aspect_ratio: float, taper: float, sweep_rad: float, root_chord_m: float,
            y: float, z: float, F: float, G: float, H: float, *,
            L_bounds: tuple[float, float] = (1.5, 12.0)) -> LSolution:
    """The l [m] whose Eq. (9) fit gives the F, G, H closest (relative least squares) to those given."""

    def fit_at(L: float) -> FGHFit:
        return fit_fgh(VortexGeometry(aspect_ratio=aspect_ratio, taper=taper, sweep_rad=sweep_rad, L=L), y, z)

    def misfit(L: float) -> float:
        f = fit_at(L)
        return ((f.F - F) / F) ** 2 + ((f.G - G) / G) ** 2 + ((f.H - H) / H) ** 2

    grid = np.linspace(*L_bounds, 45)
    i = int(np.argmin([misfit(L) for L in grid]))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    from scipy import optimize

    res = optimize.minimize_scalar(misfit, bounds=(lo, hi), method="bounded", options={"xatol": 1e-6})
    best = fit_at(float(res.x))
    rel = ((best.F - F) / F, (best.G - G) / G, (best.H - H) / H)
    return LSolution(l_m=float(res.x) * root_chord_m, fit=best, target=(F, G, H), rel_error=rel)
