"""Stdout for ``--json``: one JSON document and nothing else."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def jsonable(x: Any) -> Any:
    """JSON for the numpy scalars and arrays and the paths that results carry."""
    import numpy as np

    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def dumps(doc: Any) -> str:
    return json.dumps(doc, indent=2, default=jsonable)


def print_json(doc: Any) -> None:
    sys.stdout.write(dumps(doc) + "\n")
