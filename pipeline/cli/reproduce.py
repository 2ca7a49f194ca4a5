"""`indicial reproduce`: the paper's Fig. 2, Table 2 and Table 4."""

from __future__ import annotations

import argparse
from pathlib import Path

from .command import Command
from .errors import EXIT_OK
from .output import dumps, print_json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("what", choices=["fig2", "table2", "table4"],
                   help="the paper's figure 2 or its table 2 or 4, recomputed")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.add_argument("--out", help="directory for figures and files (default ./out for fig2)")


def run(args: argparse.Namespace) -> int:
    from .. import reproduce

    out = Path(args.out) if args.out else Path("out")
    if args.what == "fig2":
        png, csv_path = reproduce.fig2(out)
        if args.json:
            print_json({"figure": str(png), "csv": str(csv_path)})
        else:
            print(f"Fig. 2 written: {png} (numbers in {csv_path})")
        return EXIT_OK
    doc = reproduce.table(args.what.removeprefix("table"))
    if args.out:
        out.mkdir(parents=True, exist_ok=True)
        (out / f"{args.what}.json").write_text(dumps(doc))
    if args.json:
        print_json(doc)
    else:
        print(reproduce.format_table(doc))
    return EXIT_OK


COMMAND = Command(name="reproduce", help="the paper's Fig. 2, Table 2 and Table 4", add_arguments=add_arguments,
                  run=run)
