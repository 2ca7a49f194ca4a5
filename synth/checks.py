"""Range checks for what a user asks the simulator for: effects, turbulence, repeats and the
output paths a campaign file names.

Every check raises ``ValueError`` with one line naming where the value came from (an option
or a campaign file's key), the value and what is allowed; the CLI turns it into exit 2.
"""

from __future__ import annotations

import math
from pathlib import Path, PurePosixPath, PureWindowsPath

from indicial.model import EFFECTS

SIGMA_W_MAX = 10.0  # [m/s] RMS vertical gust: severe turbulence is about 7 m/s (MIL-F-8785C)
REPEATS_MAX = 200  # maneuvers in one simulated log
# Per maneuver, measured for a 16 s chirp written as DataFlash (the largest kind):
_MB_PER_MANEUVER = 0.75  # [MB] on disk
_MEM_MB_PER_MANEUVER = 8.0  # [MB] resident while simulating
_S_PER_MANEUVER = 0.06  # [s] wall time


def effect_bounds(name: str) -> tuple[float, float]:
    """The allowed range of an effect's value: its physical bounds (``model.effects.Effect.bounds``).

    An effect that declares none is held only to being finite.
    """
    lo, hi = getattr(EFFECTS[name], "bounds", (-math.inf, math.inf))
    return float(lo), float(hi)


def check_effect(name: str, value: float, where: str) -> float:
    """``value`` if it is a finite number inside the effect's range; ``where`` names the option or key."""
    if name not in EFFECTS:
        raise ValueError(f"{where}: unknown effect {name!r}; effects are {', '.join(EFFECTS)}")
    v = float(value)
    lo, hi = effect_bounds(name)
    unit = EFFECTS[name].unit
    if not math.isfinite(v) or not lo <= v <= hi:
        allowed = f"[{lo:g}, {hi:g}] {unit}" if math.isfinite(lo) or math.isfinite(hi) else f"a finite number [{unit}]"
        raise ValueError(f"{where}: {name}={value!r} is not allowed; allowed: {allowed}")
    return v


def check_sigma_w(value: float, where: str) -> float:
    if not math.isfinite(value) or not 0.0 <= value <= SIGMA_W_MAX:
        raise ValueError(f"{where} {value!r}: an RMS vertical gust velocity must be in [0, {SIGMA_W_MAX:g}] m/s "
                         "(0 still air, 0.5 light, 3 moderate, 7 severe)")
    return float(value)


def check_repeats(value: int, where: str = "--repeats") -> int:
    if value < 1:
        raise ValueError(f"{where} {value}: must be at least 1")
    if value > REPEATS_MAX:
        raise ValueError(f"{where} {value}: at most {REPEATS_MAX} maneuvers in one log (this one would be about "
                         f"{value * _MB_PER_MANEUVER / 1e3:.3g} GB on disk, {value * _MEM_MB_PER_MANEUVER / 1e3:.3g} "
                         f"GB of memory and {value * _S_PER_MANEUVER / 60:.3g} minutes); "
                         "write several logs with a campaign file instead")
    return value


def check_relative(name: str, where: str) -> None:
    """A relative path without ``..`` (POSIX or Windows spelling), before any ``--out`` is known."""
    if not name or PurePosixPath(name).is_absolute() or PureWindowsPath(name).is_absolute() \
            or PureWindowsPath(name).drive or ".." in PurePosixPath(name.replace("\\", "/")).parts:
        raise ValueError(f"{where} = {name!r}: must be a relative path inside --out (no '..', not absolute)")


def confined(out: Path, name: str, where: str) -> Path:
    """``out / name`` for a relative ``name`` that stays inside ``out``; otherwise a ValueError.

    Absolute paths (POSIX or Windows), ``..`` components and names that resolve outside
    ``out`` through a symbolic link are refused, so a campaign file cannot write elsewhere.
    """
    check_relative(name, where)
    path = out / name
    root = out.resolve()
    if not path.resolve().is_relative_to(root):
        raise ValueError(f"{where} = {name!r}: resolves outside --out ({root})")
    return path
