"""Runs of True in a boolean mask: the one primitive behind activity, pulses and usable bands."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def true_runs(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """(first, last) indices, inclusive, of each run of True in a one-dimensional mask."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist(), strict=True))
