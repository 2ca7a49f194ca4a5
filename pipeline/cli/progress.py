"""Progress on stderr for work that takes more than a moment: a batch's logs as they finish
(``Progress``, the library's ``batch.OnProgress`` callback), and a heartbeat for a single long step
(simulate, diagnose)."""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..store import TaskOutcome

#: Say nothing for work shorter than this [s]; then a line every ``EVERY_S`` [s].
AFTER_S = 2.0
EVERY_S = 5.0


@contextmanager
def heartbeat(command: str, what: str) -> Iterator[None]:
    """A line ``indicial COMMAND: WHAT ... N s`` on stderr after ``AFTER_S`` and every ``EVERY_S`` until done."""
    stop = threading.Event()
    t0 = time.monotonic()
    after, every = AFTER_S, EVERY_S  # read now: a test may change them

    def beat() -> None:
        if stop.wait(after):
            return
        while True:
            print(f"indicial {command}: {what} ... {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
            if stop.wait(every):
                return

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


class Progress:
    """A progress line on stderr: redrawn on a terminal, one line per log otherwise.

    Called as the library's ``batch.OnProgress`` (``progress(outcome, total)``), or told of each log
    with ``update`` by a command that runs the logs itself.
    """

    def __init__(self, total: int = 0, *, enabled: bool = True, quiet_s: float = 0.0) -> None:
        self.total, self.done, self.failed, self.t0 = total, 0, 0, time.monotonic()
        self.enabled = enabled
        self.quiet_s = quiet_s  # say nothing until the work has taken this long [s]
        self.tty = sys.stderr.isatty()

    def __call__(self, outcome: TaskOutcome, total: int) -> None:
        self.total = total
        self.update(outcome)

    def update(self, outcome: TaskOutcome) -> None:
        self.done += 1
        self.failed += not outcome.ok
        el = time.monotonic() - self.t0
        if not self.enabled or el < self.quiet_s or outcome.usage_error:  # the command says a usage error once
            return
        eta = el / self.done * (self.total - self.done)
        state = "done earlier" if outcome.skipped else ("ok" if outcome.ok else f"FAILED: {outcome.reason}")
        if self.tty:
            bar = "#" * int(30 * self.done / max(self.total, 1))
            logs = f"log{'s' * (self.total != 1)}"
            sys.stderr.write(f"\r[{bar:<30}] {self.done}/{self.total} {logs}, {self.failed} failed, "
                             f"{el:.0f}s elapsed, ~{eta:.0f}s left ")
            if self.done == self.total:
                sys.stderr.write("\n")
        else:
            sys.stderr.write(f"indicial: {self.done}/{self.total} {Path(outcome.path).name}: {state}\n")
        sys.stderr.flush()
