"""The running ensemble of a live flight and the decision it gives: enough, or what to fly next.

Each parameter's ensemble value is the inverse-variance weighted mean of the maneuvers' estimates
with their corrected error bars (``std_corrected``: Cramer-Rao corrected for coloured residuals);
its error bar is that of the weighted mean, widened by the Birge ratio sqrt(chi^2 / (n - 1)) where
the estimates scatter more than their error bars allow (the ensemble statistics' problem 2: an
error bar the scatter contradicts is not the one to stop on). A fit flagged as failed (on a bound,
not converged: ``results.is_caution`` says which flags only caution) stays out.

The decision is "enough" once every target (PARAM:PCT, the error bar as a percentage of the value)
is met with at least ``MIN_MANEUVERS`` maneuvers and, with ``--discriminate``, the effect's predicted
size is detectable on the maneuvers flown (``model.detectability.assess``); "not yet" otherwise,
with the flight ``design`` proposes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Final

import numpy as np

from .pooled import weighted
from .results import ManeuverResult, is_caution
from .settings import Settings

Targets = Mapping[str, float]

#: the fewest maneuvers "enough" is said on: one fit's error bar is not checked by any scatter
MIN_MANEUVERS: Final = 2
#: targets when none is given: the paper's pitch-damping and control derivatives to 5 %
DEFAULT_TARGETS: Final = {"Cmq": 5.0, "Cmde": 5.0}


@dataclass(frozen=True, kw_only=True)
class ParamStat:
    name: str
    n: int
    mean: float
    std: float  # of the weighted mean, Birge-widened
    birge: float
    target_pct: float | None

    @property
    def pct(self) -> float:
        return 100.0 * self.std / abs(self.mean) if self.mean else float("inf")

    @property
    def ratio(self) -> float | None:
        """The error bar over its target (<= 1: met)."""
        return self.pct / self.target_pct if self.target_pct else None

    def to_dict(self) -> dict[str, Any]:
        return {"n": self.n, "mean": self.mean, "std": self.std, "pct": self.pct, "birge_ratio": self.birge,
                "target_pct": self.target_pct, "ratio_to_target": self.ratio}


@dataclass(frozen=True, kw_only=True)
class Decision:
    enough: bool
    model: str
    n_maneuvers: int
    params: Mapping[str, ParamStat]
    text: str
    detectability: Mapping[str, Any] | None = None
    advice: Mapping[str, Any] | None = None
    left_out: tuple[str, ...] = field(default=())
    final: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"type": "decision", "enough": self.enough, "final": self.final, "model": self.model,
                "n_maneuvers": self.n_maneuvers, "params": {k: p.to_dict() for k, p in self.params.items()},
                "detectability": dict(self.detectability) if self.detectability else None,
                "advice": dict(self.advice) if self.advice else None, "left_out": list(self.left_out),
                "text": self.text}

    def ensemble_text(self) -> str:
        """The running ensemble in one line: each parameter's mean with its error bar and, with a target, the
        error bar's ratio to it ("Cmq -18.30 ±0.24 (1.3 %, 0.27 of the target)")."""
        order = [k for k, p in self.params.items() if p.target_pct] + [
            k for k in ("Cmq", "Cmde", "CLa_t", "CLde") if k in self.params and not self.params[k].target_pct]
        parts = []
        for k in order:
            p = self.params[k]
            tail = f", {p.ratio:.2g} of the target" if p.ratio is not None else ""
            parts.append(f"{k} {p.mean:.4g} ±{p.std:.2g} ({p.pct:.2g} %{tail})")
        n = self.n_maneuvers
        return f"ensemble ({self.model}, {n} maneuver{'s' * (n != 1)}): " + ", ".join(parts)

    def as_final(self) -> Decision:
        return replace(self, final=True)


def decision_model(settings: Settings) -> str:
    models = tuple(settings.estimator.models)
    return "unsteady" if "unsteady" in models else models[0]


def param_stats(results: Sequence[ManeuverResult], model: str, targets: Targets) -> tuple[dict[str, ParamStat],
                                                                                            list[str]]:
    """Each parameter's weighted mean over the sound fits, and the maneuvers left out (why)."""
    values: dict[str, list[tuple[float, float]]] = {}
    left_out = []
    for m in results:
        e = m.estimates.get(model)
        if e is None:
            continue
        bad = [f for f in m.flags.get(model, ()) if not is_caution(f)]
        if bad:
            left_out.append(f"#{m.index}: {'; '.join(bad)}")
            continue
        for k, v in e.params.items():
            s = float(e.std_corrected.get(k, np.nan))
            if np.isfinite(v) and np.isfinite(s) and s > 0:
                values.setdefault(k, []).append((float(v), s))
    out = {}
    for k, pairs in values.items():
        v, s = np.array(pairs).T
        mean, std, chi2 = weighted(v, s)
        # Widened wherever the scatter exceeds the error bars (no test first): an error bar to stop on.
        birge = float(np.sqrt(chi2 / (v.size - 1))) if v.size > 1 else 1.0
        out[k] = ParamStat(name=k, n=int(v.size), mean=mean, std=std * max(1.0, birge), birge=birge,
                           target_pct=targets.get(k))
    return out, left_out


def detectability_now(results: Sequence[ManeuverResult], effect: str, settings: Settings,
                      aircraft: Any) -> dict[str, Any] | None:
    """The effect's smallest detectable size on the maneuvers so far (``model.detectability.assess`` at the
    base fit, each maneuver's own residual noise), and physics' prediction; None before two maneuvers."""
    from indicial.model.detectability import assess
    from indicial.model.effects import CANDIDATES
    from indicial.model.noise import noise_spectrum

    items, noise, point = [], [], None
    for m in results:
        est = m.estimates.get("steady") or next(iter(m.estimates.values()))
        ac = aircraft.with_flight(replace(aircraft.flight, airspeed=m.flight["airspeed_mps"], rho=m.flight["rho_kgm3"]))
        items.append((m.data, ac))
        noise.append(np.maximum(noise_spectrum(m.data.de, est.residuals), 1e-300))
        point = dict(est.params) if point is None else point
    if len(items) < 2 or point is None:
        return None
    union = effect == "unsteady"  # not a candidate of its own: assess's extra
    det = assess(items, noise, base="steady", free=settings.estimator.free, point=point,
                 candidates=() if union else (effect,), extra=("unsteady",) if union else (),
                 n_candidates=len(CANDIDATES), with_bias=False)
    e = det.effects.get(effect)
    return None if e is None else {"effect": effect, **e.to_dict()}


def advice(design: Any, aircraft: Any) -> dict[str, Any] | None:
    """What ``design`` proposes to fly, with ArduPlane's SID_* values for it."""
    if design is None:
        return None
    d = design.input
    doc: dict[str, Any] = {"kind": d.kind, "band_hz": list(d.band_hz), "duration_s": d.duration_s,
                           "amplitude_deg": float(np.rad2deg(d.amplitude)), "repeats": design.repeats}
    if d.kind == "chirp":
        doc["sysid_params"] = design.sysid_params(aircraft.elevator_throw_rad)
    return doc


def advice_text(doc: Mapping[str, Any] | None) -> str:
    if not doc:
        return "fly another maneuver"
    lo, hi = doc["band_hz"]
    sid = doc.get("sysid_params")
    params = f" ({', '.join(f'{k}={v:g}' for k, v in sid.items())})" if sid else ""
    return f"fly {doc['kind']} {lo:.2g}-{hi:.2g} Hz {doc['duration_s']:g} s at {doc['amplitude_deg']:.2g} deg{params}"


def decide(results: Sequence[ManeuverResult], targets: Targets, settings: Settings, *,
           discriminate: str | None = None, design: Any = None, aircraft: Any = None) -> Decision:
    """The decision after these maneuvers (see the module notes)."""
    model = decision_model(settings)
    targets = dict(targets) or dict(DEFAULT_TARGETS)
    stats, left_out = param_stats(results, model, targets)
    missing = [k for k in targets if k not in stats]
    met = {k: (stats[k].ratio or float("inf")) <= 1.0 for k in targets if k in stats}
    n = max((p.n for p in stats.values()), default=0)
    det = detectability_now(results, discriminate, settings, aircraft) if discriminate and aircraft else None
    detectable = True if not discriminate else bool(det and det.get("detectable"))
    enough = not missing and all(met.values()) and n >= MIN_MANEUVERS and detectable
    shown = [k for k in targets if k in stats] + [k for k in ("Cmq", "Cmde", "CLa_t", "CLde")
                                                   if k in stats and k not in targets]
    parts = [f"{k} +-{stats[k].pct:.2g} %" + (f" (target {targets[k]:g} %)" if k in targets else "") for k in shown]
    if det is not None:
        parts.append(f"{discriminate} {'detectable' if det.get('detectable') else 'not detectable yet'} "
                     f"(smallest {det['min_detectable']:.2g}, predicted {det['predicted']:g})")
    adv = None if enough else advice(design() if callable(design) else design, aircraft)
    if enough:
        text = "enough: " + ", ".join(parts)
    else:
        why = [f"{k} not estimated" for k in missing]
        why += [f"{MIN_MANEUVERS} maneuvers needed"] if n < MIN_MANEUVERS else []
        text = f"not yet: {advice_text(adv)}; " + ", ".join(why + parts)
    return Decision(enough=enough, model=model, n_maneuvers=len(results), params=stats, text=text,
                    detectability=det, advice=adv, left_out=tuple(left_out))


__all__ = ["DEFAULT_TARGETS", "Decision", "ParamStat", "Targets", "decide", "param_stats"]
