"""Do the error bars cover the truth? The JSBSim fleet's noisy flights over several noise seeds (issue 23 item 3).

    python -m bench.fleet_coverage              # every aircraft, 8 seeds; writes docs/FLEET_COVERAGE.md
    python -m bench.fleet_coverage 4 A320 T37   # 4 seeds of some aircraft (the doc is left alone)
    python -m bench.fleet_coverage --half       # half the input and half the noise: the same signal-to-noise
    python -m bench.fleet_coverage 8 T37 --rows rows.json   # and every (maneuver, fit) row as JSON

``bench.fleet`` counts coverage over one noise seed per flight, and its tlog and .bin of a flight are the
same flight twice: its 176 pairs are 88 independent ones, and a single gust's tail (the A320 chirp's CLa
5.4 std off on that seed; 10 other seeds give 0.0-3.6) moves the figure by a pair. Here each aircraft
flies its three maneuvers with fresh gust and sensor noise per seed (``Plane.seed`` 100 (1 + its own) + s, the
fleet's own noise levels, tlogs only), and each log is identified with only ``--aircraft`` (the default
fit), with the residuals weighted across outputs (``[estimator] noise_weighting``) and with the lift's
own speed term taken as known from the logged airspeed (``[estimator] speed_lift``).

Per fit: the coverage over the sound fits (no flag, not model-inadequate) with its Wilson 95 % interval,
and per (aircraft, maneuver, parameter) over the seeds the scatter of the estimates against their mean
corrected std (about 1 where the error bars are the estimates' own noise) and the mean's offset from the
truth in standard errors of the seeds' mean (far from 0: a bias of the model against JSBSim's aircraft,
which no error bar of noise covers).

And what the ensemble adds: per (aircraft, seed), ``indicial ensemble`` on its three logs (the steady
model, as the default fit) tests whether the maneuvers, flown at one trim, agree within their corrected
error bars (problem 1). An aircraft that is not linear over its maneuvers gives each input its own
describing function, each fitting its own data to the noise, so no residual test of one fit can see it;
their disagreement can. The default fit's coverage is given again with the error bars that ensemble gives
each fit (its results table's ``<param>_std_ensemble``: the corrected std widened by the Birge ratio where
the three maneuvers disagree, ``pipeline.ensemble_stats.scale_factor``), and over the seeds whose ensemble
finds no problem 1.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from bench.fleet import ACROSS, COVERED, _estimate, _truth
from testbed import jsbsim_fleet as fleet

DOC = Path(__file__).resolve().parent.parent / "docs" / "FLEET_COVERAGE.md"
SEEDS = 8
FIT_LABELS = ("default", "across outputs", "speed lift")
#: The default fit where the ensemble of its seed's maneuvers is consistent (no problem 1).
CONSISTENT = "default, ensemble without problem 1"
#: The default fit with the ensemble's error bars (widened by the Birge ratio where the maneuvers disagree).
WIDENED = "default, ensemble-widened error bars"


def _one(args: tuple[str, int, float]) -> list[dict]:
    """The three noisy flights of one aircraft and seed (input and noise scaled by ``scale``), identified with
    each fit: one row per (maneuver, fit)."""
    name, s, scale = args
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cfg, lift = Path(tmp) / "across.toml", Path(tmp) / "lift.toml"
        cfg.write_text(ACROSS[1], encoding="utf-8")
        lift.write_text("[estimator]\nspeed_lift = true\n", encoding="utf-8")
        fits = {"default": ("--model", "steady"), "across outputs": ("--model", "steady", "--settings", str(cfg)),
                "speed lift": ("--model", "steady", "--settings", str(lift))}
        base = fleet.BY_NAME[name]
        plane = dataclasses.replace(base, seed=100 * (1 + base.seed) + s)  # not the fleet's own seeds
        fl = fleet.make_flights(Path(tmp) / name, plane, variants=("noisy",), formats=("tlog",), amplitude=scale,
                                noise=scale)
        for (kind, _, _), log in fl.logs.items():
            for label, opts in fits.items():
                o = fleet.identify_log(log, fl.aircraft, opts)
                est = {p: _estimate(o, p) for p in COVERED}
                rows.append({"name": name, "kind": kind, "seed": s, "fit": label, "identified": o.identified,
                             "sound": o.identified and fleet.sound(o),
                             "truth": {p: _truth(fl.truth, p) for p in COVERED},
                             "est": {p: e for p, e in est.items() if e is not None}})
        problem1 = _problem1(fl, Path(tmp))
        widened = _widened(fl, Path(tmp), [r for r in rows if r["fit"] == "default"])
    return [{**r, "problem1": problem1} for r in [*rows, *widened]]


def _problem1(fl: fleet.Flights, tmp: Path) -> list[str] | None:
    """``indicial ensemble`` (the steady model, as the default fit) on the seed's three logs: the parameters
    in which it finds problem 1, the maneuvers' scatter beyond their corrected error bars ([] where it
    finds none; None where it could not test, fewer than two maneuvers identified)."""
    v = fleet.ensemble_verdicts(fl, "noisy", tmp / "ensemble")[fleet.PROBLEMS[0][0]]
    if not v.get("tested"):
        return None
    return list(v.get("parameters") or []) if v.get("present") else []


def _widened(fl: fleet.Flights, tmp: Path, default: list[dict]) -> list[dict]:
    """The default fits again with the error bars the ensemble of ``_problem1`` gives them: its results
    table's ``<param>_std_ensemble`` (corrected std widened where the three maneuvers scatter beyond them;
    the corrected std where the ensemble could not check it), the ensemble's own fit of the same log."""
    from indicial.pipeline import schema
    from indicial.pipeline.store import read_results

    table = tmp / "ensemble" / "results.parquet"
    if not table.exists():
        return []
    df = read_results(table)
    names = {kind: Path(p).name for (kind, v, fmt), p in fl.logs.items() if v == "noisy" and fmt == "tlog"}
    out = []
    for r in default:
        mine = df[(df[schema.LOG] == names[r["kind"]]) & (df[schema.MODEL] == "steady")]
        if not len(mine):
            continue
        est = {}
        for p, (value, std) in r["est"].items():
            wide = float(mine.iloc[0].get(schema.std_ensemble_col(p), math.nan))
            same = math.isclose(float(mine.iloc[0][schema.value_col(p)]), value, rel_tol=1e-6, abs_tol=1e-12)
            est[p] = (value, wide if math.isfinite(wide) and same else std)
        out.append({**r, "fit": WIDENED, "est": est})
    return out


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion k / n."""
    if n == 0:
        return (math.nan, math.nan)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


def _covered(rows: list[dict], params: tuple[str, ...] = COVERED) -> tuple[int, int]:
    """Of the rows' (fit, parameter) pairs, how many hold the truth within 2 corrected std, and how many there are."""
    hits = [abs(r["est"][p][0] - r["truth"][p]) <= 2 * r["est"][p][1] for r in rows for p in params if p in r["est"]]
    return sum(hits), len(hits)


def tables(rows: list[dict], seeds: int) -> list[str]:
    out = ["| fit | " + " | ".join(COVERED) + " | all | 95 % interval (all) | sound fits | all, every identified fit "
           "| within 10 % of the truth, every identified fit |", "|---" * (len(COVERED) + 6) + "|"]
    for label in (*FIT_LABELS, WIDENED, CONSISTENT):
        if label == CONSISTENT:  # the default fit's sound fits of the seeds whose ensemble finds no problem 1
            mine = [r for r in rows if r["fit"] == "default" and r["sound"] and r["problem1"] == []]
        else:
            mine = [r for r in rows if r["fit"] == label and r["sound"]]
        cells, K, N = [], 0, 0
        for p in COVERED:
            k, n = _covered(mine, (p,))
            cells.append(f"{k}/{n} ({100 * k / max(n, 1):.0f} %)")
            K, N = K + k, N + n
        lo, hi = wilson(K, N)
        every = [r for r in rows if r["fit"] == (label if label != CONSISTENT else "default") and r["identified"]
                 and (label != CONSISTENT or r["problem1"] == [])]
        k_all, n_pairs = _covered(every)
        close = sum(abs(r["est"][p][0] / r["truth"][p] - 1) <= 0.1 for r in every for p in COVERED if p in r["est"])
        out.append(f"| {label} | " + " | ".join(cells) + f" | {K}/{N} ({100 * K / max(N, 1):.1f} %) | "
                   f"{100 * lo:.1f}-{100 * hi:.1f} % | {len(mine)} of {len(every)} | "
                   f"{100 * k_all / max(n_pairs, 1):.1f} % | {100 * close / max(n_pairs, 1):.1f} % |")
    flagged = {}
    for r in rows:
        if r["fit"] == "default":
            flagged.setdefault(r["name"], {})[r["seed"]] = r["problem1"]
    out += ["", f"`{CONSISTENT}`: the default fit's sound fits of the (aircraft, seed) sets in which "
            "`indicial ensemble` (the steady model, on that seed's three logs) finds no problem 1, the "
            "maneuvers' scatter beyond their corrected error bars: what a flight-test engineer keeps who heeds "
            "the ensemble (a set it could not test, fewer than two maneuvers identified, is left out too). "
            "Problem 1 found, per aircraft, in how many of its seeds (and in which parameters; untested: "
            "fewer than two maneuvers identified):", "",
            "| aircraft | problem 1 found | parameters | untested |", "|---|---|---|---|"]
    for name, per in flagged.items():
        found = [p for p in per.values() if p]
        names = sorted({x for p in found for x in p})
        out.append(f"| {name} | {len(found)} of {len(per)} | {', '.join(names) or '-'} | "
                   f"{sum(p is None for p in per.values())} |")
    out += ["", "Per aircraft: the truth within 2 corrected std over the sound fits' (maneuver, parameter) pairs of "
            "each fit (its Wilson 95 % interval), and over every aircraft but this one (what the figure above is "
            "without it):", "", "| aircraft | " + " | ".join((*FIT_LABELS, WIDENED))
            + " | default, all but this aircraft |",
            "|---" * (len(FIT_LABELS) + 3) + "|"]
    for name in flagged:
        cells = []
        for label in (*FIT_LABELS, WIDENED):
            k, n = _covered([r for r in rows if r["fit"] == label and r["sound"] and r["name"] == name])
            lo, hi = wilson(k, n)
            cells.append(f"{k}/{n} ({100 * k / max(n, 1):.0f} %, {100 * lo:.0f}-{100 * hi:.0f})" if n else "-")
        k, n = _covered([r for r in rows if r["fit"] == "default" and r["sound"] and r["name"] != name])
        out.append(f"| {name} | " + " | ".join(cells) + f" | {k}/{n} ({100 * k / max(n, 1):.1f} %) |")
    out += ["", f"Per aircraft and maneuver over the seeds (sound fits; n: how many of the {seeds}): the scatter "
            "of the estimates over their mean corrected std, and the mean's offset from the truth in standard errors "
            "of the mean (|offset| > 3: a bias no noise explains).", "",
            "| aircraft | maneuver | fit | n | " + " | ".join(f"{p} scatter/std, offset" for p in COVERED) + " |",
            "|---" * (4 + len(COVERED)) + "|"]
    keys = dict.fromkeys((r["name"], r["kind"]) for r in rows)
    for name, kind in keys:
        for label in FIT_LABELS:
            mine = [r for r in rows if (r["name"], r["kind"], r["fit"]) == (name, kind, label) and r["sound"]]
            cells = []
            for p in COVERED:
                v = np.array([r["est"][p][0] for r in mine if p in r["est"]])
                sd = np.array([r["est"][p][1] for r in mine if p in r["est"]])
                if v.size < 3:
                    cells.append("-")
                    continue
                t = mine[0]["truth"][p]
                scatter = float(np.std(v, ddof=1))
                offset = (float(v.mean()) - t) / (scatter / math.sqrt(v.size)) if scatter > 0 else math.nan
                cells.append(f"{scatter / float(sd.mean()):.2f}, {offset:+.1f}")
            out.append(f"| {name} | {kind} | {label} | {len(mine)} | " + " | ".join(cells) + " |")
    return out


def _run(names: list[str], seeds: int, scale: float) -> list[dict]:
    jobs = [(n, s, scale) for n in names for s in range(seeds)]
    rows: list[dict] = []
    with ProcessPoolExecutor(max_workers=2) as pool:
        for i, part in enumerate(pool.map(_one, jobs), 1):
            rows += part
            print(f"bench.fleet_coverage: scale {scale:g}, {i}/{len(jobs)} ({part[0]['name']} seed {part[0]['seed']})",
                  file=sys.stderr, flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    args = list(argv if argv is not None else sys.argv[1:])
    scale = 0.5 if "--half" in args else 1.0
    args = [a for a in args if a != "--half"]
    dump = None  # --rows FILE: every (maneuver, fit) row as JSON, for a study of its own
    if "--rows" in args:
        i = args.index("--rows")
        dump, args = Path(args[i + 1]), args[:i] + args[i + 2:]
    seeds = int(args.pop(0)) if args and args[0].isdigit() else SEEDS
    names = args or list(fleet.BY_NAME)
    unknown = [n for n in names if n not in fleet.BY_NAME]
    if unknown:
        print(f"bench.fleet_coverage: unknown aircraft {unknown}; the fleet is {', '.join(fleet.BY_NAME)}",
              file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = _run(names, seeds, scale)
    if dump is not None:
        dump.write_text(json.dumps(rows), encoding="utf-8")
    text = tables(rows, seeds)
    print("\n".join(text))
    if names != list(fleet.BY_NAME) or seeds != SEEDS or scale != 1.0:
        return 0
    # The whole fleet: the same at half the input and half the noise (the same signal-to-noise ratio over half
    # the aircraft's range), which tells a bias of the aircraft's non-linearity (it shrinks with the input)
    # from one of the model's structure or the fit (it does not).
    half = tables(_run(names, seeds, 0.5), seeds)
    print("\n".join(half))
    took = time.perf_counter() - t0
    DOC.write_text("\n".join([
        "# Error bars against the truth over noise seeds: the JSBSim fleet (issue 23 item 3)", "",
        (__doc__ or "").split("\n\n", 2)[2].strip(), "",
        f"Made by `python -m bench.fleet_coverage` ({took:.0f} s on a shared 2-core machine): {len(names)} "
        f"aircraft, 3 maneuvers, {seeds} seeds, tlogs.", "", "## The fleet's maneuvers", "", *text, "",
        "## Half the input, half the noise", "",
        "Each maneuver at half its amplitude, the sensor noise and the gust at half theirs: the error bars of "
        "noise stay as they were, a bias of the aircraft's non-linearity over the maneuver shrinks (about as "
        "the amplitude squared), one of the model's structure or of the fit does not. Smaller inputs go "
        "undetected on some heavy aircraft, so the mix of fits differs.", "", *half, ""]), encoding="utf-8")
    print(f"\n(written to {DOC}, {took:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
