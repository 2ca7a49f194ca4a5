"""Helpers of the live and replay tests: free UDP ports, a live session on a thread, a live CLI in a process."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_logs"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LiveThread:
    """A ``LiveSession`` run on a thread, its events collected (what the CLI prints, as objects)."""

    def __init__(self, port: int, out: Path, **options: Any) -> None:
        from indicial.model import Aircraft
        from indicial.pipeline.live import LiveOptions, LiveSession

        self.events: list[tuple[str, Any]] = []
        opts = LiveOptions(aircraft=Aircraft.load("paper-table3"), out_dir=out, **options)
        self.session = LiveSession(f"udpin:127.0.0.1:{port}", opts, lambda k, p: self.events.append((k, p)))
        self.summary: Any = None
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        try:
            self.summary = self.session.run()
        except BaseException as exc:  # noqa: BLE001 - the test says it
            self.error = exc

    def __enter__(self) -> LiveThread:
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.session.link.stop.set()
        self.thread.join(timeout=30)

    def wait(self, timeout: float = 30.0) -> Any:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "live did not end"
        if self.error is not None:
            raise self.error
        return self.summary

    def of(self, kind: str) -> list[Any]:
        return [p for k, p in self.events if k == kind]


def replay_thread(log: Path, port: int, **options: Any) -> threading.Thread:
    """``replay`` of ``log`` to the port on a thread, started."""
    from indicial.pipeline.replay import ReplayOptions, replay

    t = threading.Thread(target=replay, args=(log, f"udpout:127.0.0.1:{port}", ReplayOptions(**options)), daemon=True)
    t.start()
    return t


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "indicial.pipeline.cli", *args]


def start_live_process(args: list[str], cwd: Path) -> tuple[subprocess.Popen[str], list[str]]:
    """``indicial live ...`` in a process; returns once it says it listens, with the stderr lines so far
    (a thread keeps collecting them)."""
    p = subprocess.Popen(cli("live", *args), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    ready = threading.Event()

    def read() -> None:
        assert p.stderr is not None
        for line in p.stderr:
            lines.append(line.rstrip("\n"))
            if "recording to" in line:
                ready.set()
        ready.set()

    threading.Thread(target=read, daemon=True).start()
    ready.wait(60)
    time.sleep(0.2)  # the link thread's first receive
    return p, lines


def ndjson(text: str) -> list[dict[str, Any]]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def worst_std(live: dict[str, Any], ref: Any) -> float:
    """The largest |live - identify| / identify's corrected std over every model and parameter of one maneuver
    (``live``: the maneuver's NDJSON document; ``ref``: identify's ManeuverResult)."""
    worst = 0.0
    for model, e in ref.estimates.items():
        got = live["models"][model]["params"]
        for k, v in e.params.items():
            s = e.std_corrected[k]
            if s > 0:
                worst = max(worst, abs(got[k]["value"] - v) / s)
    return worst
