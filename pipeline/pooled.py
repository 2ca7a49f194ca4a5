"""Estimates of one value pooled by inverse variance: their weighted mean, its std and their scatter.

One place for the ensemble statistics (problem 1's Cochran Q, the widened error bars) and the live
run's stopping rule; numpy only, so that the live path starts without pandas or scipy.
"""

from __future__ import annotations

import numpy as np


def weighted(values: np.ndarray, stds: np.ndarray) -> tuple[float, float, float]:
    """The inverse-variance weighted mean of estimates of one value, its std 1 / sqrt(sum 1/sigma^2), and
    Cochran's Q = sum (value - mean)^2 / sigma^2 of their scatter about it (chi^2(n - 1) for honest ones)."""
    w = 1.0 / np.maximum(stds, 1e-12) ** 2
    mean = float(np.sum(w * values) / np.sum(w))
    return mean, float(1.0 / np.sqrt(np.sum(w))), float(np.sum(w * (values - mean) ** 2))
