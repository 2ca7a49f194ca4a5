"""`python -m bench [NAME ...]`: run the benchmarks and print their tables."""

from __future__ import annotations

import importlib
import sys

SUITES = ("estimator", "ingest", "identify", "batch", "campaign", "fuzz", "command_fuzz", "kill", "fleet", "startup")


def main(argv: list[str]) -> int:
    names = argv or list(SUITES)
    for name in names:
        if name not in SUITES:
            print(f"bench: unknown suite {name!r}; suites are {', '.join(SUITES)}", file=sys.stderr)
            return 2
        importlib.import_module(f"bench.{name}").main()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
