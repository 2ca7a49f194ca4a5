"""The writers of every format: a ``SimulatedFlight`` as the file the real autopilot (or ground
station, or ROS 2 recorder) would have produced, reproducible byte for byte.

One module per format, each with ``write(flight, path, **options)``; imported lazily, so that
``import indicial.synth`` loads no pymavlink or mcap.
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path
from typing import Final

from indicial.ingest.registry import SUFFIXES

from ..truth import SimulatedFlight

#: the formats with a writer (``writers/<name>.py``)
WRITERS: Final = ("dataflash", "tlog", "ulog", "mcap")


def writer_options(fmt: str) -> dict[str, object]:
    """The keyword options of ``fmt``'s writer (``write(flight, path, *, OPTION=DEFAULT)``), in its order."""
    if fmt not in WRITERS:
        raise ValueError(f"format={fmt!r}; formats are {', '.join(WRITERS)}")
    write = importlib.import_module(f".{fmt}", __package__).write
    return {name: p.default for name, p in inspect.signature(write).parameters.items() if p.kind is p.KEYWORD_ONLY}


def write_log(flight: SimulatedFlight, path: str | Path, fmt: str | None = None, **options: object) -> Path:
    """Write a simulated flight in ``fmt`` (default: from the suffix of ``path``), with writer options."""
    p = Path(path)
    fmt = fmt or SUFFIXES.get(p.suffix.lower())
    if fmt is None:
        raise ValueError(f"cannot tell the format of {p}; give fmt (one of {', '.join(WRITERS)}) "
                         f"or a suffix of {', '.join(SUFFIXES)}")
    if fmt not in WRITERS:
        raise ValueError(f"format={fmt!r}; formats are {', '.join(WRITERS)}")
    importlib.import_module(f".{fmt}", __package__).write(flight, p, **options)
    return p
