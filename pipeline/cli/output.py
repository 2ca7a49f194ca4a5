"""Stdout for ``--json``: one JSON document and nothing else.

Every document is strict JSON (RFC 8259), written by the library's one encoder
(``pipeline.json_strict.dumps``: NaN and infinity as ``null``, numpy values as Python's).
"""

from __future__ import annotations

import sys
from typing import Any

from ..json_strict import dumps, jsonable, strict

__all__ = ["count", "dumps", "jsonable", "print_json", "strict"]


def print_json(doc: Any) -> None:
    sys.stdout.write(dumps(doc) + "\n")


def count(n: int, noun: str) -> str:
    """``n`` and the noun, singular for one: "1 maneuver", "0 maneuvers", "3 logs"."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"
