"""model: the physics and the statistics. numpy and scipy only; knows nothing about file formats.

The public names load on first use (``from indicial.model import Aircraft`` imports
``model.aircraft`` alone, not the estimators, the diagnosis or scipy.stats): a command imports
only what it uses (issue 27).
"""

from __future__ import annotations

import importlib
import types
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .aircraft import PRESETS, Aircraft, AircraftConfigError, FlightCondition, Surface
    from .derived import Derived, derive
    from .diagnose import Diagnosis, Discrepancy, Step, diagnose
    from .effects import CANDIDATES, EFFECTS, Effect, truth_overrides
    from .estimate import PAPER_FOUR, NotConverged, OutputErrorEstimator, cifer_cost
    from .estimate_result import Estimate
    from .flight import FlightPlan, SensorNoise, SimulatedSeries, simulate_flight
    from .indicial import FGHFit, LSolution, VortexGeometry, eq9, fit_fgh, indicial_lift, solve_l
    from .inputs import INPUT_KINDS, InputDesign, render
    from .measurements import FrequencyResponseLike, ManeuverData, response_pair
    from .noise import noise_spectrum
    from .response import MODEL_SWITCHES, OUTPUTS, PARAMETERS, evaluate, full_parameters, static_gain
    from .response_basis import Response, ResponseBasis, StackedBasis, downwash_ei_term
    from .timesim import TimeResponse, convolution_response, steady_state_space, time_response

#: The module (of this package) that defines each public name.
_MODULES = {
    "aircraft": ("PRESETS", "Aircraft", "AircraftConfigError", "FlightCondition", "Surface"),
    "derived": ("Derived", "derive"),
    "diagnose": ("Diagnosis", "Discrepancy", "Step", "diagnose"),
    "effects": ("CANDIDATES", "EFFECTS", "Effect", "truth_overrides"),
    "estimate": ("PAPER_FOUR", "NotConverged", "OutputErrorEstimator", "cifer_cost"),
    "estimate_result": ("Estimate",),
    "flight": ("FlightPlan", "SensorNoise", "SimulatedSeries", "simulate_flight"),
    "indicial": ("FGHFit", "LSolution", "VortexGeometry", "eq9", "fit_fgh", "indicial_lift", "solve_l"),
    "inputs": ("INPUT_KINDS", "InputDesign", "render"),
    "measurements": ("FrequencyResponseLike", "ManeuverData", "response_pair"),
    "noise": ("noise_spectrum",),
    "response": ("MODEL_SWITCHES", "OUTPUTS", "PARAMETERS", "evaluate", "full_parameters", "static_gain"),
    "response_basis": ("Response", "ResponseBasis", "StackedBasis", "downwash_ei_term"),
    "timesim": ("TimeResponse", "convolution_response", "steady_state_space", "time_response"),
}
_WHERE = {name: module for module, names in _MODULES.items() for name in names}


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # the next access is a plain lookup
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


class _Package(types.ModuleType):
    """This package, where importing submodule ``diagnose`` binds the function ``diagnose`` (as the
    eager ``from .diagnose import diagnose`` did), not the module that the import system sets."""

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(value, types.ModuleType) and _WHERE.get(name) == name:
            value = getattr(value, name)
        super().__setattr__(name, value)


importlib.import_module(__name__).__class__ = _Package  # this module, being initialised


__all__ = [
    "Aircraft", "AircraftConfigError", "CANDIDATES", "EFFECTS", "Effect", "Estimate", "FGHFit",
    "FlightCondition", "FlightPlan", "FrequencyResponseLike", "INPUT_KINDS", "InputDesign", "LSolution",
    "MODEL_SWITCHES", "ManeuverData", "NotConverged", "OUTPUTS", "OutputErrorEstimator", "PAPER_FOUR",
    "PARAMETERS", "PRESETS", "Response", "ResponseBasis", "SensorNoise", "SimulatedSeries", "Surface",
    "TimeResponse", "VortexGeometry", "cifer_cost", "convolution_response", "downwash_ei_term", "eq9",
    "evaluate", "fit_fgh", "full_parameters", "indicial_lift", "render", "simulate_flight", "solve_l",
    "static_gain", "steady_state_space", "time_response", "truth_overrides", "Diagnosis", "Discrepancy", "Step",
    "diagnose", "StackedBasis", "noise_spectrum", "response_pair", "Derived", "derive",
]
