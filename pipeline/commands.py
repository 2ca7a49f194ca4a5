"""Subcommands beyond `reproduce`, each registered with the parser by a small function."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from indicial.model import Aircraft

EXIT_OK, EXIT_USAGE, EXIT_PARTIAL = 0, 2, 3


def _dump(doc: Any) -> None:
    from .cli import _jsonable

    sys.stdout.write(json.dumps(doc, indent=2, default=_jsonable) + "\n")


def _aircraft(name: str | None) -> Aircraft:
    return Aircraft.load(name or "paper-table3")


def _topic_map(args: argparse.Namespace) -> tuple:
    from .cli import UsageError
    from .identify import load_topic_map

    if not getattr(args, "topic_map", None):
        return ()
    try:
        return load_topic_map(args.topic_map)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def _add_topic_map(p: Any) -> None:
    p.add_argument("--topic-map", metavar="FILE.toml",
                   help="where an MCAP recording keeps channels the presets do not know ([q] topic/field/scale ...)")


# -- simulate -----------------------------------------------------------------------
def cmd_simulate(args: argparse.Namespace) -> int:
    from .cli import UsageError
    from .synth import parse_effects, simulate_one

    try:
        effects = parse_effects(args.effect or [])
        fmt = {"bin": "dataflash", "ulg": "ulog"}.get(args.format, args.format)
        entry = simulate_one(_aircraft(args.aircraft), args.maneuver, fmt, Path(args.out),
                             seed=args.seed, effects=effects, repeats=args.repeats, sigma_w=args.turbulence)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {Path(args.out).parent / entry['file']}: {len(entry['maneuvers'])} {args.maneuver} maneuvers, "
          f"{entry['bytes'] / 1e6:.2f} MB, truth {', '.join(f'{k}={v:g}' for k, v in entry['truth'].items() if v)}",
          file=sys.stderr)
    return EXIT_OK


def reg_simulate(sub: Any) -> None:
    p = sub.add_parser("simulate", help="write a synthetic flight as a real log file")
    p.add_argument("--aircraft", default="paper-table3", help="preset name or TOML file (default paper-table3)")
    p.add_argument("--maneuver", required=True, choices=["doublet", "3211", "chirp", "multisine"])
    p.add_argument("--format", required=True, choices=["tlog", "bin", "ulg", "mcap"])
    p.add_argument("--out", required=True, help="log file to write")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=4, help="maneuvers in the log (default 4)")
    p.add_argument("--turbulence", type=float, default=0.5, metavar="SIGMA_W",
                   help="RMS vertical gust velocity [m/s] (default 0.5, light turbulence; 0 for still air)")
    p.add_argument("--effect", action="append", metavar="NAME=VALUE",
                   help="add an effect to the truth (repeatable), e.g. unsteady=1, input_delay=0.04")
    p.set_defaults(func=cmd_simulate)


# -- campaign / samples ---------------------------------------------------------------
def cmd_campaign(args: argparse.Namespace) -> int:
    from .synth import run_campaign

    out = Path(args.out)
    manifest = run_campaign(Path(args.campaign), out, command=f"indicial campaign {args.campaign} --out {args.out}")
    print(f"wrote the campaign's logs and {manifest}", file=sys.stderr)
    return EXIT_OK


def reg_campaign(sub: Any) -> None:
    p = sub.add_parser("campaign", help="write the logs of a campaign TOML (many maneuvers over several logs)")
    p.add_argument("campaign", help="campaign TOML file")
    p.add_argument("--out", required=True, help="folder for the logs and manifest.json")
    p.set_defaults(func=cmd_campaign)


# -- inspect --------------------------------------------------------------------------
def inspect_doc(path: Path, aircraft: Aircraft, topic_map: tuple = ()) -> dict[str, Any]:
    """The `inspect --json` document."""
    from indicial.ingest import ElevatorSetup
    from indicial.ingest.registry import canonical_channels, open_log, sysid_windows
    from indicial.ingest.signals.maneuvers import detect_maneuvers
    from indicial.ingest.signals.resample import resample

    tm = {name: dict(items) for name, items in topic_map}
    log = open_log(path, topic_map=tm)
    chans = canonical_channels(log, ElevatorSetup(throw_rad=aircraft.elevator_throw_rad, sign=aircraft.elevator_sign),
                               topic_map=tm)
    t0 = min(float(c.time_s[0]) for c in chans.values() if c.time_s.size)
    wanted = {k: chans[k] for k in ("alpha", "q", "de", "airspeed", "rho", "altitude", "phi") if k in chans}
    grid = resample(wanted, 50.0)
    found = detect_maneuvers(grid.time_s, grid["de"], grid["q"], airspeed=grid.values.get("airspeed"),
                             phi=grid.values.get("phi"), sysid_windows=tuple(sysid_windows(log)))
    man = []
    for m in found:
        sel = (grid.time_s >= m.t_start_s) & (grid.time_s <= m.t_end_s)
        mean = lambda k: float(grid[k][sel].mean()) if k in grid.values and sel.any() else None  # noqa: E731
        man.append({"t_start_s": m.t_start_s - t0, "t_end_s": m.t_end_s - t0, "input": m.input,
                    "amplitude_rad": m.amplitude_rad, "accepted": m.accepted, "reason": m.reason,
                    "flight": {"airspeed_mps": mean("airspeed"), "rho_kgm3": mean("rho"), "altitude_m": mean("altitude")}})
    warnings = [f"{i.kind}: {i.message}" for i in log.issues]
    warnings += [f"{k} is {c.source}" for k, c in chans.items() if c.estimated]
    warnings += [f"gap in {g.channel} from {g.t0 - t0:.2f} s to {g.t1 - t0:.2f} s" for g in getattr(grid, "gaps", ())]
    return {"file": str(path), "format": log.format, "partial": log.partial,
            "channels": {k: {"rate_hz": round(c.rate_hz, 2), "unit": c.unit, "source": c.source, "estimated": c.estimated}
                         for k, c in chans.items()},
            "maneuvers": man, "warnings": warnings}


def cmd_inspect(args: argparse.Namespace) -> int:
    doc = inspect_doc(Path(args.log), _aircraft(args.aircraft), _topic_map(args))
    if args.json:
        _dump(doc)
        return EXIT_OK
    print(f"{doc['file']}: {doc['format']}{' (PARTIAL)' if doc['partial'] else ''}")
    print("channels:")
    for k, c in doc["channels"].items():
        print(f"  {k:<9} {c['rate_hz']:7.1f} Hz  [{c['unit']}]  {c['source']}")
    print(f"maneuvers ({sum(m['accepted'] for m in doc['maneuvers'])} accepted of {len(doc['maneuvers'])}):")
    for i, m in enumerate(doc["maneuvers"]):
        fl = m["flight"]
        cond = f"U {fl['airspeed_mps']:.1f} m/s, rho {fl['rho_kgm3']:.3f}" if fl["airspeed_mps"] else ""
        status = "" if m["accepted"] else f"  REJECTED: {m['reason']}"
        print(f"  {i:2d} {m['t_start_s']:8.2f}-{m['t_end_s']:8.2f} s  {m['input']:<9} "
              f"{m['amplitude_rad'] * 57.29578:5.2f} deg  {cond}{status}")
    for w in doc["warnings"]:
        print(f"warning: {w}")
    return EXIT_OK


def reg_inspect(sub: Any) -> None:
    p = sub.add_parser("inspect", help="the channels and maneuvers of a log")
    p.add_argument("log")
    p.add_argument("--aircraft", default=None, help="for the elevator throw and sign (default paper-table3)")
    p.add_argument("--json", action="store_true")
    _add_topic_map(p)
    p.set_defaults(func=cmd_inspect)


# -- identify -------------------------------------------------------------------------
def cmd_identify(args: argparse.Namespace) -> int:
    import pandas as pd
    from indicial.ingest.errors import IngestError

    from .batch import atomic_write_bytes, find_logs
    from .identify import IdentifySettings, identify_log, result_rows

    aircraft = _aircraft(args.aircraft)
    models = ("steady", "unsteady") if args.model == "both" else (args.model,)
    settings = IdentifySettings(models=models, topic_map=_topic_map(args))
    digest = settings.digest(aircraft)
    maneuvers, rows, failed = [], [], []
    paths = [str(p) for p in find_logs(args.log)]
    for path in paths:
        try:
            res = identify_log(path, aircraft, settings)
        except IngestError as exc:
            failed.append({"log": path, "reason": exc.reason})
            print(f"indicial identify: {exc}", file=sys.stderr)
            continue
        for w in res.warnings:
            print(f"indicial identify: {path}: warning: {w}", file=sys.stderr)
        maneuvers += [m.to_dict(path) for m in res.maneuvers]
        rows += result_rows(res, digest)
        if not args.json:
            _print_identify(path, res)
    if args.out and rows:
        import io

        buf = io.BytesIO()
        pd.DataFrame(rows).to_parquet(buf, index=False)
        atomic_write_bytes(Path(args.out), buf.getvalue())
    if args.json:
        _dump({"maneuvers": maneuvers, "failed": failed, "settings_sha": digest})
    if failed and len(failed) == len(paths):
        return EXIT_USAGE
    return EXIT_PARTIAL if failed else EXIT_OK


def _print_identify(path: str, res: Any) -> None:
    print(f"{path}: {len(res.maneuvers)} maneuvers identified" + (f", {len(res.rejected)} rejected" if res.rejected else ""))
    for m in res.maneuvers:
        print(f"  #{m.index} {m.input:<9} {m.t_start_s:7.1f}-{m.t_end_s:7.1f} s  band {m.band_hz[0]:.2f}-{m.band_hz[1]:.2f} Hz"
              f"  U {m.flight['airspeed_mps']:.1f} m/s")
        for model, e in m.estimates.items():
            vals = "  ".join(f"{k} {v:8.3f} ±{e.std_corrected[k]:.3f}" for k, v in e.params.items())
            flag = "" if e.converged else f"  [{e.message}]"
            print(f"     {model:<8} {vals}  fit a {e.fit_percent['alpha']:.0f}% q {e.fit_percent['q']:.0f}%{flag}")
    for r in res.rejected:
        print(f"  rejected {r['t_start_s']:.1f}-{r['t_end_s']:.1f} s ({r['input']}): {r['reason']}")


def reg_identify(sub: Any) -> None:
    p = sub.add_parser("identify", help="estimate the parameters of every maneuver in the logs")
    p.add_argument("log", nargs="+", help="log files or folders")
    p.add_argument("--aircraft", default=None, help="preset name or TOML file (default paper-table3)")
    p.add_argument("--model", choices=["steady", "unsteady", "both"], default="both")
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", help="Parquet file for the results table")
    _add_topic_map(p)
    p.set_defaults(func=cmd_identify)


# -- ensemble -------------------------------------------------------------------------
def cmd_ensemble(args: argparse.Namespace) -> int:
    from .ensemble import run_ensemble

    out = Path(args.out)
    from .identify import IdentifySettings

    summary = run_ensemble(args.path, _aircraft(args.aircraft), out, jobs=args.jobs, scheduler=args.scheduler,
                           settings=IdentifySettings(topic_map=_topic_map(args)))
    print(f"{summary['n_logs']} logs, {summary['n_maneuvers']} maneuvers; report: {out / 'report.html'}", file=sys.stderr)
    for line in summary["verdicts"].get("reading", []):
        print(line)
    for f in summary["failed"]:
        print(f"failed: {f['log']}: {f['reason']}", file=sys.stderr)
    return EXIT_PARTIAL if summary["failed"] else EXIT_OK


def reg_ensemble(sub: Any) -> None:
    p = sub.add_parser("ensemble", help="identify a campaign of logs and test the ensemble's consistency")
    p.add_argument("path", nargs="+", help="log files or folders")
    p.add_argument("--aircraft", default=None, help="preset name or TOML file (default paper-table3)")
    p.add_argument("--out", required=True, help="folder for results.parquet, summary.json, report.html")
    p.add_argument("--jobs", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--scheduler", help="address of a running Dask scheduler, e.g. tcp://127.0.0.1:8786")
    _add_topic_map(p)
    p.set_defaults(func=cmd_ensemble)


# -- diagnose -------------------------------------------------------------------------
def cmd_diagnose(args: argparse.Namespace) -> int:
    from .cli import UsageError
    from .diagnose import run_diagnose

    try:
        dg, doc = run_diagnose(args.log, _aircraft(args.aircraft), base=args.base,
                               out_dir=Path(args.out) if args.out else None, topic_map=_topic_map(args))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        _dump(doc)
        return EXIT_OK
    print(dg.conclusion())
    for w in doc["where"]:
        print(f"  misses: {w['output']} {w['band_rad_s'][0]:.2f}-{w['band_rad_s'][1]:.2f} rad/s ({w['kind']}, "
              f"{w['misfit']:.2f} x noise)")
    for s in doc["steps"]:
        vals = ", ".join(f"{k} = {v['value']:.4g} ± {v['std']:.2g}" for k, v in s["params"].items())
        print(f"  added {s['effect']}: {vals}; misfit {s['misfit_before']:.2f} -> {s['misfit_after']:.2f} "
              f"(p = {s['p_value']:.2g})")
    if args.out:
        print(f"report: {Path(args.out) / 'diagnose.html'}", file=sys.stderr)
    return EXIT_OK


def reg_diagnose(sub: Any) -> None:
    p = sub.add_parser("diagnose", help="find where model and data disagree and name the missing effect")
    p.add_argument("log", nargs="+", help="log files or folders")
    p.add_argument("--aircraft", default=None, help="preset name or TOML file (default paper-table3)")
    p.add_argument("--base", choices=["steady", "unsteady"], default="steady")
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", help="folder for diagnose.html, diagnose.json and the figures")
    _add_topic_map(p)
    p.set_defaults(func=cmd_diagnose)


REGISTRARS: list[Callable[[Any], None]] = [reg_simulate, reg_campaign, reg_inspect, reg_identify, reg_ensemble,
                                           reg_diagnose]
