"""Strict JSON (RFC 8259) for every document the tool writes: ``--json`` on stdout, summary.json,
diagnose.json. NaN and infinity, which that standard has no word for, are written as ``null``;
numpy scalars and arrays, tuples and paths become their JSON counterparts (a numpy bool is a
JSON bool, not 1.0). Strict parsers (JavaScript's, Go's, jq's) read every file the tool writes.
"""

from __future__ import annotations

import json
import math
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
