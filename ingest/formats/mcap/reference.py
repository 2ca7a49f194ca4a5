"""MCAP through the plain ``iter_decoded_messages`` loop: the reference the fast path is
tested and benchmarked against."""

from __future__ import annotations

from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from ...flightlog import FlightLog
from .decode import Assembly, columns_from_rows, decoder_factories, flatten, params_of
from .topics import PARAMS_TOPIC, parse_mapping, selector


def read_reference(path: str | Path, *, mapping: Mapping[str, Mapping[str, Any]] | None = None,
                   topics: Collection[str] | Literal["all"] | None = None) -> FlightLog:
    """The plain ``iter_decoded_messages`` loop, building the FlightLog message by message.

    The baseline ``read`` is tested and benchmarked against; no damage handling: library
    exceptions propagate.
    """
    from mcap.reader import make_reader

    wanted = selector(parse_mapping(mapping), topics)
    rows: dict[str, list[dict[str, Any]]] = {}
    times: dict[str, list[int]] = {}
    out = Assembly(path=Path(path))
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=decoder_factories())
        summary = reader.get_summary()
        names = None if summary is None else sorted({c.topic for c in summary.channels.values() if wanted(c.topic)})
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=names):
            if channel.topic == PARAMS_TOPIC:
                out.params = out.params or params_of(decoded)
            elif wanted(channel.topic):
                flat: dict[str, Any] = {}
                flatten(decoded, "", flat)
                rows.setdefault(channel.topic, []).append(flat)
                times.setdefault(channel.topic, []).append(message.log_time)
    for topic in sorted(rows):
        out.add(topic, columns_from_rows(rows[topic]), np.asarray(times[topic]))
    return out.flightlog()
