"""The aircraft description and flight condition, loaded from TOML and validated.

The TOML format (SI unless the key says otherwise; ``paper-table1`` is the example in the
README)::

    name = "paper-table1"
    description = "..."
    [mass]            mass [kg] or weight [N]; Iy [kg m^2]
    [wing]            aspect_ratio, taper, sweep_deg, root_chord [m], area [m^2],
                      mean_chord [m] (optional), CLa [per rad], y, z, F, G, H (optional)
    [tail]            aspect_ratio, taper, sweep_deg, root_chord [m], area [m^2], CLa, y, z
    [geometry]        l [m] (wing root quarter chord to the tail control point P),
                      l_t [m] (tail arm; default l),
                      x_acc [m] (the accelerometer ahead of the centre of gravity, default 0:
                      its nz output reads -x_acc q_dot more than at the c.g., ``model.response``)
    [aero]            deps_dalpha, Cmq, Cmde, CLde, Cmadot (optional, default 0),
                      lift_to_drag (optional: the trim's L/D, which sets the phugoid's damping;
                      default estimated, ``Aircraft.trim_lift_to_drag``)
    [flight]          airspeed [m/s], rho [kg/m^3]
    [elevator]        throw_deg (deflection at full travel), sign (+1: positive command = TE down)

Left-out lift slopes, downwash gradient and indicial constants are estimated from the
planform (``model.planform``) and listed in ``Aircraft.estimated``; every report shows them.

A file is also checked for plausibility (``PLAUSIBLE``): root chord against area, aspect ratio
and taper, wing loading, tail volume, the pitch radius of gyration against the tail arm, l
against l_t. The bands admit everything from a 3 kg foam UAV to a B747 and catch a key off by
10^3 (mm for m, g for kg); the error names the key in every failed check and in none that passed.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np

from . import planform
from .indicial import VortexGeometry, fit_fgh

G0 = 9.80665  # [m/s^2] standard gravity, converts a weight in N to a mass
ESTIMATED_CD0 = 0.03  # [-] zero-lift drag where the file gives no L/D (clean airframes: 0.02-0.035)
OSWALD_E = 0.8  # [-] span efficiency of the induced drag CL^2 / (pi e A) (0.7-0.9 for most wings)


class AircraftConfigError(ValueError):
    """An aircraft file is wrong; the message names the file, the key and what is allowed."""

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source, self.key, self.reason = source, key, reason
        super().__init__(f"{source}: {reason}" if key == "-" else f"{source}: key {key!r}: {reason}")


@dataclass(frozen=True, kw_only=True)
class FlightCondition:
    """Trimmed flight condition.

    Parameters
    ----------
    airspeed : float
        True airspeed U [m/s].
    rho : float
        Air density [kg/m^3].
    """

    airspeed: float
    rho: float

    def __post_init__(self) -> None:
        if not 1.0 < self.airspeed < 400.0:
            raise ValueError(f"{self.airspeed=} must be a true airspeed in (1, 400) m/s")
        if not 0.01 < self.rho < 2.0:
            raise ValueError(f"{self.rho=} must be a density in (0.01, 2) kg/m^3")


@dataclass(frozen=True, kw_only=True)
class Surface:
    """A lifting surface (wing or horizontal tail).

    Parameters
    ----------
    aspect_ratio, taper : float
        Aspect ratio and taper ratio [-].
    sweep_rad : float
        Quarter-chord sweep [rad].
    root_chord : float
        Root chord c_r [m].
    area : float
        Planform area [m^2].
    CLa : float
        Steady lift slope [per rad].
    y, z : float
        Indicial lift constants of Eq. (1) [-].
    mean_chord : float
        Mean chord [m] used to scale the pitching moment (wing only matters).
    """

    aspect_ratio: float
    taper: float
    sweep_rad: float
    root_chord: float
    area: float
    CLa: float
    y: float
    z: float
    mean_chord: float

    def __post_init__(self) -> None:
        for name in ("aspect_ratio", "root_chord", "area", "CLa", "mean_chord"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}={v!r} must be positive")
        if not 0 <= self.y < 1 or not self.z > 0:
            raise ValueError(f"indicial constants y={self.y!r} (in [0, 1)) and z={self.z!r} (> 0) out of range")

    @property
    def span(self) -> float:
        """Span b = sqrt(A S) [m]."""
        return float(np.sqrt(self.aspect_ratio * self.area))


@dataclass(frozen=True, kw_only=True)
class Aircraft:
    """Everything the longitudinal model of Eqs. (18)-(22) needs, plus the elevator setup.

    The aerodynamic coefficients ``Cmq, Cmde, CLde`` (and the surfaces' ``CLa``) are the
    nominal values: truth for simulation, a reference for identification.
    """

    name: str
    mass: float  # [kg]
    Iy: float  # [kg m^2]
    wing: Surface
    tail: Surface
    l: float  # wing root quarter chord to the tail control point P [m]
    l_t: float  # tail arm [m]
    deps_dalpha: float  # steady downwash gradient at the tail [-]
    F: float  # Eq. (9) constants of the wing's downwash at P [-]
    G: float
    H: float
    Cmq: float  # [per rad, with q c/(2U)]
    Cmde: float  # [per rad]
    CLde: float  # [per rad]
    flight: FlightCondition
    Cmadot: float = 0.0  # [per rad, with alpha_dot c/(2U)]
    elevator_throw_rad: float = float(np.deg2rad(25.0))
    elevator_sign: int = 1
    x_acc: float = 0.0  # accelerometer ahead of the centre of gravity [m] (the nz output)
    lift_to_drag: float | None = None  # the trim's L/D [-] where the file gives it (the phugoid's damping)
    description: str = ""
    estimated: tuple[str, ...] = ()  # names estimated from the planform, not given
    notes: tuple[str, ...] = ()  # choices made where the source gave nothing
    source: str = "<python>"

    def __repr__(self) -> str:  # the full geometry is in to_dict(); this says which aircraft
        return (f"Aircraft({self.name!r}: wing A={self.wing.aspect_ratio:g} S={self.wing.area:g} m^2, "
                f"tail S={self.tail.area:g} m^2, l={self.l:.3g} m, U={self.flight.airspeed:g} m/s)")

    def __post_init__(self) -> None:
        for name in ("mass", "Iy", "l", "l_t"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}={v!r} must be positive")
        if self.l <= self.wing.root_chord:
            raise ValueError(f"l={self.l!r} m must exceed the wing root chord {self.wing.root_chord} m")
        if not 0 <= self.deps_dalpha < 1:
            raise ValueError(f"deps_dalpha={self.deps_dalpha!r} must be in [0, 1)")
        if not np.isfinite(self.x_acc):
            raise ValueError(f"x_acc={self.x_acc!r} must be a finite distance [m]")
        if self.lift_to_drag is not None and not (np.isfinite(self.lift_to_drag) and 1.0 < self.lift_to_drag < 100.0):
            raise ValueError(f"lift_to_drag={self.lift_to_drag!r} must be a trim L/D in (1, 100)")

    @property
    def trim_CL(self) -> float:
        """The trim lift coefficient CL0 = m g / (qbar S_w), lift = weight in level flight [-]."""
        return self.mass * G0 / (0.5 * self.flight.rho * self.flight.airspeed**2 * self.wing.area)

    @property
    def trim_lift_to_drag(self) -> float:
        """The trim's L/D: the file's ``aero.lift_to_drag``, else an estimate from the trim's CL.

        The estimate is CL0 / (CD0 + CL0^2 / (pi e A)) with CD0 = ``ESTIMATED_CD0`` and e =
        ``OSWALD_E``, typical of clean light aircraft and transports alike; it scales with the
        aircraft's own wing loading, speed and aspect ratio, and only sets the phugoid's prior
        damping (X_u), which a fit with ``--with phugoid`` estimates.
        """
        if self.lift_to_drag is not None:
            return self.lift_to_drag
        cl = self.trim_CL
        return float(cl / (ESTIMATED_CD0 + cl**2 / (np.pi * OSWALD_E * self.wing.aspect_ratio)))

    @cached_property
    def mean_chord(self) -> float:
        """The wing mean chord c-bar that scales Cm and the rate terms [m]."""
        return self.wing.mean_chord

    @property
    def tail_volume(self) -> float:
        """Horizontal tail volume S_t l_t / (S_w c-bar) [-]; 0.5-0.8 is typical of light aircraft."""
        return self.tail.area * self.l_t / (self.wing.area * self.mean_chord)

    @property
    def predicted_CLq(self) -> float:
        """The tail's lift due to pitch rate, 2 (S_t/S_w)(l_t/c-bar) CLa_t [per rad, q c/(2U)].

        Pitch rate q gives the tail an angle of attack q l_t / U; the wing's own share, the
        tail's dynamic-pressure ratio and any effect of q on the downwash are left out
        (docs/model_terms.md). An estimate from the geometry: the prior a fitted CLq is shown against.
        """
        return 2.0 * self.tail.area / self.wing.area * self.l_t / self.mean_chord * self.tail.CLa

    def with_flight(self, flight: FlightCondition) -> Aircraft:
        """The same aircraft at another flight condition."""
        return replace(self, flight=flight)

    def nominal(self) -> dict[str, float]:
        """The nominal aerodynamic parameters by their report names."""
        return {"CLa_w": self.wing.CLa, "CLa_t": self.tail.CLa, "deps_dalpha": self.deps_dalpha,
                "Cmq": self.Cmq, "Cmde": self.Cmde, "CLde": self.CLde, "Cmadot": self.Cmadot}

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description (used for provenance hashes and reports)."""
        def surf(s: Surface) -> dict[str, float]:
            return {k: float(getattr(s, k)) for k in ("aspect_ratio", "taper", "sweep_rad", "root_chord",
                                                       "area", "CLa", "y", "z", "mean_chord")}
        # x_acc only where given: a file without it describes (and hashes) as it did before the key.
        acc = {"x_acc": self.x_acc} if self.x_acc != 0.0 else {}
        acc |= {"lift_to_drag": self.lift_to_drag} if self.lift_to_drag is not None else {}
        return {"name": self.name, "mass": self.mass, "Iy": self.Iy, "wing": surf(self.wing),
                "tail": surf(self.tail), "l": self.l, "l_t": self.l_t, **acc, "F": self.F, "G": self.G,
                "H": self.H, **self.nominal(), "airspeed": self.flight.airspeed, "rho": self.flight.rho,
                "elevator_throw_rad": self.elevator_throw_rad, "elevator_sign": self.elevator_sign,
                "estimated": list(self.estimated), "notes": list(self.notes)}

    @classmethod
    def from_toml(cls, path: str | Path) -> Aircraft:
        """Load and validate an aircraft file; errors name the file and the key."""
        p = Path(path)
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise AircraftConfigError(str(p), "-", f"neither a preset nor a file; presets are {', '.join(PRESETS)}, "
                                      "or give the path of an aircraft TOML file") from None
        except IsADirectoryError:
            raise AircraftConfigError(str(p), "-", "is a folder; give a preset "
                                      f"({', '.join(PRESETS)}) or an aircraft TOML file") from None
        except OSError as exc:
            raise AircraftConfigError(str(p), "-", f"cannot be read ({exc.strerror or exc})") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise AircraftConfigError(str(p), "-", f"not valid TOML ({exc})") from None
        return _from_mapping(data, str(p))

    @classmethod
    def preset(cls, name: str) -> Aircraft:
        """A built-in aircraft; ``PRESETS`` lists the names."""
        if name not in PRESETS:
            raise AircraftConfigError("<preset>", name, f"unknown preset; built-in presets are {', '.join(PRESETS)}")
        text = resources.files("indicial.model.presets").joinpath(f"{name}.toml").read_text(encoding="utf-8")
        return _from_mapping(tomllib.loads(text), f"preset {name}")

    @classmethod
    def load(cls, name_or_path: str | Path) -> Aircraft:
        """A preset name or a TOML path."""
        if str(name_or_path) in PRESETS:
            return cls.preset(str(name_or_path))
        return cls.from_toml(name_or_path)


PRESETS = ("paper-table1", "paper-table3")

_SECTIONS: Mapping[str, tuple[str, ...]] = {
    "mass": ("mass", "weight", "Iy"),
    "wing": ("aspect_ratio", "taper", "sweep_deg", "root_chord", "area", "mean_chord", "CLa", "y", "z", "F", "G", "H"),
    "tail": ("aspect_ratio", "taper", "sweep_deg", "root_chord", "area", "mean_chord", "CLa", "y", "z"),
    "geometry": ("l", "l_t", "x_acc"),
    "aero": ("deps_dalpha", "Cmq", "Cmde", "CLde", "Cmadot", "lift_to_drag"),
    "flight": ("airspeed", "rho"),
    "elevator": ("throw_deg", "sign"),
}
_TOP = ("name", "description", "notes", *_SECTIONS)


@dataclass
class _Reader:
    """Typed access to a TOML mapping that names the file and key in every error."""

    data: Mapping[str, Any]
    source: str
    estimated: list[str] = field(default_factory=list)

    def check_keys(self) -> None:
        for key in self.data:
            if key not in _TOP:
                raise AircraftConfigError(self.source, key, f"unknown key; allowed: {', '.join(_TOP)}")
        for sec, allowed in _SECTIONS.items():
            table = self.data.get(sec, {})
            if not isinstance(table, Mapping):
                raise AircraftConfigError(self.source, sec, "must be a table")
            for key in table:
                if key not in allowed:
                    raise AircraftConfigError(self.source, f"{sec}.{key}",
                                              f"unknown key; allowed: {', '.join(allowed)}")

    @overload
    def num(self, sec: str, key: str, unit: str, *, default: float | None = None,
            required: Literal[True] = True) -> float: ...

    @overload
    def num(self, sec: str, key: str, unit: str, *, default: None = None, required: Literal[False]) -> float | None: ...

    def num(self, sec: str, key: str, unit: str, *, default: float | None = None,
            required: bool = True) -> float | None:
        """[SEC] KEY as a float; when absent, DEFAULT, else None if not REQUIRED, else an error naming UNIT."""
        table = self.data.get(sec, {})
        if key not in table:
            if default is not None or not required:
                return default
            raise AircraftConfigError(self.source, f"{sec}.{key}", f"missing; give a number in {unit}")
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise AircraftConfigError(self.source, f"{sec}.{key}", f"{v!r} is not a finite number in {unit}")
        return float(v)


def _surface(r: _Reader, sec: str) -> Surface:
    A = r.num(sec, "aspect_ratio", "[-]")
    taper = r.num(sec, "taper", "[-]", default=1.0)
    sweep = np.deg2rad(r.num(sec, "sweep_deg", "[deg]", default=0.0))
    cr = r.num(sec, "root_chord", "[m]")
    S = r.num(sec, "area", "[m^2]")
    cla = r.num(sec, "CLa", "[per rad]", required=False)
    if cla is None:
        cla = planform.helmbold_lift_slope(A, float(sweep))
        r.estimated.append(f"{sec}.CLa")
    y, z = r.num(sec, "y", "[-]", required=False), r.num(sec, "z", "[-]", required=False)
    if y is None or z is None:
        ey, ez = planform.indicial_constants(A, taper, float(sweep))
        if y is None:
            y = ey
            r.estimated.append(f"{sec}.y")
        if z is None:
            z = ez
            r.estimated.append(f"{sec}.z")
    # For rectangular wings the paper's c-bar is the root chord (../shared/MODEL_NOTES.md: the paper
    # measures lengths in root chords); otherwise S/b.
    mean = r.num(sec, "mean_chord", "[m]", required=False)
    if mean is None:
        mean = cr if abs(taper - 1.0) < 1e-12 else S / np.sqrt(A * S)
    try:
        return Surface(aspect_ratio=A, taper=taper, sweep_rad=float(sweep), root_chord=cr, area=S,
                       CLa=cla, y=y, z=z, mean_chord=float(mean))
    except ValueError as exc:
        raise AircraftConfigError(r.source, sec, str(exc)) from None


#: Physical ranges of the single numbers whose bad values would otherwise surface as a
#: dataclass's internal message: (low, high, low inclusive, high inclusive, unit). A throw
#: above 60 deg is no elevator (simulate would fly inputs of tens of degrees).
_RANGES: Mapping[str, tuple[float, float, bool, bool, str]] = {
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


def _check_ranges(data: Mapping[str, Any], source: str) -> None:
    """Range errors that name the key, the value and the allowed interval."""
    for dotted, (lo, hi, lo_in, hi_in, unit) in _RANGES.items():
        sec, key = dotted.split(".")
        table = data.get(sec, {})
        v = table.get(key) if isinstance(table, Mapping) else None
        if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            continue  # missing or not a number: _Reader.num says so
        if (v < lo or (v == lo and not lo_in)) or (v > hi or (v == hi and not hi_in)):
            interval = f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}"
            raise AircraftConfigError(source, dotted, f"{v!r} is out of range; allowed {interval} {unit}")


@dataclass(frozen=True)
class _Relation:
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


def _check_plausible(source: str, rels: list[_Relation]) -> None:
    """One line naming the key when the numbers are not those of a flying aircraft.

    A key in the wrong unit breaks every check it enters and none other, so the key named is the
    one in all failed checks and in none that passed (the keys of the passed checks are cleared).
    When that leaves several, the first named is the likelier and the others are listed.
    """
    failed = [r for r in rels if not (r.lo <= r.value <= r.hi)]
    if not failed:
        return
    cleared = {k for r in rels if r not in failed for k in r.keys}
    suspects = [k for k in failed[0].keys if all(k in r.keys for r in failed)]
    suspects = [k for k in suspects if k not in cleared] or suspects or list(failed[0].keys)
    f = failed[0]
    also = f" (or {', '.join(suspects[1:])})" if len(suspects) > 1 else ""
    more = f"; also out: {', '.join(r.name for r in failed[1:])}" if len(failed) > 1 else ""
    raise AircraftConfigError(source, suspects[0], f"implausible{also}: {f.what} is {f.value:.4g}{f.detail}, "
                              f"allowed [{f.lo:g}, {f.hi:g}] for aircraft from a 3 kg foam UAV to a B747 (a unit "
                              f"off by 10^3, mm for m or g for kg?){more}")


def _relations(wing: Surface, tail: Surface, given_mean: bool, mass: float, mass_key: str, Iy: float,
               l: float, l_t: float, l_t_key: str) -> list[_Relation]:
    """The plausibility checks of ``PLAUSIBLE`` on one aircraft file's numbers."""
    out = []
    for sec, s in (("wing", wing), ("tail", tail)):
        b = s.span
        out.append(_Relation(f"{sec} chord", s.root_chord / (2.0 * s.area / (b * (1.0 + s.taper))),
                             *PLAUSIBLE["chord"], (f"{sec}.root_chord", f"{sec}.area"),
                             f"{sec} root chord / (2 S / (b (1 + taper)))",
                             f" (root chord {s.root_chord:g} m, S {s.area:g} m^2, b = sqrt(A S) {b:.4g} m)"))
    cbar_keys: tuple[str, ...] = ("wing.area",)
    if given_mean:
        out.append(_Relation("mean chord", wing.mean_chord / (wing.area / wing.span), *PLAUSIBLE["mean_chord"],
                             ("wing.mean_chord", "wing.area"), "wing mean chord / (S / b)",
                             f" (mean chord {wing.mean_chord:g} m, S / b {wing.area / wing.span:.4g} m)"))
        cbar_keys = ("wing.mean_chord",)
    elif abs(wing.taper - 1.0) < 1e-12:
        cbar_keys = ("wing.root_chord",)
    out.append(_Relation("wing loading", mass * G0 / wing.area, *PLAUSIBLE["wing_loading"], (mass_key, "wing.area"),
                         "wing loading m g / S [N/m^2]", f" (m {mass:.4g} kg, S {wing.area:g} m^2)"))
    out.append(_Relation("tail volume", tail.area * l_t / (wing.area * wing.mean_chord), *PLAUSIBLE["tail_volume"],
                         ("tail.area", l_t_key, "wing.area", *cbar_keys), "tail volume S_t l_t / (S c-bar)",
                         f" (S_t {tail.area:g} m^2, l_t {l_t:g} m, S {wing.area:g} m^2, "
                         f"c-bar {wing.mean_chord:.4g} m)"))
    out.append(_Relation("radius of gyration", float(np.sqrt(Iy / mass)) / l_t, *PLAUSIBLE["gyration"],
                         ("mass.Iy", mass_key, l_t_key), "radius of gyration sqrt(Iy / m) / l_t",
                         f" (Iy {Iy:g} kg m^2, m {mass:.4g} kg, l_t {l_t:g} m)"))
    if l_t_key == "geometry.l_t":
        out.append(_Relation("l / l_t", l / l_t, *PLAUSIBLE["l_over_l_t"], ("geometry.l", "geometry.l_t"),
                             "l / l_t", f" (l {l:g} m, l_t {l_t:g} m)"))
    return out


def _from_mapping(data: Mapping[str, Any], source: str) -> Aircraft:
    r = _Reader(data, source)
    r.check_keys()
    _check_ranges(data, source)
    wing, tail = _surface(r, "wing"), _surface(r, "tail")
    mass = r.num("mass", "mass", "[kg]", required=False)
    mass_key = "mass.mass"
    if mass is None:
        weight = r.num("mass", "weight", "[N] (or give mass in kg)")
        mass, mass_key = weight / G0, "mass.weight"
    Iy = r.num("mass", "Iy", "[kg m^2]")
    l = r.num("geometry", "l", "[m]")
    l_t = r.num("geometry", "l_t", "[m]", default=l)
    rels = _relations(wing, tail, "mean_chord" in data.get("wing", {}), mass, mass_key, Iy, l, l_t,
                      "geometry.l_t" if "l_t" in data.get("geometry", {}) else "geometry.l")
    planforms = [r for r in rels if "chord" in r.name]
    # The planforms before the l > root chord test (a root chord in mm would be blamed on l), the
    # rest after it (an l below the root chord is said as such).
    if any(not (r.lo <= r.value <= r.hi) for r in planforms):
        _check_plausible(source, rels)
    if l <= wing.root_chord:
        raise AircraftConfigError(source, "geometry.l", f"{l} m must exceed the wing root chord {wing.root_chord} m")
    _check_plausible(source, rels)
    deps = r.num("aero", "deps_dalpha", "[-]", required=False)
    if deps is None:
        deps = planform.downwash_gradient(wing.CLa, wing.aspect_ratio)
        r.estimated.append("aero.deps_dalpha")
    given = [r.num("wing", k, "[-]", required=False) for k in ("F", "G", "H")]
    fgh = [v for v in given if v is not None]
    if len(fgh) < len(given):
        fit = fit_fgh(VortexGeometry(aspect_ratio=wing.aspect_ratio, taper=wing.taper,
                                     sweep_rad=wing.sweep_rad, L=l / wing.root_chord), wing.y, wing.z)
        fgh = [v if v is not None else f for v, f in zip(given, (fit.F, fit.G, fit.H))]
        r.estimated.extend(f"wing.{k}" for k, v in zip("FGH", given) if v is None)
    sign = data.get("elevator", {}).get("sign", 1)
    if sign not in (1, -1):
        raise AircraftConfigError(source, "elevator.sign", f"{sign!r}; allowed: 1 or -1")
    try:
        flight = FlightCondition(airspeed=r.num("flight", "airspeed", "[m/s]"), rho=r.num("flight", "rho", "[kg/m^3]"))
        return Aircraft(
            name=str(data.get("name", Path(source).stem)), description=str(data.get("description", "")),
            mass=mass, Iy=Iy, wing=wing, tail=tail, l=l, l_t=l_t, deps_dalpha=deps,
            F=fgh[0], G=fgh[1], H=fgh[2],
            Cmq=r.num("aero", "Cmq", "[per rad]"), Cmde=r.num("aero", "Cmde", "[per rad]"),
            CLde=r.num("aero", "CLde", "[per rad]"), Cmadot=r.num("aero", "Cmadot", "[per rad]", default=0.0),
            flight=flight,
            elevator_throw_rad=float(np.deg2rad(r.num("elevator", "throw_deg", "[deg]", default=25.0))),
            elevator_sign=int(sign), x_acc=r.num("geometry", "x_acc", "[m]", default=0.0),
            lift_to_drag=r.num("aero", "lift_to_drag", "[-]", required=False),
            estimated=tuple(r.estimated),
            notes=tuple(str(n) for n in data.get("notes", ())), source=source)
    except ValueError as exc:
        raise AircraftConfigError(source, "-", str(exc)) from None
