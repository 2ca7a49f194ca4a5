"""`indicial identify`: estimate the parameters of every maneuver in the logs."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Final

from . import progress
from .command import Command
from .errors import EXIT_OK, EXIT_PARTIAL, EXIT_USAGE, UsageError
from .options import add_aircraft, add_fit_options, add_settings, add_topic_map, aircraft, found_logs, settings
from .output import count, print_json

# Imported at start-up to build the parser (`--version` too): the library is imported by run().
if TYPE_CHECKING:
    from indicial.model import Aircraft, Estimate

    from ..results import LogResult
    from ..settings import Settings


#: Beside a parameter the fit holds at its physical limit (``model.bounds.PHYSICAL_LIMITS``: a delay or a
#: lift term that cannot be negative), and what that means, said once above the fits that have one.
AT_LIMIT: Final = "at its limit"
AT_LIMIT_NOTE: Final = ("the fit holds it at its physical limit (CLq, tau_de and the like cannot be negative): "
                        "these data put it there or beyond, and the other parameters' error bars are those with it "
                        "held")
#: Said on stderr when the logs were read but no maneuver was identified in any (still exit 0).
NO_MANEUVER_HINT = ("no maneuver identified; try --window START:END, --force, or --band LO:HI; "
                    "`indicial inspect LOG` lists what was found")


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..glossary import glossary_text

    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = "the parameters estimated (the paper's four):\n" + glossary_text()
    p.add_argument("log", nargs="+", help="log files or folders")
    add_aircraft(p)
    p.add_argument("--model", choices=["steady", "unsteady", "both"], default=None,
                   help="which models to fit (default: the settings', both)")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document on stdout: maneuvers, failed, duplicates, logs (rejections, warnings)")
    p.add_argument("--out", metavar="FILE.parquet|FILE.csv", help="the results table, Parquet or CSV by its suffix")
    add_topic_map(p)
    add_settings(p)
    add_fit_options(p)


def run(args: argparse.Namespace) -> int:
    import pandas as pd
    from indicial.ingest.errors import IngestError

    from .. import schema
    from ..extract import file_sha256
    from ..isolation import Reader
    from ..settings import SettingsError
    from ..store import TaskOutcome, atomic_write_bytes, results_parquet

    out = check_out(args.out)
    ac = aircraft(args)
    paths, skipped = found_logs("identify", args.log)
    if not paths:
        raise UsageError(f"no log files found in {', '.join(args.log)}")
    opts = settings(args, paths)
    if args.model:
        opts = opts.with_models(("steady", "unsteady") if args.model == "both" else (args.model,))
    digest = opts.digest(ac)
    if not args.json:
        print(aircraft_line(ac, args.aircraft))
    maneuvers, rows, failed, duplicates, logs = [], [], [], [], []
    first_with: dict[str, str] = {}  # content hash -> first path with it
    bar = progress.Progress(len(paths), quiet_s=progress.AFTER_S)  # one line per log, once the run has taken a while
    # Several logs are read in a worker with a time and a memory limit (``pipeline.isolation``): a log that
    # crashes, hangs or overruns the memory is one failed log, as in an ensemble. One log is read here.
    with Reader(identify_log, ac, opts, isolated=len(paths) > 1) as identify:
        for path in paths:
            try:
                sha = file_sha256(path)
            except OSError:
                sha = ""  # identify_log says why it cannot be read
            if sha and sha in first_with:  # the same log under another name: identified once
                duplicates.append({"log": path, "duplicate_of": first_with[sha]})
                print(f"indicial identify: {path}: duplicate of {first_with[sha]} (same content); identified once",
                      file=sys.stderr)
                continue
            if sha:
                first_with[sha] = path
            try:
                res = identify(path)
            except IngestError as exc:
                failed.append({"log": path, "reason": exc.reason})
                print(f"indicial identify: {exc}", file=sys.stderr)
                bar.update(TaskOutcome(path=path, sha256=sha, ok=False, reason=exc.reason))
                continue
            except SettingsError as exc:  # a hand window outside this log, a band above its Nyquist frequency
                raise UsageError(str(exc)) from None
            bar.update(TaskOutcome(path=path, sha256=sha, ok=True))
            for w in res.warnings:
                print(f"indicial identify: {path}: warning: {w}", file=sys.stderr)
            if res.partial:
                print(f"indicial identify: {path}: partial (truncated or damaged); identified up to the damage",
                      file=sys.stderr)
            maneuvers += [{**m.to_dict(path), "partial": res.partial} for m in res.maneuvers]
            mine = res.rows(digest)
            disagree, widened = _disagree(mine, opts) if len(res.maneuvers) >= 2 else ({}, {})
            logs.append(log_doc(path, res, disagree, widened))
            rows += mine
            if not args.json:
                print_result(path, res, disagree, opts.ensemble.alpha, widened)
    if out and rows:
        df = pd.DataFrame(rows)
        if out.suffix.lower() == ".csv":
            atomic_write_bytes(out, df[schema.table_order(df.columns)].to_csv(index=False).encode("utf-8"))
        else:
            atomic_write_bytes(out, results_parquet(df))
    if args.json:
        print_json({"maneuvers": maneuvers, "failed": failed, "duplicates": duplicates, "settings_sha": digest,
                    "aircraft": aircraft_doc(ac, args.aircraft), "logs": logs, "skipped": skipped})
    if logs and not maneuvers:  # every log read, none gave a maneuver: say where to go from here
        print(f"indicial identify: {NO_MANEUVER_HINT}", file=sys.stderr)
    if failed and len(failed) == len(paths):
        return EXIT_USAGE
    return EXIT_PARTIAL if failed else EXIT_OK


def identify_log(path: str | Path, ac: Aircraft, opts: Settings | None = None) -> LogResult:
    """The library's ``identify_log``, imported on the first call (a name here, so a test can stand in for it)."""
    from ..identify import identify_log as identify

    return identify(path, ac, opts)


def log_doc(path: str, res: LogResult, disagree: dict[str, list[str]] | None = None,
            widened: dict[str, dict[str, float]] | None = None) -> dict[str, object]:
    """One identified log in the JSON: what the text says of it, the rejections, the log's warnings, the
    parameters whose maneuvers disagree (``maneuvers_disagree``: model -> parameters) and the factors that
    widen their error bars to that scatter (``widened``: model -> parameter -> Birge ratio) included."""
    return {"log": path, "format": res.format, "partial": res.partial, "n_maneuvers": len(res.maneuvers),
            "rejected": [r.to_dict() for r in res.rejected], "warnings": list(res.warnings),
            "maneuvers_disagree": dict(disagree or {}), "widened": dict(widened or {})}


def _disagree(rows: list[dict[str, object]],
              opts: Settings) -> tuple[dict[str, list[str]], dict[str, dict[str, float]]]:
    """The ensemble's problem 1 on this log's fits, at the ensemble's settings, and the widening of their
    error bars it implies (``maneuvers_disagree``)."""
    import pandas as pd

    from ..ensemble_stats import maneuvers_disagree

    ens = opts.ensemble
    return maneuvers_disagree(pd.DataFrame(rows), list(opts.estimator.free), alpha=ens.alpha,
                              speed_bin_mps=ens.speed_bin_mps)


#: What the text says of a log whose maneuvers disagree (``maneuvers_disagree``).
DISAGREE = ("  the maneuvers disagree ({what}): they scatter beyond their corrected error bars at similar "
            "conditions (the ensemble's problem 1, p < {alpha:g}), so the model is not adequate over these inputs, "
            "though each fit may look good (as on an aircraft not linear over them), or the conditions differ; "
            "`indicial ensemble` on the flight's logs tests it in full{widened}")
#: Said above the fits where the residuals are weighted across outputs: what their "±" holds then.
SHIFT_NOTE = ("weighted across outputs ([estimator] noise_weighting): each ± also holds the estimate's shift from "
              "the per-output fit of the same data (the JSON's weighting_shift), what the narrower error "
              "bars leave out where the model misses something")
#: The widening of their error bars that the disagreement implies, appended to ``DISAGREE``.
WIDENED = ("; their error bars widened to hold that scatter (the Birge ratio; `indicial ensemble` gives each "
           "fit's as <param>_std_ensemble): {what}")


def aircraft_doc(ac: Aircraft, given: str | None) -> dict[str, object]:
    """Which aircraft the fits used: its name, preset or file, and whether it was asked for."""
    from indicial.model import PRESETS

    preset = given is None or str(given) in PRESETS
    return {"name": ac.name, "kind": "preset" if preset else "file", "source": ac.source,
            "default": given is None}


def aircraft_line(ac: Aircraft, given: str | None) -> str:
    """One line naming the aircraft used; without ``--aircraft`` it says the preset stands in."""
    doc = aircraft_doc(ac, given)
    if doc["default"]:
        return (f"aircraft: {ac.name} (a built-in preset standing in for your aircraft; "
                "give --aircraft FILE.toml)")
    if doc["kind"] == "preset":
        return f"aircraft: {ac.name} (built-in preset)"
    return f"aircraft: {ac.name} (file {ac.source})"


def check_out(out: str | None) -> Path | None:
    """``--out``: a .parquet or .csv file, refused before any work if it is a folder or has another suffix."""
    if not out:
        return None
    path = Path(out)
    if path.is_dir():
        raise UsageError(f"--out {out}: is a folder; give a file name ending .parquet or .csv")
    if path.suffix.lower() not in (".parquet", ".csv"):
        raise UsageError(f"--out {out}: the suffix picks the format; allowed: .parquet, .csv")
    from ..outputs import check_file

    check_file(path)  # a place that cannot be written: one line now, not after the fit
    return path


def print_result(path: str, res: LogResult, disagree: dict[str, list[str]] | None = None,
                 alpha: float = 0.0, widened: dict[str, dict[str, float]] | None = None) -> None:
    from indicial.model.derived import QUASI_STEADY_NOTE, summary_lines

    from ..results import filled_text, is_caution

    rejected = f", {len(res.rejected)} rejected" if res.rejected else ""
    partial = " (PARTIAL: truncated or damaged, identified up to the damage)" if res.partial else ""
    hand = " (windows by hand)" if any(m.by_hand for m in res.maneuvers) else ""
    print(f"{path}: {count(len(res.maneuvers), 'maneuver')} identified{rejected}{partial}{hand}")
    if res.maneuvers:
        print("  each parameter: value ± corrected std (Cramer-Rao, corrected for coloured residuals); "
              "fit a/q: 100 (1 - |residual| / |measured|) [%]; J a/q: CIFER's cost of alpha/de and q/de "
              "(<= 100 a good fit); white p a/q: the residuals' whiteness test; below each model its dimensional "
              "derivatives "
              "(x' = A x + B de, x = (alpha, q)), Cma, CLa and short period, ± from the corrected covariance "
              "(delta method)")
        if any("weighting_shift" in e.settings for m in res.maneuvers for e in m.estimates.values()):
            print(f"  {SHIFT_NOTE}")
        if any(e.at_limit for m in res.maneuvers for e in m.estimates.values()):
            print(f"  {AT_LIMIT}: {AT_LIMIT_NOTE}")
        if any(e.derived is not None and QUASI_STEADY_NOTE in e.derived.notes
               for m in res.maneuvers for e in m.estimates.values()):
            print(f"  {QUASI_STEADY_NOTE}")
    for m in res.maneuvers:
        print(f"  #{m.index} {m.input:<9} {m.t_start_s:7.1f}-{m.t_end_s:7.1f} s  "
              f"band {m.band_hz[0]:.2f}-{m.band_hz[1]:.2f} Hz  U {m.flight['airspeed_mps']:.1f} m/s"
              + _on_airspeed_time(m.flight))
        for model, e in m.estimates.items():
            vals = "  ".join(f"{k} {v:8.3f} ±{e.std_corrected[k]:.3f}"
                             + (f" (geometry {e.predicted[k]:.3f})" if k in e.predicted else "")
                             + (f" {AT_LIMIT}" if k in e.at_limit else "") for k, v in e.params.items())
            flags = [_shout(f) for f in m.flags.get(model, ()) if not is_caution(f)]
            flag = f"  [FLAGGED: {'; '.join(flags)}]" if flags else ""
            flag += "".join(f"  [{f}]" for f in m.flags.get(model, ()) if is_caution(f))
            print(f"     {model:<8} {vals}  fit a {e.fit_percent['alpha']:.0f}% q {e.fit_percent['q']:.0f}%"
                  f"{_quality(e)}{flag}")
            if e.derived is not None:
                for line in summary_lines(e.derived):
                    print(f"              {line}")
        if m.filled_fraction > 0:
            print(f"     {filled_text(m.filled_fraction)}")
        for w in m.warnings:
            print(f"     warning: {w}")
    if disagree:
        what = "; ".join(f"{model}: {', '.join(ps)}" for model, ps in disagree.items())
        wide = "; ".join(f"{model}: " + ", ".join(f"{p} x{S:.2g}" for p, S in per.items())
                         for model, per in (widened or {}).items())
        print(DISAGREE.format(what=what, alpha=alpha, widened=WIDENED.format(what=wide) if wide else ""))
    for r in res.rejected:
        print(f"  rejected {r.t_start_s:.1f}-{r.t_end_s:.1f} s ({r.input}): {r.reason}")


def _quality(e: Estimate) -> str:
    """CIFER's J and the whiteness p-value per output ("  J a 12 q 3  white p a 0.41 q 0.07"), where computed."""
    out = ""
    J = e.cifer_cost_outputs
    if J:
        out += "  J " + " ".join(f"{'a' if k == 'alpha' else k} {v:.0f}" for k, v in J.items())
    if e.whiteness:
        out += "  white p " + " ".join(f"{'a' if k == 'alpha' else k} {w['p']:.2g}" for k, w in e.whiteness.items())
    return out


def _shout(flag: str) -> str:
    """A flag in capitals up to its colon ("ON A BOUND: Cmq"), so that it stands out in the listing."""
    head, sep, rest = flag.partition(":")
    return head.upper() + sep + rest


COMMAND = Command(name="identify", help="estimate the parameters of every maneuver in the logs",
                  add_arguments=add_arguments, run=run)


def _on_airspeed_time(flight: Mapping[str, float]) -> str:
    """Where the record was fitted on the airspeed's own time (``pipeline.speed_time``), and the speed's drift."""
    drift = flight.get("airspeed_time_drift", float("nan"))
    return f" (on the airspeed's own time: speed within ±{100 * drift:.1f} %)" if math.isfinite(drift) else ""
