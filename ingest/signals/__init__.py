"""Signal analysis of canonical channels: resampling to a common grid, maneuver detection,
trim removal and windows, finite Fourier transforms and frequency responses.

Conventions, once for the whole sub-package: time is on the last axis of every signal
array and frequency on the last axis of every spectrum; frequencies are in Hz
(``freq_hz``); frequency-response arrays are ordered (output, input, frequency).
"""

from .classify import classify_input
from .detection_options import DetectionOptions
from .maneuvers import Maneuver, detect_maneuvers
from .resample import resample
from .spectra import (
    FrequencyResponse,
    ManeuverSpectra,
    auto_band,
    fourier_transform,
    frequency_response,
    maneuver_spectra,
)
from .windows import remove_trim, window_values

__all__ = [
    "DetectionOptions", "FrequencyResponse", "Maneuver", "ManeuverSpectra", "auto_band", "classify_input",
    "detect_maneuvers", "fourier_transform", "frequency_response", "maneuver_spectra", "remove_trim", "resample",
    "window_values",
]
