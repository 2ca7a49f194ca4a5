"""`indicial live`: identify during the flight from a MAVLink stream, and say when the data are enough."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .command import Command
from .errors import EXIT_INTERRUPTED, EXIT_OK, UsageError
from .options import DEFAULT_AIRCRAFT, add_aircraft, add_settings, aircraft, settings

# Imported at start-up to build the parser (`--version` too): the library is imported by run().
if TYPE_CHECKING:
    from ..live import Identified, LiveSummary


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("connection", metavar="CONNECTION",
                   help="pymavlink connection string: udpin:0.0.0.0:14550, udp:..., tcp:HOST:PORT, a serial device")
    add_aircraft(p)
    p.add_argument("--out", default="live", metavar="DIR",
                   help="folder of the recorded tlog, live-YYYYmmdd-HHMMSS.tlog (default ./live)")
    p.add_argument("--json", action="store_true",
                   help="NDJSON on stdout: one document per maneuver, rejected maneuver and decision")
    p.add_argument("--target", nargs="+", action="extend", default=None, metavar="PARAM:PCT",
                   help="error bar wanted per parameter, in percent of its value (default Cmq:5 Cmde:5)")
    p.add_argument("--discriminate", metavar="EFFECT",
                   help="also wait until this effect's predicted size is detectable (e.g. unsteady)")
    p.add_argument("--idle-exit", type=float, default=None, metavar="S",
                   help="end when no packet has come for S seconds (after the first: before it, live waits)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="end after S seconds")
    add_settings(p)


def parse_targets(items: list[str] | None) -> dict[str, float]:
    from indicial.model.response import PARAMETERS

    out: dict[str, float] = {}
    for item in items or ():
        name, sep, text = item.partition(":")
        try:
            pct = float(text.rstrip("%"))
        except ValueError:
            pct = float("nan")
        if not sep or name not in PARAMETERS or not pct > 0:
            raise UsageError(f"--target {item}: expected PARAM:PCT with PARAM one of {', '.join(PARAMETERS)} "
                             "and PCT above 0 (e.g. Cmq:5)")
        out[name] = pct
    return out


def _design(ac: Any, effect: str | None, opts: Any, given: str) -> Any:
    """The chirp ``design`` proposes for "not yet" (None when it cannot), worked out before the link opens: a
    few seconds of numpy that, run beside the link, would slow the first maneuver's fit as much."""
    from indicial.model.effects import EFFECTS

    from ..design import design_flight

    if effect is not None and effect not in EFFECTS:
        raise UsageError(f"--discriminate {effect!r}: unknown effect; effects are {', '.join(EFFECTS)}")
    try:
        return design_flight(ac, effect or "unsteady", settings=opts, aircraft_arg=given, kinds=("chirp",))
    except ValueError as exc:
        print(f"indicial live: warning: no flight to propose ({exc})", file=sys.stderr)
        return None


def maneuver_line(item: Identified, model: str) -> str:
    m = item.result
    e = m.estimates.get(model) or next(iter(m.estimates.values()))
    vals = "  ".join(f"{k} {v:.3f} ±{e.std_corrected[k]:.3f}" for k, v in e.params.items() if k in
                     ("CLa_t", "Cmq", "Cmde", "CLde"))
    flags = list(m.flags.get(model, ()))
    band = f"band {m.band_hz[0]:.2f}-{m.band_hz[1]:.2f} Hz"
    fit = f"fit a {e.fit_percent['alpha']:.0f}% q {e.fit_percent['q']:.0f}%"
    return (f"#{m.index} {m.input:<9} {m.t_start_s:6.1f}-{m.t_end_s:6.1f} s  {band}  {model}: {vals}  {fit}"
            f"{''.join(f'  [{f}]' for f in flags)}  (identified {item.settled_after_s:.2f} s after it settled)")


def ndjson_line(doc: Any) -> str:
    """One document on one line (NDJSON), strict JSON as every other document (``json_strict.strict``)."""
    import json

    from .output import strict

    return json.dumps(strict(doc), allow_nan=False, separators=(",", ":"))


def make_emit(as_json: bool) -> Any:
    dumps = ndjson_line

    def emit(kind: str, payload: Any) -> None:
        err = sys.stderr
        if kind == "start":
            emit.recording = payload["recording"]  # type: ignore[attr-defined]
            print(f"indicial live: recording to {payload['recording']}; ring of {payload['ring_s']:.0f} s",
                  file=err, flush=True)
        elif kind == "streams":
            got = ", ".join(f"{k} {v:g} Hz" for k, v in payload["measured_hz"].items())
            acks = ", ".join(f"{k} {'accepted' if r == 0 else f'refused ({r})'}" for k, r in payload["acks"].items())
            asked = ", ".join(f"{k} {v:g}" for k, v in payload["asked_hz"].items())
            print(f"indicial live: streams asked [Hz]: {asked}; SET_MESSAGE_INTERVAL: {acks or 'no answer'}"
                  f"{'; fell back to REQUEST_DATA_STREAM' if payload['fallback'] else ''}", file=err)
            pace = payload.get("pace")
            replayed = (f"; the vehicle's clock runs {pace:.3g}x the wall clock (a replay: the recording's receive "
                        "times are compressed as much)") if pace and abs(pace - 1) > 0.2 else ""
            print(f"indicial live: streams received: {got or 'none'}; {len(payload['params'])} parameters read"
                  f"{replayed}", file=err, flush=True)
        elif kind == "warning":
            print(f"indicial live: warning: {payload}", file=err, flush=True)
        elif kind == "rejected":
            if as_json:
                print(dumps({"type": "rejected", **payload.to_dict()}), flush=True)
            else:
                print(f"#{payload.index} {payload.input:<9} {payload.t_start_s:6.1f}-{payload.t_end_s:6.1f} s  "
                      f"rejected: {payload.reason}", flush=True)
        elif kind == "maneuver":
            if as_json:
                doc = {"type": "maneuver", **payload.result.to_dict(log=emit.recording),  # type: ignore[attr-defined]
                       "settled_after_s": payload.settled_after_s}
                print(dumps(doc), flush=True)
            else:
                print(maneuver_line(payload, emit.model), flush=True)  # type: ignore[attr-defined]
        elif kind == "decision":
            if as_json:
                print(dumps(payload.to_dict()), flush=True)
            else:
                print(f"   {'final ' if payload.final else ''}{payload.ensemble_text()}")
                print(f"   {'final: ' if payload.final else ''}{payload.text}", flush=True)

    emit.model = "unsteady"  # type: ignore[attr-defined]
    emit.recording = ""  # type: ignore[attr-defined]
    return emit


def run(args: argparse.Namespace) -> int:
    from ..live import LiveOptions, LiveSession
    from ..live_decision import decision_model
    from ..replay import check_connection

    targets = parse_targets(args.target)
    try:
        check_connection(args.connection)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    for name in ("idle_exit", "duration"):
        v = getattr(args, name)
        if v is not None and not v > 0:
            raise UsageError(f"--{name.replace('_', '-')} {v:g}: allowed above 0 [s]")
    ac = aircraft(args)
    opts = settings(args)
    design = _design(ac, args.discriminate, opts, args.aircraft or DEFAULT_AIRCRAFT)
    emit = make_emit(args.json)
    emit.model = decision_model(opts)
    options = LiveOptions(aircraft=ac, settings=opts, out_dir=Path(args.out), targets=targets,
                          discriminate=args.discriminate, idle_exit_s=args.idle_exit, duration_s=args.duration,
                          design=design)
    try:
        session = LiveSession(args.connection, options, emit)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    except FileExistsError as exc:
        raise UsageError(f"--out {args.out}: {exc}") from None
    print(f"indicial live: listening on {args.connection}", file=sys.stderr, flush=True)
    _terminate_as_interrupt()
    try:
        summary = session.run()
        code = EXIT_OK
    except KeyboardInterrupt:
        summary = session.finish_interrupted()
        code = EXIT_INTERRUPTED
    _finish(summary, emit)
    return code


def _terminate_as_interrupt() -> None:
    """SIGTERM (a closed terminal, a service stopped) ends live as Ctrl-C does: the tlog closed, the summary said."""
    import signal

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread (a caller's own thread): the default stays
        pass


def _finish(summary: LiveSummary, emit: Any) -> None:
    if summary.decision is not None:
        emit("decision", summary.decision.as_final())
    r = summary.ring
    lost = (f"; the link lost {summary.lost} of {summary.counted + summary.lost} packets "
            f"({100 * summary.lost / max(summary.counted + summary.lost, 1):.1f} %)" if summary.lost else "")
    print(f"indicial live: ended: {summary.ended}; {len(summary.maneuvers)} maneuvers identified, "
          f"{len(summary.rejected)} rejected; recorded {summary.packets} packets to {summary.recording} "
          f"(`indicial identify {summary.recording}`); ring at most {r.max_packets_seen} packets{lost}",
          file=sys.stderr)


COMMAND = Command(name="live", help="identify during the flight from a MAVLink stream, and say when it is enough",
                  add_arguments=add_arguments, run=run)
