"""Running a reader in a test so that a regression fails instead of hanging or swapping the machine.

``with_timeout`` runs it in a thread and fails past a time limit; ``capped_memory`` lowers this
process's soft address-space limit (``RLIMIT_AS``) for a block and restores it after, so that an
allocation a hostile log provokes raises MemoryError instead of taking the machine's memory. The
tool's own isolation of an untrusted log is its worker processes (``pipeline.isolation``: a time
limit and an address-space limit per worker); this is the tests' guard for reading in-process.
"""

from __future__ import annotations

import contextlib
import os
import resource
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any


def address_space_now() -> int:
    """This process's mapped address space [bytes] (what a forked child starts with)."""
    return int(Path("/proc/self/statm").read_text().split()[0]) * os.sysconf("SC_PAGE_SIZE")


@contextlib.contextmanager
def capped_memory(spare_bytes: int) -> Iterator[None]:
    """This process may map at most ``spare_bytes`` more than it has now, inside the block (the soft
    limit only: it is raised back on the way out, which the hard limit allows)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = address_space_now() + spare_bytes
    if hard != resource.RLIM_INFINITY:
        cap = min(cap, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def with_timeout(fn: Callable[..., Any], *args: Any, timeout: float = 20.0) -> BaseException | None:
    """Run ``fn`` in a thread; fail if it is still running after ``timeout`` [s]; return what it raised."""
    raised: list[BaseException] = []

    def target() -> None:
        try:
            fn(*args)
        except BaseException as err:  # noqa: BLE001 - handed back to the test
            raised.append(err)

    worker = threading.Thread(target=target, daemon=True)
    worker.start()
    worker.join(timeout)
    assert not worker.is_alive(), f"{fn.__name__} still running after {timeout} s"
    return raised[0] if raised else None

