"""Canonical channels: names, SI units and meaning, declared once.

Adapters translate vendor field names into these names; nothing downstream ever sees a
vendor name. Angles are radians, rates rad/s, de is trailing edge down positive.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Final

#: name -> (unit, description)
CANONICAL: Final = MappingProxyType(
    {
        "alpha": ("rad", "angle of attack"),
        "q": ("rad/s", "body pitch rate (nose up positive)"),
        "de": ("rad", "elevator deflection, trailing edge down positive"),
        "theta": ("rad", "pitch attitude"),
        "phi": ("rad", "bank angle (right wing down positive)"),
        "airspeed": ("m/s", "true airspeed"),
        "altitude": ("m", "barometric altitude"),
        "rho": ("kg/m^3", "air density"),
        "nz": ("m/s^2", "body-axis normal specific force, down positive"),
        "u": ("m/s", "body-axis forward velocity"),
        "w": ("m/s", "body-axis downward velocity"),
    }
)

#: The channels every identification needs.
REQUIRED: Final = ("alpha", "q", "de")

#: [rad/deg], pi / 180: ingest's one degree conversion (the adapters' logged degrees, the thresholds
#: of signals/); model and pipeline convert with numpy's deg2rad/rad2deg.
RAD_PER_DEG: Final = 0.017453292519943295


def unit_of(name: str) -> str:
    """The SI unit of a canonical channel; raises KeyError naming the allowed channels."""
    try:
        return CANONICAL[name][0]
    except KeyError:
        raise KeyError(f"unknown channel {name!r}; canonical channels are {', '.join(CANONICAL)}") from None
