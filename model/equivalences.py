"""What these data cannot tell apart: families of effects that fit alike, and the Fisher equivalences.

``FAMILIES`` and ``SUPPORTED`` steer the search (``model.diagnose_search``): a family member with
physical support is named before an equivalent one without. ``equivalences`` measures, at the
named model, which candidates' sensitivity columns are nearly collinear or an exact sum of two
others. Everything here is numbers and names; the sentences that say them are
``pipeline.diagnose_text``'s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from itertools import combinations
from typing import Any

import numpy as np

from .effects import EFFECTS
from .response import ModelName
from .sensitivities import Item, sensitivities

#: Effects that fit alike on elevator-only data (docs/DIAGNOSE_PAIRS.md): the delays, and the
#: alpha-dot family (q and alpha-dot nearly collinear; a small phase lead or lag of alpha).
FAMILIES: tuple[frozenset[str], ...] = (
    frozenset({"input_delay", "q_sensor_delay", "alpha_sensor_delay"}),
    frozenset({"Cmadot", "CLq", "CLadot", "unsteady_lift", "downwash_lag", "vane_offset", "alpha_sensor_delay",
               "alpha_sensor_lag"}),
)

#: Effects with physical support, named before an equivalent one without (the reasons are
#: ``pipeline.diagnose_text.SUPPORT``).
SUPPORTED: frozenset[str] = frozenset({"input_delay", "CLq", "unsteady_lift", "downwash_lag"})


def family(effect: str) -> list[str]:
    """The effects that fit alike with ``effect`` on elevator-only data, supported ones first."""
    return sorted({a for f in FAMILIES if effect in f for a in f}, key=lambda a: (a not in SUPPORTED, a))


def equivalences(items: Sequence[Item], noise: Sequence[np.ndarray], base: ModelName, free: Sequence[str],
                 point: Mapping[str, float], candidates: Sequence[str], named: Sequence[str], *,
                 collinear: float = 0.97) -> list[dict[str, Any]]:
    """Candidates these data cannot tell apart, from the Fisher information at ``point``.

    Each candidate with one parameter gives a sensitivity column; the base model's free
    parameters (always fitted) are projected out. Two candidates fitted together would have
    estimates correlated by -cos(angle) between their columns: ``|corr| >= collinear`` is
    "nearly collinear" (kind ``collinear``, with ``correlation`` and the ratio of the changes
    in ``coefficients``). A candidate whose column two others reproduce with
    ``R^2 >= 1 - (1 - collinear) / 30`` (0.999) is their sum in disguise (kind ``sum``, with
    ``r2`` and both ``coefficients``; tau_de's column is exactly tau_alpha's plus tau_q's).
    Only relations with a named effect in them are returned, the strongest first.
    """
    cands = [c for c in candidates if len(EFFECTS[c].params) == 1 and EFFECTS[c].params[0] not in free]
    if len(cands) < 2:
        return []
    pars = [EFFECTS[c].params[0] for c in cands]
    Jb = sensitivities(items, noise, base, point, list(free))
    Jc = sensitivities(items, noise, base, point, pars)
    Jc = Jc - Jb @ np.linalg.lstsq(Jb, Jc, rcond=None)[0]
    norm = np.linalg.norm(Jc, axis=0)
    ok = norm > 1e-12 * max(norm.max(), 1e-300)
    involved = set(named)
    found, collinear_pairs = _collinear(Jc, norm, ok, cands, pars, involved, collinear)
    found += _sums(Jc, norm, ok, cands, pars, involved, collinear_pairs, collinear)
    # Exact ones first (the delays' identity), then by strength.
    found.sort(key=lambda e: -(e.get("r2") or abs(e.get("correlation", 0.0))))
    return found


def _collinear(Jc: np.ndarray, norm: np.ndarray, ok: np.ndarray, cands: list[str], pars: list[str],
               involved: set[str], collinear: float) -> tuple[list[dict[str, Any]], set[frozenset[str]]]:
    """The nearly collinear pairs with a named effect in them, and every collinear pair."""
    found: list[dict[str, Any]] = []
    pairs: set[frozenset[str]] = set()
    for i, j in combinations(range(len(cands)), 2):
        if not (ok[i] and ok[j]):
            continue
        corr = -float(Jc[:, i] @ Jc[:, j] / (norm[i] * norm[j]))
        if abs(corr) < collinear:
            continue
        pairs.add(frozenset((cands[i], cands[j])))
        if {cands[i], cands[j]} & involved:
            ratio = float(Jc[:, i] @ Jc[:, j] / norm[j] ** 2)
            found.append({"kind": "collinear", "effects": (cands[i], cands[j]), "correlation": corr,
                          "coefficients": {pars[j]: ratio}})
    return found, pairs


def _sums(Jc: np.ndarray, norm: np.ndarray, ok: np.ndarray, cands: list[str], pars: list[str], involved: set[str],
          collinear_pairs: set[frozenset[str]], collinear: float) -> list[dict[str, Any]]:
    """The candidates two others reproduce all but exactly, with a named effect in the trio."""
    # Collinear candidates stand for each other (a first-order lag is a delay to first order):
    # the sums are sought among one representative of each group, the named one if any.
    rep = list(range(len(cands)))
    for pair in collinear_pairs:
        i, j = sorted(cands.index(e) for e in pair)
        ri, rj = rep[i], rep[j]
        keep = rj if cands[rj] in involved and cands[ri] not in involved else ri
        rep = [keep if r in (ri, rj) else r for r in rep]
    reps = sorted({r for k, r in enumerate(rep) if ok[k]})
    r2_min = 1.0 - (1.0 - collinear) / 30.0  # a sum must be all but exact (0.999 at the default)
    found: list[dict[str, Any]] = []
    for trio in combinations(reps, 3):
        if not {cands[k] for k in trio} & involved:
            continue
        forms = []
        for c in trio:
            a, b = (k for k in trio if k != c)
            A = Jc[:, [a, b]]
            beta, *_ = np.linalg.lstsq(A, Jc[:, c], rcond=None)
            r2 = 1.0 - float(np.sum((Jc[:, c] - A @ beta) ** 2)) / norm[c] ** 2
            # Said once per trio, in the form with the most positive terms ("a + b ≈ c").
            forms.append((-int(np.sum(beta > 0)), cands[c] not in involved, a, b, c, beta, r2))
        _, _, a, b, c, beta, r2 = min(forms, key=lambda f: f[:2])
        if r2 >= r2_min:
            found.append({"kind": "sum", "effects": (cands[a], cands[b], cands[c]), "r2": r2,
                          "coefficients": {pars[a]: float(beta[0]), pars[b]: float(beta[1])}})
    return found


__all__ = ["FAMILIES", "SUPPORTED", "equivalences", "family"]
