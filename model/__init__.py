"""model: the physics and the statistics. numpy and scipy only; knows nothing about file formats."""

from .aircraft import PRESETS, Aircraft, AircraftConfigError, FlightCondition, Surface
from .derived import Derived, derive
from .diagnose import Diagnosis, Discrepancy, Step, diagnose
from .effects import CANDIDATES, EFFECTS, Effect, truth_overrides
from .estimate import PAPER_FOUR, Estimate, NotConverged, OutputErrorEstimator, cifer_cost
from .flight import FlightPlan, SensorNoise, SimulatedSeries, simulate_flight
from .indicial import FGHFit, LSolution, VortexGeometry, eq9, fit_fgh, indicial_lift, solve_l
from .inputs import INPUT_KINDS, InputDesign, render
from .measurements import FrequencyResponseLike, ManeuverData, response_pair
from .noise import noise_spectrum
from .response import (
                       MODEL_SWITCHES,
                       OUTPUTS,
                       PARAMETERS,
                       Response,
                       ResponseBasis,
                       StackedBasis,
                       downwash_ei_term,
                       evaluate,
                       full_parameters,
                       static_gain,
)
from .timesim import TimeResponse, convolution_response, steady_state_space, time_response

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
