"""Detectability: the smallest size of each candidate effect that these maneuvers would name.

The diagnosis (``model.diagnose``) names a one-parameter effect when its cost reduction
passes an F test at ``alpha / n_candidates`` *and* closes a useful part of the misfit
(``min_gain`` of it, or a tenth of the gap). Near the noise, with N lines and a
well-estimated noise density, the F statistic of one extra parameter is 2 dc / m (m the
misfit, dc the cost reduction in noise units) and is distributed as a noncentral chi^2
with 1 degree of freedom and noncentrality

    lambda = dtheta^2 I_perp / m,   I_perp = M_ee - M_eb M_bb^-1 M_be

where M = 2 Re sum_k J_k^H W J_k is the Fisher information of the effect's parameter and the
base model's free parameters (W = 1 / S_noise per line, J the Jacobian of the model output
H U): the Schur complement I_perp is the information left once the free parameters have
absorbed what they can of the effect (its sensitivity projected orthogonally to theirs).
The test passes when the statistic exceeds both thresholds (the F quantile and
2 N gain / m); the noncentrality that gives it ``power`` (80 %) of doing so fixes the min
detectable size ``sqrt(lambda_power m / I_perp)``.

Predicted sizes: k = 1 for the indicial effects (the planform's constants are in the
response), the tail's CL_q (``Aircraft.predicted_CLq``), 0 for delays, lags and the vane
offset (none is expected of a well-set-up aircraft); none for the quasi-steady alpha-dot
terms, whose physical form is the indicial downwash.

Bias: what the predicted effect would do to a quasi-steady fit, the shift of the base
model's estimates when it is fitted to the response of the model with the effect, at the
maneuvers' own frequencies and input spectra and with the diagnosis's noise weights.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, stats

from .aircraft import Aircraft
from .effects import CANDIDATES, EFFECTS
from .estimate import OutputErrorEstimator
from .measurements import ManeuverData
from .response import ModelName, evaluate, full_parameters
from .response_basis import ResponseBasis
from .sensitivities import Item, sensitivities

#: The effects that are the paper's unsteady aerodynamics (their union is ``unsteady``).
INDICIAL: tuple[str, ...] = ("unsteady_lift", "downwash_lag")

#: Effects whose size physics predicts as zero (delays, lags, offsets).
_ZERO: tuple[str, ...] = ("input_delay", "alpha_sensor_delay", "q_sensor_delay", "vane_offset", "alpha_sensor_lag")


def predicted_size(effect: str, aircraft: Aircraft) -> float | None:
    """The value physics predicts for the effect's parameter on this aircraft [its unit], or None."""
    if effect in ("unsteady", *INDICIAL):
        return 1.0
    if effect == "phugoid":  # lift = weight and gravity: the coupling every aircraft has (k_phugoid = 1)
        return 1.0
    if effect == "CLq":
        return float(aircraft.predicted_CLq)
    if effect in _ZERO:
        return 0.0
    return None


def direction(effect: str) -> dict[str, float]:
    """The parameters an effect moves, per unit of its size (``unsteady`` moves both indicial factors)."""
    return EFFECTS[effect].truth(1.0)


def information(items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, free: Sequence[str],
                point: Mapping[str, float], effect: str) -> tuple[float, float]:
    """(I_perp, I_raw): the effect's Fisher information with the free parameters projected out, and without.

    Per unit of the effect's size squared. ``point`` holds the base fit (the effect switched off).
    The union ``unsteady`` is not a candidate: the diagnosis names it by a part, and a part c
    fitted alone sees the union's column only through its own, (j_c . j_u)^2 / |j_c|^2 (best part).
    """
    members = list(INDICIAL) if effect == "unsteady" else [effect]
    params = [p for c in (effect, *members) for p in direction(c)]
    names = [*free, *dict.fromkeys(p for p in params if p not in free)]
    Jr = sensitivities(items, noise, base, point, names)
    Jb = Jr[:, [i for i, n in enumerate(names) if n in free]]

    def perp(e: str) -> tuple[np.ndarray, np.ndarray]:
        je = Jr @ np.array([direction(e).get(n, 0.0) for n in names])
        return (je - Jb @ np.linalg.lstsq(Jb, je, rcond=None)[0] if Jb.size else je), je

    ju, ju_raw = perp(effect)
    best = 0.0
    for c in members:
        jc, _ = perp(c)
        if float(jc @ jc) > 0:
            best = max(best, float(jc @ ju) ** 2 / float(jc @ jc))
    return 2.0 * best, 2.0 * float(ju_raw @ ju_raw)


@dataclass(frozen=True, kw_only=True)
class Threshold:
    """What the diagnosis's test asks of one extra parameter, as a threshold on F ~ 2 dc / m."""

    level: float  # the F test's level (alpha / n_candidates)
    f_critical: float
    gain_critical: float  # 2 N gain / m: the useful-gain rule in the same units
    misfit: float  # m, the base model's misfit (1 = noise)
    n_lines: int

    @property
    def value(self) -> float:
        return max(self.f_critical, self.gain_critical)


def threshold(n_lines: int, n_free: int, *, level: float, misfit: float = 1.0, min_gain: float = 0.01,
              gap_fraction: float = 0.1) -> Threshold:
    """The diagnosis's naming rule for one parameter added to ``n_free`` (``model.diagnose``'s step)."""
    m = max(float(misfit), 1e-12)
    dof2 = max(2 * n_lines - (n_free + 1), 1)
    f_crit = float(stats.f.isf(level, 1, dof2))
    gain = n_lines * max(min_gain * m, gap_fraction * max(m - 1.0, 0.0))
    return Threshold(level=level, f_critical=f_crit, gain_critical=2.0 * gain / m, misfit=m, n_lines=n_lines)


def noncentrality(t: float, power: float = 0.8) -> float:
    """lambda with P(noncentral chi^2(1, lambda) > t) = power."""
    def short(lam: float) -> float:
        return float(stats.ncx2.sf(t, 1, lam)) - power if lam > 0 else float(stats.chi2.sf(t, 1)) - power

    hi = (np.sqrt(t) + 4.0) ** 2
    if short(0.0) >= 0:
        return 0.0
    return float(optimize.brentq(short, 0.0, hi, xtol=1e-10))


def power_at(size: float, info: float, t: Threshold) -> float:
    """Probability that the diagnosis names an effect of this size (per unit: ``info`` = I_perp)."""
    return float(stats.ncx2.sf(t.value, 1, size**2 * info / t.misfit))


def base_bias(items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, free: Sequence[str],
              point: Mapping[str, float], overrides: Mapping[str, float]) -> dict[str, float]:
    """Shift of the base model's estimates [their units] when the data carry the effect ``overrides``.

    The base model (``free`` fitted, the rest at ``point`` or nominal) is fitted to the noise-free
    response of ``point`` + ``overrides`` at each maneuver's frequencies and input, weighted by
    the diagnosis's noise densities: what the quasi-steady estimates become if the effect is real.
    """
    synth = []
    for d, ac in items:
        H = evaluate(ResponseBasis(omega=d.omega, aircraft=ac), full_parameters(ac, base, {**point, **overrides})).H
        synth.append((ManeuverData(omega=d.omega, de=d.de, Y=H * d.de), ac))
    fixed = {k: v for k, v in point.items() if k not in free}
    est = OutputErrorEstimator(items[0][1], model=base, free=free, fixed=fixed, noise_passes=1,
                               whiteness=False).fit_many(synth, weights=[1.0 / S for S in noise])
    ref = {k: point.get(k, full_parameters(items[0][1], base)[k]) for k in free}
    return {k: float(est.params[k] - ref[k]) for k in free}


@dataclass(frozen=True, kw_only=True)
class EffectDetectability:
    """One candidate: the size these data would name with ``power``, and the size physics predicts."""

    effect: str
    param: str  # the parameter whose size is given (``k_lift`` for ``unsteady``: both factors move)
    min_detectable: float  # |dtheta| [the parameter's unit]
    predicted: float | None  # physics' size [unit]; None: no prediction
    information: float  # I_perp per unit^2
    absorbed: float  # fraction of the effect's information the free parameters absorb (0-1)
    power_at_predicted: float | None
    bias: Mapping[str, float] = field(default_factory=dict)  # base-fit shift if the predicted effect is there

    @property
    def detectable(self) -> bool | None:
        """Whether the predicted size would be named with the power; None where nothing is predicted (or 0)."""
        if self.predicted is None or self.predicted == 0.0:
            return None
        return bool(abs(self.predicted) >= self.min_detectable)

    def to_dict(self) -> dict[str, Any]:
        return {"param": self.param, "min_detectable": self.min_detectable, "predicted": self.predicted,
                "detectable": self.detectable, "information": self.information, "absorbed": self.absorbed,
                "power_at_predicted": self.power_at_predicted, "bias": dict(self.bias)}


@dataclass(frozen=True, kw_only=True)
class Detectability:
    """Every candidate's detectability on one set of maneuvers, with the test it assumes."""

    effects: Mapping[str, EffectDetectability]
    threshold: Threshold
    power: float

    def predicted_hidden(self) -> list[EffectDetectability]:
        """Effects physics predicts (non-zero) that these data would not name."""
        return [e for e in self.effects.values() if e.detectable is False]

    def to_dict(self) -> dict[str, Any]:
        return {name: e.to_dict() for name, e in self.effects.items()}


def assess(items: Sequence[Item], noise: Sequence[np.ndarray], *, base: ModelName, free: Sequence[str],
           point: Mapping[str, float], candidates: Sequence[str] = CANDIDATES, n_candidates: int | None = None,
           alpha: float = 0.01, misfit: float = 1.0, power: float = 0.8, min_gain: float = 0.01,
           gap_fraction: float = 0.1, with_bias: bool = True, extra: Sequence[str] = ("unsteady",)) -> Detectability:
    """Detectability of ``candidates`` (and of ``extra`` combinations) at the base fit ``point``.

    ``alpha / n_candidates`` is the test's level (the diagnosis's Bonferroni split); ``misfit`` the
    base model's misfit against ``noise``. Effects already free in ``free`` are skipped.
    """
    n_lines = sum(d.Y.size for d, _ in items)
    level = alpha / max(n_candidates if n_candidates is not None else len(candidates), 1)
    t = threshold(n_lines, len(free), level=level, misfit=misfit, min_gain=min_gain, gap_fraction=gap_fraction)
    lam = noncentrality(t.value, power)
    ac0 = items[0][1]
    out: dict[str, EffectDetectability] = {}
    for name in (*candidates, *extra):
        if name not in EFFECTS or all(p in free for p in direction(name)):
            continue
        info, raw = information(items, noise, base, free, point, name)
        mind = float(np.sqrt(lam * t.misfit / info)) if info > 0 else float("inf")
        pred = predicted_size(name, ac0)
        pw = power_at(pred, info, t) if pred not in (None, 0.0) else None
        bias = (base_bias(items, noise, base, free, point, EFFECTS[name].truth(pred))
                if with_bias and pred not in (None, 0.0) else {})
        out[name] = EffectDetectability(effect=name, param=next(iter(direction(name))), min_detectable=mind,
                                        predicted=pred, information=info,
                                        absorbed=float(1.0 - info / raw) if raw > 0 else 0.0,
                                        power_at_predicted=pw, bias=bias)
    return Detectability(effects=out, threshold=t, power=power)


__all__ = ["Detectability", "EffectDetectability", "INDICIAL", "Threshold", "assess", "base_bias", "direction",
           "information", "noncentrality", "power_at", "predicted_size", "sensitivities", "threshold"]
