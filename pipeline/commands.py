"""Subcommands beyond `reproduce`, each registered with the parser by a small function."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

REGISTRARS: list[Callable[[Any], None]] = []
