"""Stdout for ``--json``: one JSON document and nothing else.

Every document is strict JSON (RFC 8259): NaN and infinity, which that standard has no
word for, are written as ``null``; numpy scalars and arrays, tuples and paths become their
JSON counterparts. ``dumps`` is the one encoder every command's ``--json`` goes through.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def jsonable(x: Any) -> Any:
    """JSON for the numpy scalars and arrays and the paths that results carry."""
    import numpy as np

    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def strict(x: Any) -> Any:
    """``x`` with every non-finite float (NaN, +-inf, numpy's too) replaced by None, numpy values as Python's."""
    if isinstance(x, bool) or x is None or isinstance(x, (str, int)):
        return x
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Mapping):
        return {k if isinstance(k, str) else str(strict(k)): strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, set, frozenset)):
        return [strict(v) for v in x]
    return strict(jsonable(x))


def dumps(doc: Any) -> str:
    """Strict JSON: ``allow_nan=False`` guards that nothing non-finite slipped past ``strict``."""
    return json.dumps(strict(doc), indent=2, allow_nan=False)


def print_json(doc: Any) -> None:
    sys.stdout.write(dumps(doc) + "\n")


def count(n: int, noun: str) -> str:
    """``n`` and the noun, singular for one: "1 maneuver", "0 maneuvers", "3 logs"."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"
