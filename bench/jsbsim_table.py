"""The JSBSim validation table and what each of the generator's choices is worth.

    python -m bench.jsbsim_table            # table, ablations, noise seeds, passes (~3 min)
    python -m bench.jsbsim_table table      # only the table of docs/JSBSIM_VALIDATION.md
    python -m bench.jsbsim_table nz         # alpha + q against alpha + q + nz (~1 min)

``table``: testbed.jsbsim_flights' logs (seeded noise) through ``indicial identify``
with the steady model, the steady model + CLq and the unsteady model; per maneuver and pooled
(inverse-variance weighted) against JSBSim's linearisation.

``ablations``: noise-free logs, the steady model + CLq, with one of the generator's choices
undone at a time (the deflection logged as the value held before the sample, JSBSim at
400 Hz, the trim at 100 kt), so that each choice's effect is measured, not asserted.

``seeds``: ten noise seeds of the shipped logs: the mean and the seed-to-seed standard deviation
of each estimate, per maneuver and pooled, which is what the tests' tolerances are set against.
``seeds_nz``: the same with the accelerometer in the logs (``make_flights(imu=True)``, as an ArduPlane
tlog carries RAW_IMU) and identify's default fit (nz a third output, CLq beside it).

``passes``: pooled steady + CLq estimates with one noise-estimation pass and with the default
three, noise-free and over six noise seeds (how much the reweighting moves the lift terms).
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from testbed import jsbsim_flights as jf

PARAMS = ("Cmq", "Cmde", "CLde", "CLq")


@contextmanager
def _setting(**values: Any) -> Iterator[None]:
    """Module constants of the generator set for one run (SIM_HZ, TRIM_KTS)."""
    old = {k: getattr(jf, k) for k in values}
    for k, v in values.items():
        setattr(jf, k, v)
    try:
        yield
    finally:
        for k, v in old.items():
            setattr(jf, k, v)


def _errors(fl: jf.Flights, est: jf.Estimates, kind: str) -> str:
    truth = fl.truth.params()
    vals = {p: (jf.pooled(est, p)[0] if kind == "pooled" else est[kind][p][0]) for p in PARAMS}
    return " | ".join(f"{100 * (vals[p] / truth[p] - 1):+.1f} %" for p in PARAMS)


def table() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        print(jf.table_markdown(jf.make_flights(Path(tmp))))


def nz() -> None:
    """The accelerometer as a third output: the logs with RAW_IMU (``make_flights(imu=True)``), steady
    + CLq fitted on alpha and q alone and on alpha, q and nz (docs/JSBSIM_VALIDATION.md)."""
    with tempfile.TemporaryDirectory() as tmp:
        fl = jf.make_flights(Path(tmp) / "f", imu=True)
        aq = Path(tmp) / "aq.toml"
        aq.write_text('[estimator]\noutputs = ["alpha", "q"]\n', encoding="utf-8")
        fit = ["--model", "steady", "--with", "CLq"]
        two, three = jf.identify(fl, [*fit, "--settings", str(aq)]), jf.identify(fl, fit)
        truth = fl.truth.params()
        print("| maneuver | parameter | truth | alpha + q | alpha + q + nz | std ratio |\n|---|---|---|---|---|---|")
        for kind in [*fl.logs, "pooled"]:
            for k in jf.TABLE_PARAMS:
                (va, sa), (vb, sb) = ((jf.pooled(e, k) if kind == "pooled" else e[kind][k]) for e in (two, three))
                print(f"| {kind} | {k} | {truth[k]:.3f} | {va:.3f} ± {sa:.3f} ({100 * (va / truth[k] - 1):+.1f} %) | "
                      f"{vb:.3f} ± {sb:.3f} ({100 * (vb / truth[k] - 1):+.1f} %) | {sb / sa:.2f} |")


def ablations() -> None:
    variants: list[tuple[str, dict[str, Any], dict[str, Any]]] = [
        ("as shipped", {}, {}),
        ("de logged as the value held before the sample", {}, {"centred_de": False}),
        ("JSBSim at 400 Hz", {"SIM_HZ": 400}, {}),
        ("JSBSim at 800 Hz", {"SIM_HZ": 800}, {}),
        ("JSBSim at 1600 Hz", {"SIM_HZ": 1600}, {}),
        ("trim at 100 kt", {"TRIM_KTS": 100.0}, {}),
    ]
    print("| noise-free logs, steady + CLq | maneuver | " + " | ".join(PARAMS) + " |")
    print("|---|---|" + "---|" * len(PARAMS))
    for label, consts, opts in variants:
        with _setting(**consts), tempfile.TemporaryDirectory() as tmp:
            fl = jf.make_flights(Path(tmp), noise=0.0, **opts)
            est = jf.identify(fl, jf.FITS["steady + CLq"])
            for kind in [*fl.logs, "pooled"]:
                print(f"| {label} | {kind} | {_errors(fl, est, kind)} |", flush=True)


def seeds(n: int = 10, imu: bool = False) -> None:
    """Mean error and seed-to-seed std per maneuver over ``n`` noise seeds; with ``imu`` the logs carry
    the accelerometer and the fit is identify's default (nz a third output, CLq beside it)."""
    fits = {"default, alpha + q + nz": jf.FITS["steady"]} if imu else \
        {label: jf.FITS[label] for label in ("steady", "steady + CLq")}
    runs: dict[str, list[jf.Estimates]] = {label: [] for label in fits}
    truth: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for s in range(n):
            fl = jf.make_flights(Path(tmp) / str(s), seed=1000 + 10 * s, imu=imu)
            truth = fl.truth.params()
            for label in runs:
                runs[label].append(jf.identify(fl, fits[label]))
    print("| fit | maneuver | " + " | ".join(f"{p}: mean, std [% of truth]" for p in PARAMS) + " |")
    print("|---|---|" + "---|" * len(PARAMS))
    for label, ests in runs.items():
        for kind in [*ests[0], "pooled"]:
            cells = []
            for p in PARAMS:
                if p not in next(iter(ests[0].values())):
                    cells.append("-")
                    continue
                v = np.array([jf.pooled(e, p)[0] if kind == "pooled" else e[kind][p][0] for e in ests])
                err = 100 * (v / truth[p] - 1)
                cells.append(f"{err.mean():+.1f}, {100 * v.std(ddof=1) / abs(truth[p]):.1f}")
            print(f"| {label} | {kind} | " + " | ".join(cells) + " |", flush=True)


def passes(n: int = 6) -> None:
    """Pooled steady + CLq estimates with one noise-estimation pass and with the default three."""
    import dataclasses

    from indicial.model import Aircraft
    from indicial.pipeline.identify import identify_log
    from indicial.pipeline.settings import Settings

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        fl = jf.make_flights(folder, noise=0.0)
        truth, ac = fl.truth.params(), Aircraft.load(fl.aircraft)
        recs = {m.kind: jf.fly(m, jf._fdm())[0] for m in jf.MANEUVERS}
        base = Settings().with_models(("steady",)).with_effects(("CLq",))
        print("| noise passes | sensor noise | " + " | ".join(PARAMS) + " |")
        print("|---|---|" + "---|" * len(PARAMS))
        for npass in (1, 3):
            settings = dataclasses.replace(base, estimator=dataclasses.replace(base.estimator, noise_passes=npass))
            for noise, seeds_ in ((0.0, [0]), (1.0, range(n))):
                pooled: dict[str, list[float]] = {p: [] for p in PARAMS}
                for seed in seeds_:
                    est: jf.Estimates = {}
                    for kind, rec in recs.items():
                        path = folder / f"{kind}_seed.tlog"
                        jf.write_tlog(path, rec, seed=2000 + seed, noise=noise)
                        fit = identify_log(path, ac, settings).maneuvers[0].estimates["steady"]
                        est[kind] = {p: (fit.params[p], fit.std[p]) for p in fit.params}
                    for p in PARAMS:
                        pooled[p].append(jf.pooled(est, p)[0])
                label = "none" if noise == 0 else f"{n} seeds"
                cells = [f"{100 * (np.mean(v) / truth[p] - 1):+.1f} %" for p, v in pooled.items()]
                print(f"| {npass} | {label} | " + " | ".join(cells) + " |", flush=True)


def main(argv: list[str] | None = None) -> int:
    parts = {"table": table, "nz": nz, "ablations": ablations, "seeds": seeds,
             "seeds_nz": lambda: seeds(imu=True), "passes": passes}
    names = (argv if argv is not None else sys.argv[1:]) or list(parts)
    for name in names:
        if name not in parts:
            print(f"bench.jsbsim_table: unknown part {name!r}; parts are {', '.join(parts)}", file=sys.stderr)
            return 2
        print(f"\n## {name}\n")
        parts[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main())
