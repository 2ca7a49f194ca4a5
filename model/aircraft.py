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

A file is also checked for plausibility (``model.aircraft_checks``: each key's range and ``PLAUSIBLE``):
root chord against area, aspect ratio and taper, wing loading, tail volume, the pitch radius of gyration
against the tail arm, l against l_t. The bands admit everything from a 3 kg foam UAV to a B747 and
catch a key off by 10^3 (mm for m, g for kg); the error names the key in every failed check and in
none that passed.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np

from . import planform
from .aircraft_checks import implausible, out_of_range, relations
from .indicial import VortexGeometry, fit_fgh

G0 = 9.80665  # [m/s^2] standard gravity, converts a weight in N to a mass


def lanchester_rad_s(airspeed: float) -> float:
    """Lanchester's phugoid frequency sqrt(2) g / U [rad/s] at a true airspeed [m/s]: lift = weight, drag
    and compressibility left out; the size of the phugoid, not its damping."""
    return math.sqrt(2.0) * G0 / airspeed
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


def _from_mapping(data: Mapping[str, Any], source: str) -> Aircraft:
    r = _Reader(data, source)
    r.check_keys()
    bad = out_of_range(data)
    if bad:
        raise AircraftConfigError(source, *bad)
    wing, tail = _surface(r, "wing"), _surface(r, "tail")
    mass = r.num("mass", "mass", "[kg]", required=False)
    mass_key = "mass.mass"
    if mass is None:
        weight = r.num("mass", "weight", "[N] (or give mass in kg)")
        mass, mass_key = weight / G0, "mass.weight"
    Iy = r.num("mass", "Iy", "[kg m^2]")
    l = r.num("geometry", "l", "[m]")
    l_t = r.num("geometry", "l_t", "[m]", default=l)
    rels = relations(wing, tail, "mean_chord" in data.get("wing", {}), mass, mass_key, mass * G0, Iy, l, l_t,
                     "geometry.l_t" if "l_t" in data.get("geometry", {}) else "geometry.l")
    planforms = [r for r in rels if "chord" in r.name]
    # The planforms before the l > root chord test (a root chord in mm would be blamed on l), the
    # rest after it (an l below the root chord is said as such).
    bad = implausible(rels)
    if bad and any(not (r.lo <= r.value <= r.hi) for r in planforms):
        raise AircraftConfigError(source, *bad)
    if l <= wing.root_chord:
        raise AircraftConfigError(source, "geometry.l", f"{l} m must exceed the wing root chord {wing.root_chord} m")
    if bad:
        raise AircraftConfigError(source, *bad)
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
