"""`python -m bench [NAME ...]`: run the benchmarks and print their tables."""

from __future__ import annotations

import importlib
import sys

SUITES = ("estimator", "ingest", "identify", "batch", "campaign", "fuzz", "command_fuzz", "kill", "fleet",
          "fleet_coverage", "speed_lift", "startup")
#: The suites whose main reads its own arguments: run from here with none (their defaults, the whole fleet),
#: not with the suite names on the command line.
TAKES_ARGV = ("fleet", "fleet_coverage", "speed_lift")


def main(argv: list[str]) -> int:
    names = argv or list(SUITES)
    for name in names:
        if name not in SUITES:
            print(f"bench: unknown suite {name!r}; suites are {', '.join(SUITES)}", file=sys.stderr)
            return 2
        suite = importlib.import_module(f"bench.{name}")
        if name in TAKES_ARGV:
            suite.main([])
        else:
            suite.main()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
