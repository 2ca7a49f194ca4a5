"""What the byte-level readers share: reading the file, following a chain of records, and
the one-line damage summary they warn with."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ..errors import IngestError
from ..flightlog import LogIssue


def read_bytes(path: str) -> bytes:
    """The whole file; IngestError naming it when it cannot be read."""
    try:
        return Path(path).read_bytes()
    except OSError as err:
        raise IngestError(path, f"cannot read: {err.strerror or err}") from None


def follow_chain(starts: npt.NDArray[np.int64], ends: npt.NDArray[np.int64], size: int) -> npt.NDArray[np.int64] | None:
    """Indices of the records reached from byte 0 by following record lengths, all at once.

    ``starts`` (sorted) are the offsets where a record header could begin and ``ends`` where
    each such record would end. Successors are found by pointer doubling (a jump table per
    power of two), so the chain costs O(n log n) numpy work instead of a Python loop per
    record. Returns None unless the chain starts at 0 and ends exactly at ``size`` (a
    clean file); then it is exactly the chain a sequential walk would follow.
    """
    n = starts.size
    if n == 0 or starts[0] != 0:
        return None
    at = np.searchsorted(starts, ends)
    hit = (at < n) & (starts[np.minimum(at, n - 1)] == ends) & (ends > starts)
    jump = np.append(np.where(hit, at, n), n)  # n is the sink: the chain stops there
    reached = np.zeros(1, dtype=np.int64)
    while reached[-1] != n:  # reached holds the first 2**k steps, in order
        reached = np.concatenate([reached, jump[reached]])
        jump = jump[jump]
    chain = reached[:int(np.argmax(reached == n))]
    return chain if ends[chain[-1]] == size else None


def issues_summary(path: str, issues: Sequence[LogIssue]) -> str:
    """One line naming the file and its first few problems, for ``warnings.warn``."""
    shown = "; ".join(i.message + (f" at byte {i.offset}" if i.offset is not None else "") for i in issues[:3])
    return f"{path}: {shown}" + (f" (+{len(issues) - 3} more)" if len(issues) > 3 else "")
