"""Identification benchmarks (issue: identification in milliseconds).

On every bundled sample log (``sample_logs/``, one per format), in this process:

1. the whole ``pipeline.identify.identify_log`` against its ingest part alone
   (``open_log`` + ``canonical_channels``), so that the cost per maneuver after ingest
   (grid, detection, spectra, fits) is separated from reading the file;
2. for every maneuver ``identify_log`` accepted, the fit exactly as ``identify_log`` does it
   (``OutputErrorEstimator(ac, model=m, free=settings.estimator.free).fit(data)`` at the maneuver's
   flight condition, basis built inside): steady, unsteady, and both in turn. The baseline
   is the steady fit of the same maneuver. Targets: both <= 20 ms, unsteady <= 1.5 x steady.

Times are medians (``REPEAT`` runs per maneuver, 5 per log); the "all" row gives the median
over maneuvers and, in brackets, the slowest maneuver.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from bench import _data

REPEAT = 15
BOTH_MS = 20.0
UNSTEADY_OVER_STEADY = 1.5


def median_time(fn: Callable[[], Any], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def fit_times(m: Any, aircraft: Any, settings: Any) -> dict[str, float]:
    """Median seconds of the steady, the unsteady and both fits of one identified maneuver."""
    from indicial.model import FlightCondition, OutputErrorEstimator

    ac = aircraft.with_flight(FlightCondition(airspeed=m.flight["airspeed_mps"], rho=m.flight["rho_kgm3"]))

    def fit(models: tuple[str, ...]) -> Callable[[], Any]:
        return lambda: {mod: OutputErrorEstimator(ac, model=mod, free=settings.estimator.free).fit(m.data)
                        for mod in models}

    return {"steady": median_time(fit(("steady",)), REPEAT), "unsteady": median_time(fit(("unsteady",)), REPEAT),
            "both": median_time(fit(("steady", "unsteady")), REPEAT)}


def main() -> None:
    with _data.OtherLoad() as load:
        _main()
    print(f"   ({load.text})")


def _main() -> None:
    from indicial.ingest import ElevatorSetup
    from indicial.ingest.registry import canonical_channels, open_log
    from indicial.pipeline.identify import identify_log
    from indicial.pipeline.settings import Settings

    ac = _data.aircraft()
    settings = Settings()
    elevator = ElevatorSetup(throw_rad=ac.elevator_throw_rad, sign=ac.elevator_sign)
    logs = _data.sample_logs()
    identify_log(logs[0], ac, settings)  # imports and caches, not timed
    print(f"identify: sample_logs/, aircraft {_data.AIRCRAFT}, models {', '.join(settings.estimator.models)}; "
          f"{_data.machine()}")
    print("1. one log: ingest (open_log + canonical) against the whole identify_log [ms, median of 5]")
    print(f"   {'log':<20} {'man.':>4} {'ingest':>8} {'identify':>9} {'ingest/identify':>16} "
          f"{'after ingest / man.':>20}")
    per: list[dict[str, float]] = []
    rows = []
    for path in logs:
        t_ingest = median_time(lambda p=path: canonical_channels(open_log(p), elevator), 5)
        t_all = median_time(lambda p=path: identify_log(p, ac, settings), 5)
        res = identify_log(path, ac, settings)
        n = len(res.maneuvers)
        print(f"   {path.name:<20} {n:4d} {t_ingest * 1e3:8.1f} {t_all * 1e3:9.1f} {t_ingest / t_all:16.2f} "
              f"{(t_all - t_ingest) / max(n, 1) * 1e3:17.1f} ms")
        times = [fit_times(m, ac, settings) for m in res.maneuvers]
        per += times
        rows.append((path.name, times))
    print(f"2. one maneuver's fit as identify_log does it [ms, median of {REPEAT}]; baseline = steady")
    print(f"   {'log':<20} {'man.':>4} {'steady':>8} {'unsteady':>9} {'both':>8} {'unsteady/steady':>16} "
          f"{'both/steady':>12}")
    for name, times in rows + [("all (worst)", per)]:
        s, u, b = (np.array([t[k] for t in times]) * 1e3 for k in ("steady", "unsteady", "both"))
        ratio = u / s
        line = (f"   {name:<20} {len(times):4d} {np.median(s):8.2f} {np.median(u):9.2f} {np.median(b):8.2f} "
                f"{np.median(ratio):16.2f} {np.median(b / s):12.2f}")
        if name.startswith("all"):
            line += (f"\n   {'':<20} {'':>4} {s.max():8.2f} {u.max():9.2f} {b.max():8.2f} {ratio.max():16.2f} "
                     f"{(b / s).max():12.2f}  (slowest maneuver / largest ratio)")
        print(line)
    s, u, b = (np.array([t[k] for t in per]) * 1e3 for k in ("steady", "unsteady", "both"))
    print(f"   targets: both <= {BOTH_MS:g} ms: median {np.median(b):.1f} ms "
          f"{'met' if np.median(b) <= BOTH_MS else 'NOT met'}, every maneuver {b.max():.1f} ms "
          f"{'met' if b.max() <= BOTH_MS else 'NOT met'}; unsteady <= {UNSTEADY_OVER_STEADY:g} x steady: "
          f"median {np.median(u / s):.2f} {'met' if np.median(u / s) <= UNSTEADY_OVER_STEADY else 'NOT met'}, "
          f"every maneuver {(u / s).max():.2f} {'met' if (u / s).max() <= UNSTEADY_OVER_STEADY else 'NOT met'}")


if __name__ == "__main__":
    main()
