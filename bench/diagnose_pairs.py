"""Every pair of the effects library hidden at once: does `diagnose` name both?

``python -m bench.diagnose_pairs [--seed N]`` simulates, for each of the 45 pairs of the ten
candidates, six maneuvers (3211, doublet, chirp, twice) of the paper's aircraft with both
effects in the truth (``model.time_response``, sensor noise 0.05 deg in alpha and 0.1 deg/s in
q, 0.1-2 Hz), runs ``model.diagnose.diagnose`` and prints a Markdown table: what it named,
whether both hidden effects are among them, the misfit left, adequacy, and the equivalences
it reported (the reason a pair is not identifiable). docs/DIAGNOSE_PAIRS.md holds the table
of a run. About 2-4 s a pair on one core.
"""

from __future__ import annotations

import argparse
import time
from itertools import combinations

import numpy as np
from indicial.model import Aircraft, ManeuverData, full_parameters, time_response, truth_overrides
from indicial.model.diagnose import Diagnosis, diagnose
from indicial.model.effects import CANDIDATES
from indicial.model.inputs import InputDesign, render
from indicial.pipeline.diagnose_text import equivalence_text

#: Strength of each effect when hidden (the single-effect tests' values; CLq the tail's prior,
#: CLadot about the tail's downwash-lag share of a light aircraft's CLq + CLadot).
STRENGTH = {"unsteady_lift": 1.0, "downwash_lag": 1.0, "Cmadot": -12.0, "CLq": 3.85, "CLadot": 3.0,
            "input_delay": 0.06, "alpha_sensor_delay": 0.06, "q_sensor_delay": 0.03, "vane_offset": 1.5,
            "alpha_sensor_lag": 0.08}
KINDS = ("3211", "doublet", "chirp", "3211", "doublet", "chirp")


def maneuvers(ac: Aircraft, effects: dict[str, float], seed: int) -> list[tuple[ManeuverData, Aircraft]]:
    """Six maneuvers flown with ``effects`` in the truth; white sensor noise; 0.1-2 Hz."""
    truth = full_parameters(ac, "steady", truth_overrides(effects))
    rng = np.random.default_rng(seed)
    dt, items = 0.02, []
    for kind in KINDS:
        d = InputDesign(kind=kind, amplitude=np.deg2rad(2.0), pulse_s=0.4, duration_s=14.0, band_hz=(0.1, 2.0))
        t = np.arange(0, d.length_s + 10, dt)
        de, _ = render(d, t, 1.0)
        r = time_response(ac, truth, de, dt)
        noise = np.deg2rad([0.05, 0.1])[:, None] * rng.standard_normal((2, t.size))
        f = np.fft.rfftfreq(t.size, dt)
        band = (f >= 0.1) & (f <= 2.0)
        X = np.fft.rfft(np.vstack([de, np.stack([r.alpha, r.q]) + noise]), axis=-1)[:, band] * dt
        items.append((ManeuverData(omega=2 * np.pi * f[band], de=X[0], Y=X[1:]), ac))
    return items


def row(pair: tuple[str, ...], dg: Diagnosis, seconds: float) -> str:
    both = set(pair) <= set(dg.named)
    # The named-first swaps and near-alike alternatives of the headline ("Equivalent: ..."), then the
    # Fisher-information equivalences that involve a hidden effect.
    alike = [(f"{x['named']} named for {x['other']}" if x["swapped"] else f"{x['other']} fits nearly as {x['named']}")
             + f" ({x['misfit_other']:.3f} vs {x['misfit']:.3f})" for x in dg.equivalent_named]
    eqs = "; ".join(alike + [equivalence_text(e).split(" on these data")[0] for e in dg.equivalences
                             if set(e["effects"]) & set(pair)]) or "-"
    return (f"| {' + '.join(pair)} | {', '.join(dg.named) or '-'} | {'yes' if both else '**no**'} | "
            f"{dg.misfit_final:.2f} | {'yes' if dg.adequate else 'no'} | {eqs} | {seconds:.1f} |")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m bench.diagnose_pairs")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--triples", action="store_true", help="also a few triples")
    args = ap.parse_args(argv)
    ac = Aircraft.preset("paper-table3")
    print("| hidden | named | both named | misfit left [x noise] | adequate | equivalences reported | s |")
    print("|---|---|---|---|---|---|---|")
    sets: list[tuple[str, ...]] = list(combinations(CANDIDATES, 2))
    if args.triples:
        sets += [("input_delay", "vane_offset", "CLq"), ("unsteady_lift", "q_sensor_delay", "vane_offset")]
    found = 0
    for s in sets:
        t0 = time.perf_counter()
        dg = diagnose(maneuvers(ac, {e: STRENGTH[e] for e in s}, args.seed))
        found += set(s) <= set(dg.named)
        print(row(s, dg, time.perf_counter() - t0), flush=True)
    print(f"\n{found} of {len(sets)} sets named in full (seed {args.seed})")


if __name__ == "__main__":
    main()
