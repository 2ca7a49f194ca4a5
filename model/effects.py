"""Named physical effects: what `simulate --effect` hides in the truth and `diagnose` looks for.

Each effect is a physically named augmentation of the quasi-steady model with a few
parameters of its own (all in ``model.response.PARAMETERS``), a value that switches it on in
a simulation, and a one-line description.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Final


@dataclass(frozen=True, kw_only=True)
class Effect:
    """One candidate effect.

    Parameters
    ----------
    name : str
        The effect's name (``--effect NAME=VALUE``).
    params : tuple of str
        Response parameters the effect frees when it is added to a model.
    description : str
        One line for reports.
    unit : str
        Unit of the value given with ``--effect NAME=VALUE``.
    start : tuple of float
        Starting values of ``params`` when the effect is first fitted.
    bounds : (float, float)
        Physical range of the value [unit], for every one of ``params`` that ``param_bounds``
        does not name: a fit is held inside it, and an effect that fits only at or beyond it is
        not named (``model.diagnose``).
    param_bounds : tuple of (str, float, float)
        Per-parameter ranges ``(name, low, high)`` [the parameter's unit] for an effect whose
        parameters have different units (``phugoid``); ``limits`` merges them with ``bounds``.
    """

    name: str
    params: tuple[str, ...]
    description: str
    unit: str
    start: tuple[float, ...]
    bounds: tuple[float, float]
    param_bounds: tuple[tuple[str, float, float], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "param_bounds", tuple(tuple(b) for b in self.param_bounds))
        extra = [b[0] for b in self.param_bounds if b[0] not in self.params]
        if extra:
            raise ValueError(f"effect {self.name}: param_bounds name {extra}, not among its params {self.params}")
        for (p, (lo, hi)), s in zip(self.limits.items(), self.start):
            if not lo < hi or not lo <= s <= hi:
                raise ValueError(f"effect {self.name}: bounds {(lo, hi)} of {p} must hold its start {s}")

    @property
    def limits(self) -> dict[str, tuple[float, float]]:
        """Each parameter's physical range [its unit]: ``param_bounds`` where given, else ``bounds``."""
        own = {b[0]: (float(b[1]), float(b[2])) for b in self.param_bounds}
        return {p: own.get(p, self.bounds) for p in self.params}

    def truth(self, value: float) -> dict[str, float]:
        """Parameter values that put the effect into a simulation's truth at strength ``value``.

        ``phugoid`` switches the coupling on (k_phugoid = value) and leaves X_u, M_u at the
        aircraft's nominal (``model.response.phugoid_nominal``), which ``full_parameters``
        supplies: its truth names the switch alone.
        """
        if self.name == "unsteady":
            return {"k_lift": value, "k_downwash": value}
        return {self.params[0]: value}


# Bounds. An indicial factor of 0-2 (1 is the theory; a negative one would be a lift that
# leads alpha, which no wing has); delays and lags of 0-0.5 s (a lead cannot be a delay, and
# half a second is an order of magnitude above any servo or sensor); a vane within 5 m of the
# c.g.; Cm_alphadot <= 0 (the tail's downwash lag damps, for a tail behind the c.g.); CLq and
# CL_alphadot >= 0 (the tail's lift opposes its downward velocity q l_t; a light aircraft's sum
# is 3-8, so 30 is far out).
EFFECTS: Final = MappingProxyType({e.name: e for e in (
    Effect(name="unsteady", params=("k_lift", "k_downwash"), unit="-", start=(1.0, 1.0), bounds=(0.0, 2.0),
           description="indicial lift of wing and tail and indicial downwash at the tail (Eqs. 20-21)"),
    Effect(name="unsteady_lift", params=("k_lift",), unit="-", start=(1.0,), bounds=(0.0, 2.0),
           description="indicial lift lag of wing and tail (Eq. 1 through Eqs. 20-21)"),
    Effect(name="downwash_lag", params=("k_downwash",), unit="-", start=(1.0,), bounds=(0.0, 2.0),
           description="indicial downwash at the tail: the wing's wake reaches the tail late (Eq. 9)"),
    Effect(name="Cmadot", params=("Cmadot",), unit="per rad", start=(-5.0,), bounds=(-100.0, 0.0),
           description="quasi-steady alpha-dot pitching moment Cm_alphadot"),
    Effect(name="CLq", params=("CLq",), unit="per rad", start=(4.0,), bounds=(0.0, 30.0),
           description="lift due to pitch rate CL_q (the tail's, 2 (S_t/S)(l_t/c) CLa_t, is the prior)"),
    Effect(name="CLadot", params=("CLadot",), unit="per rad", start=(2.0,), bounds=(0.0, 30.0),
           description="alpha-dot lift CL_alphadot, with its 1 / (1 - Z_alphadot) factor"),
    Effect(name="input_delay", params=("tau_de",), unit="s", start=(0.02,), bounds=(0.0, 0.5),
           description="pure time delay between the logged and the actual elevator"),
    Effect(name="alpha_sensor_delay", params=("tau_alpha",), unit="s", start=(0.02,), bounds=(0.0, 0.5),
           description="pure time delay of the angle-of-attack measurement"),
    Effect(name="q_sensor_delay", params=("tau_q",), unit="s", start=(0.02,), bounds=(0.0, 0.5),
           description="pure time delay of the pitch-rate measurement"),
    Effect(name="vane_offset", params=("x_vane",), unit="m", start=(0.5,), bounds=(-5.0, 5.0),
           description="alpha vane ahead of the c.g.: it reads alpha + x q / U"),
    Effect(name="alpha_sensor_lag", params=("T_alpha",), unit="s", start=(0.02,), bounds=(0.0, 0.5),
           description="first-order lag of the angle-of-attack sensor"),
    # k_phugoid in [0, 2] like the indicial factors (1 is the physics: lift = weight, gravity);
    # X_u in [-1, 0.1] 1/s: -2 g / (U L/D) is -0.02 for a jet at 230 m/s with L/D 15 and -0.4 for
    # a 12 m/s UAV with L/D 4; -1 is beyond any of them. A positive X_u (thrust rising with speed
    # faster than drag: no propeller or jet does) is allowed only to 0.1 1/s, room for a jet's
    # -0.02 and its scatter: the hidden-unsteady logs (2-state truth, indicial lift and downwash)
    # were once explained as a phugoid with X_u = +0.48 +- 0.36, an unstable speed mode. M_u in
    # [-0.1, 0.1] 1/(m s): a speed change of 1 m/s pitching like some 0.1-1 deg of alpha on a
    # light aircraft (M_alpha / U ~ 0.3 1/(m s)); a jet's Mach tuck or a high thrust line is
    # well inside. The start is the coupling on at M_u = 0 with the aircraft's own X_u supplied
    # by ``full_parameters`` (the start of X_u below is only the bound's check).
    Effect(name="phugoid", params=("k_phugoid", "X_u", "M_u"), unit="-", start=(1.0, -0.1, 0.0),
           bounds=(0.0, 2.0), param_bounds=(("X_u", -1.0, 0.1), ("M_u", -0.1, 0.1)),
           description="speed and pitch-attitude coupling (gravity, Z_u, X_u, M_u): the 4-state longitudinal model"),
)})

#: Physical bounds of every parameter an effect frees [its unit] (``model.estimate.BOUNDS`` uses them).
PARAM_BOUNDS: Final = MappingProxyType({p: b for e in EFFECTS.values() for p, b in e.limits.items()})

#: The candidates the discrepancy workflow tries ("unsteady" is their union, for simulation).
CANDIDATES: Final = tuple(n for n in EFFECTS if n != "unsteady")


def truth_overrides(effects: dict[str, float]) -> dict[str, float]:
    """Parameter overrides for ``{effect name: value}``; unknown names list the allowed ones."""
    out: dict[str, float] = {}
    for name, value in effects.items():
        if name not in EFFECTS:
            raise KeyError(f"unknown effect {name!r}; effects are {', '.join(EFFECTS)}")
        out.update(EFFECTS[name].truth(float(value)))
    return out
