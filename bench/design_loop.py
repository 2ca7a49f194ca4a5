"""The closed loop of issue 14 over seeds: how often the designed flight makes diagnose name the
hidden unsteady effect, against the power the design claims (tests/pipeline/test_design_loop.py
runs one seed).

    .venv/bin/python -m bench.design_loop [N_HIDDEN] [MAX_SEEDS]

Seeds run from 1 until N_HIDDEN (default 20) of them hid the effect from the three logs (nothing
indicial named before the designed flight) or MAX_SEEDS (default 3 N_HIDDEN) ran. For those, the
share after which diagnose names an indicial effect is compared with the mean claimed power,
with a 95 % Wilson interval on the share.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from indicial.model.detectability import INDICIAL

from testbed.design_loop import closed_loop, succeeded


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial share k / n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(c - h), float(c + h)


def main(n_hidden: int = 20, max_seeds: int | None = None) -> None:
    max_seeds = max_seeds or 3 * n_hidden
    named, hidden, ok, claims = 0, 0, 0, []
    for seed in range(1, max_seeds + 1):
        t = time.time()
        with tempfile.TemporaryDirectory() as d:
            r = closed_loop(seed, Path(d))
        before = bool(set(r["before_named"]) & set(INDICIAL))
        if not before:
            hidden += 1
            named += r["effect_named"]
            ok += succeeded(r)
            claims.append(r["claimed_power"])
        print(f"seed {seed}: before {r['before_named'] or 'nothing'} (min det {r['before_min_detectable']:.2f}); "
              f"design {' '.join(r['design']['simulate_args'])} claims {100 * r['claimed_power']:.0f} %; after "
              f"{r['after_named']} {r['indicial_named']} ({time.time() - t:.0f} s)", flush=True)
        if hidden >= n_hidden:
            break
    lo, hi = wilson(named, hidden)
    claim = float(np.mean(claims)) if claims else float("nan")
    print(f"hidden before the designed flight in {hidden} of {seed} seeds; after it diagnose named an indicial "
          f"effect in {named}/{hidden} = {100 * named / max(hidden, 1):.0f} % (95 % interval {100 * lo:.0f}-"
          f"{100 * hi:.0f} %), claimed power {100 * claim:.0f} % (mean); within 10 points: "
          f"{abs(named / max(hidden, 1) - claim) <= 0.10}; named with a value consistent with 1: {ok}/{hidden}")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
