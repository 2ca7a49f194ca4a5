"""Exit codes and the one exception the commands raise for bad usage."""

from __future__ import annotations

from typing import Final

EXIT_OK: Final = 0
EXIT_INTERNAL: Final = 1
EXIT_USAGE: Final = 2
EXIT_PARTIAL: Final = 3
EXIT_INTERRUPTED: Final = 130


class UsageError(Exception):
    """Bad usage or unreadable input: printed as one line, exit code 2."""
