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

ROOT = Path(__file__).resolve().parents[1]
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
    from indicial.pipeline.replay import ReplayOptions, replay_log

    to = f"udpout:127.0.0.1:{port}"
    t = threading.Thread(target=replay_log, args=(log, to, ReplayOptions(**options)), daemon=True)
    t.start()
    return t


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "indicial.pipeline.cli", *args]


class LiveProcess:
    """``indicial live ...`` in a process, its stdout and stderr read by threads (NDJSON can fill a pipe)."""

    def __init__(self, args: list[str], cwd: Path) -> None:
        self.p = subprocess.Popen(cli("live", *args), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  text=True)
        self.err: list[str] = []
        self.out: list[str] = []
        self._ready = threading.Event()
        self._readers = [threading.Thread(target=self._read, args=(self.p.stderr, self.err), daemon=True),
                         threading.Thread(target=self._read, args=(self.p.stdout, self.out), daemon=True)]
        for r in self._readers:
            r.start()
        self._ready.wait(60)
        time.sleep(0.2)  # the link thread's first receive

    def _read(self, stream: Any, lines: list[str]) -> None:
        for line in stream:
            lines.append(line.rstrip("\n"))
            if "recording to" in line:
                self._ready.set()
        self._ready.set()

    def finish(self, timeout: float = 60.0) -> tuple[int, str, str]:
        """(exit code, stdout, stderr) once it has ended."""
        code = self.p.wait(timeout)
        for r in self._readers:
            r.join(timeout)
        for stream in (self.p.stdout, self.p.stderr):
            if stream is not None:
                stream.close()
        return code, "\n".join(self.out), "\n".join(self.err)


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
