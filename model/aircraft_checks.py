"""The checks of an aircraft file's numbers: each key's range, and the plausibility of what they make together.

``out_of_range`` holds the single numbers to their physical ranges (``RANGES``), so that a bad value is
said with its key and the allowed interval rather than as a dataclass's internal message.
``relations`` forms the dimensionless numbers of ``PLAUSIBLE`` (root chord against area, aspect ratio
and taper, wing loading, tail volume, the pitch radius of gyration against the tail arm, l against
l_t) and ``implausible`` names the key to blame when one is out of its band. The bands admit
everything from a 3 kg foam UAV to a B747 and catch a key off by 10^3 (mm for m, g for kg).

Apart from ``model.aircraft`` (the types and the file's reader) as the part that holds the bands and
their justification. Each check returns (key, reason) and the reader raises ``AircraftConfigError``
with them: this module imports nothing of ``model.aircraft``, which imports it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


class Planform(Protocol):
    """What the checks read of a lifting surface (``model.aircraft.Surface``)."""

    @property
    def taper(self) -> float: ...
    @property
    def root_chord(self) -> float: ...
    @property
    def area(self) -> float: ...
    @property
    def mean_chord(self) -> float: ...
    @property
    def span(self) -> float: ...


#: Physical ranges of the single numbers whose bad values would otherwise surface as a
#: dataclass's internal message: (low, high, low inclusive, high inclusive, unit). A throw
#: above 60 deg is no elevator (simulate would fly inputs of tens of degrees).
RANGES: Mapping[str, tuple[float, float, bool, bool, str]] = {
    "mass.mass": (0.0, np.inf, False, False, "kg"), "mass.weight": (0.0, np.inf, False, False, "N"),
    "mass.Iy": (0.0, np.inf, False, False, "kg m^2"), "geometry.l": (0.0, np.inf, False, False, "m"),
    "geometry.l_t": (0.0, np.inf, False, False, "m"), "aero.deps_dalpha": (0.0, 1.0, True, False, "[-]"),
    "flight.airspeed": (1.0, 400.0, False, False, "m/s (true airspeed)"),
    "flight.rho": (0.01, 2.0, False, False, "kg/m^3"),
    "elevator.throw_deg": (0.0, 60.0, False, True, "deg (deflection at full travel)"),
    # Flying surfaces span A = 1.55 (Concorde's wing), 1-1.5 (Vought V-173) to 51 (the Eta glider):
    # [0.5, 60] admits them all and is 120 wide, so A off by 10^3 always falls outside.
    "wing.aspect_ratio": (0.5, 60.0, True, True, "[-]"), "tail.aspect_ratio": (0.5, 60.0, True, True, "[-]"),
    # 0 a pointed tip (delta), 1 rectangular, above 1 inverse taper (rare); beyond 2 no flying surface.
    "wing.taper": (0.0, 2.0, True, True, "[-]"), "tail.taper": (0.0, 2.0, True, True, "[-]"),
}


def out_of_range(data: Mapping[str, Any]) -> tuple[str, str] | None:
    """The first number of ``RANGES`` out of its range: (its dotted key, the value and the allowed interval)."""
    for dotted, (lo, hi, lo_in, hi_in, unit) in RANGES.items():
        sec, key = dotted.split(".")
        table = data.get(sec, {})
        v = table.get(key) if isinstance(table, Mapping) else None
        if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            continue  # missing or not a number: the reader says so
        if (v < lo or (v == lo and not lo_in)) or (v > hi or (v == hi and not hi_in)):
            interval = f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}"
            return dotted, f"{v!r} is out of range; allowed {interval} {unit}"
    return None


@dataclass(frozen=True)
class Relation:
    """One plausibility check: a dimensionless number that must lie in [lo, hi], and the keys it is made of."""

    name: str
    value: float
    lo: float
    hi: float
    keys: tuple[str, ...]
    what: str  # how the number is formed, for the message
    detail: str = ""  # what it was formed from, for the message


#: The plausibility bands, each justified by the aircraft it must admit (a 3 kg foam UAV with
#: S 0.3 m^2 and Iy 0.1 kg m^2, human-powered aircraft, gliders, light aircraft, a B747 with S
#: 511 m^2, 300+ t and Iy 4e7 kg m^2) and the error it must catch: a key off by 10^3 (mm for m,
#: g for kg). A band narrower than the factor an error moves the number by catches that error
#: wherever in the band the true value lies.
PLAUSIBLE: Mapping[str, tuple[float, float]] = {
    # Root chord against 2 S / (b (1 + taper)), b = sqrt(A S): exact for a trapezoid. Cranked
    # wings, yehudis, a mean chord entered as the root chord of a tapered wing or a taper left at
    # 1 stay within a factor 2 (the presets are within 3 %); a length off by 10^3 moves it 10^3,
    # an area 10^1.5.
    "chord": (0.5, 2.0),
    # A given mean chord against the geometric mean chord S / b: a trapezoid's c-bar is 1 to 4/3
    # of it (rectangle to delta); factor 2 either way as for the root chord.
    "mean_chord": (0.5, 2.0),
    # Wing loading m g / S [N/m^2]: 22 (Gossamer Albatross), ~35 (Daedalus), ~100 (foam UAVs,
    # Solar Impulse), 300-600 (gliders), 600-800 (light aircraft), 7600 (B747 at 396 t), ~7000
    # (the most heavily loaded fighters). [10, 15000] holds them all; as it is 1500 wide, a mass or
    # an area off by 10^3 leaves it for every true loading between 15 and 10000 N/m^2.
    "wing_loading": (10.0, 15000.0),
    # Horizontal tail volume S_t l_t / (S c-bar): 0.3-0.5 on fighters and gliders, 0.6-0.8 on
    # light aircraft (the presets 0.65, JSBSim's c172p 0.40), about 1 on transports (B747 ~1.05).
    # [0.05, 5] leaves a factor 6 below and 5 above, and is still 100 wide against an error of 10^3.
    "tail_volume": (0.05, 5.0),
    # Pitch radius of gyration sqrt(Iy / m) against the tail arm: 0.26 (a foam UAV, k 0.18 m, l_t
    # 0.7 m), 0.28-0.34 (the presets, JSBSim's c172p), ~0.33 (gliders), 0.41 (B747, k 12 m, l_t 30 m).
    # The tail arm, not the span: gliders' spans would put them at 0.05 beside transports at 0.2.
    # [0.05, 1.5] is 30 wide, below the 10^1.5 that Iy or the mass off by 10^3 moves k by.
    "gyration": (0.05, 1.5),
    # l (wing root quarter chord to the tail's control point) against the tail arm l_t (centre of
    # gravity to the tail): they differ by about a wing chord on any conventional layout.
    "l_over_l_t": (0.5, 2.0),
}


def implausible(rels: list[Relation]) -> tuple[str, str] | None:
    """(the key to blame, one line) when the numbers are not those of a flying aircraft, else None.

    A key in the wrong unit breaks every check it enters and none other, so the key named is the
    one in all failed checks and in none that passed (the keys of the passed checks are cleared).
    When that leaves several, the first named is the likelier and the others are listed.
    """
    failed = [r for r in rels if not (r.lo <= r.value <= r.hi)]
    if not failed:
        return None
    cleared = {k for r in rels if r not in failed for k in r.keys}
    suspects = [k for k in failed[0].keys if all(k in r.keys for r in failed)]
    suspects = [k for k in suspects if k not in cleared] or suspects or list(failed[0].keys)
    f = failed[0]
    also = f" (or {', '.join(suspects[1:])})" if len(suspects) > 1 else ""
    more = f"; also out: {', '.join(r.name for r in failed[1:])}" if len(failed) > 1 else ""
    return suspects[0], (f"implausible{also}: {f.what} is {f.value:.4g}{f.detail}, "
                         f"allowed [{f.lo:g}, {f.hi:g}] for aircraft from a 3 kg foam UAV to a B747 (a unit "
                         f"off by 10^3, mm for m or g for kg?){more}")


def relations(wing: Planform, tail: Planform, given_mean: bool, mass: float, mass_key: str, weight: float,
              Iy: float, l: float, l_t: float, l_t_key: str) -> list[Relation]:
    """The plausibility checks of ``PLAUSIBLE`` on one aircraft file's numbers (``weight`` m g [N])."""
    out = []
    for sec, s in (("wing", wing), ("tail", tail)):
        b = s.span
        out.append(Relation(f"{sec} chord", s.root_chord / (2.0 * s.area / (b * (1.0 + s.taper))),
                             *PLAUSIBLE["chord"], (f"{sec}.root_chord", f"{sec}.area"),
                             f"{sec} root chord / (2 S / (b (1 + taper)))",
                             f" (root chord {s.root_chord:g} m, S {s.area:g} m^2, b = sqrt(A S) {b:.4g} m)"))
    cbar_keys: tuple[str, ...] = ("wing.area",)
    if given_mean:
        out.append(Relation("mean chord", wing.mean_chord / (wing.area / wing.span), *PLAUSIBLE["mean_chord"],
                             ("wing.mean_chord", "wing.area"), "wing mean chord / (S / b)",
                             f" (mean chord {wing.mean_chord:g} m, S / b {wing.area / wing.span:.4g} m)"))
        cbar_keys = ("wing.mean_chord",)
    elif abs(wing.taper - 1.0) < 1e-12:
        cbar_keys = ("wing.root_chord",)
    out.append(Relation("wing loading", weight / wing.area, *PLAUSIBLE["wing_loading"], (mass_key, "wing.area"),
                         "wing loading m g / S [N/m^2]", f" (m {mass:.4g} kg, S {wing.area:g} m^2)"))
    out.append(Relation("tail volume", tail.area * l_t / (wing.area * wing.mean_chord), *PLAUSIBLE["tail_volume"],
                         ("tail.area", l_t_key, "wing.area", *cbar_keys), "tail volume S_t l_t / (S c-bar)",
                         f" (S_t {tail.area:g} m^2, l_t {l_t:g} m, S {wing.area:g} m^2, "
                         f"c-bar {wing.mean_chord:.4g} m)"))
    out.append(Relation("radius of gyration", float(np.sqrt(Iy / mass)) / l_t, *PLAUSIBLE["gyration"],
                         ("mass.Iy", mass_key, l_t_key), "radius of gyration sqrt(Iy / m) / l_t",
                         f" (Iy {Iy:g} kg m^2, m {mass:.4g} kg, l_t {l_t:g} m)"))
    if l_t_key == "geometry.l_t":
        out.append(Relation("l / l_t", l / l_t, *PLAUSIBLE["l_over_l_t"], ("geometry.l", "geometry.l_t"),
                             "l / l_t", f" (l {l:g} m, l_t {l_t:g} m)"))
    return out
