"""The International Standard Atmosphere (troposphere) and the ideal-gas law, written once.

Readers use it where a log has no density: ISA density at the logged altitude (flagged as
estimated), or ``p / (R T)`` from a logged static pressure and temperature. The writers in
``indicial.synth`` use the same temperature profile for the sensors they simulate.

Constants are those of the ISA as ISO 2533:1975 and ICAO Doc 7488 define it (the same as
the U.S. Standard Atmosphere 1976 below 32 km): ``R_AIR = R* / M0 = 8.31432 / 0.0289644``.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

R_AIR: Final = 287.05287  # specific gas constant of dry air [J/(kg K)]
T_SL: Final = 288.15  # sea-level temperature [K]
P_SL: Final = 101325.0  # sea-level pressure [Pa]
RHO_SL: Final = 1.225  # sea-level density [kg/m^3] (also ArduPilot's SSL_AIR_DENSITY)
LAPSE: Final = 0.0065  # troposphere temperature lapse rate [K/m]
G0: Final = 9.80665  # standard gravity [m/s^2]
KELVIN: Final = 273.15  # 0 degC [K]
TROPOPAUSE_M: Final = 11000.0  # top of the troposphere, geopotential altitude [m]


def isa_temperature(altitude_m: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """ISA troposphere temperature [K] at a geopotential altitude [m] (clipped to 0..11 km)."""
    return T_SL - LAPSE * np.clip(np.asarray(altitude_m, dtype=float), 0.0, TROPOPAUSE_M)


def isa_density(altitude_m: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """ISA troposphere density [kg/m^3] at a geopotential altitude [m] (clipped to 0..11 km)."""
    t = isa_temperature(altitude_m)
    p = P_SL * (t / T_SL) ** (G0 / (R_AIR * LAPSE))
    return p / (R_AIR * t)


def density(pressure_pa: npt.ArrayLike, temperature_k: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Density [kg/m^3] of dry air at a static pressure [Pa] and temperature [K]: ``p / (R T)``."""
    return np.asarray(pressure_pa, dtype=float) / (R_AIR * np.asarray(temperature_k, dtype=float))
