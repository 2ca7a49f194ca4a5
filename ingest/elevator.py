"""How the elevator is rigged: what turns a logged servo output into a deflection.

Reading canonical channels needs it (a log knows PWM or a normalised command, never the
throw of the surface), and so do the writers in ``indicial.synth``, which go the other way.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, kw_only=True)
class ElevatorSetup:
    """How a normalised elevator command maps to a physical deflection.

    Parameters
    ----------
    throw_rad : float
        Deflection at full travel (normalised command 1) [rad], > 0.
    sign : {+1, -1}
        +1 when a positive normalised command (ArduPilot convention: servo towards MAX
        unless reversed) moves the trailing edge down, the aerodynamic positive.
    """

    throw_rad: float
    sign: int = 1

    def __post_init__(self) -> None:
        if not (self.throw_rad > 0 and np.isfinite(self.throw_rad)):
            raise ValueError(f"{self.throw_rad=} must be a positive finite angle [rad]")
        if self.sign not in (1, -1):
            raise ValueError(f"{self.sign=} must be +1 or -1")


@dataclass(frozen=True, kw_only=True)
class ServoSetup:
    """The elevator servo as the autopilot parameters describe it.

    Parameters
    ----------
    channel : int
        Servo output number, 1-based (ArduPilot ``SERVOn``; PX4 control surface index + 1).
    pwm_min, pwm_trim, pwm_max : int
        PWM limits and trim [us].
    reversed : bool
        ArduPilot ``SERVOn_REVERSED``.
    elevator : ElevatorSetup
        Throw and sign of the surface.
    """

    channel: int = 2
    pwm_min: int = 1100
    pwm_trim: int = 1500
    pwm_max: int = 1900
    reversed: bool = False
    elevator: ElevatorSetup = field(default_factory=lambda: ElevatorSetup(throw_rad=np.deg2rad(25.0)))

    def __post_init__(self) -> None:
        if not (self.pwm_min < self.pwm_trim < self.pwm_max):
            raise ValueError(f"need {self.pwm_min=} < {self.pwm_trim=} < {self.pwm_max=}")
        if self.channel < 1:
            raise ValueError(f"{self.channel=} is 1-based")

    def command_from_de(self, de_rad: np.ndarray) -> np.ndarray:
        """Normalised command in [-1, 1] (before SERVOn_REVERSED) for a deflection [rad]."""
        return np.clip(self.elevator.sign * np.asarray(de_rad) / self.elevator.throw_rad, -1.0, 1.0)

    def pwm_from_command(self, cmd: np.ndarray) -> np.ndarray:
        """ArduPilot's piecewise map: TRIM..MAX for cmd > 0, MIN..TRIM for cmd < 0 [us]."""
        c = -np.asarray(cmd) if self.reversed else np.asarray(cmd)
        return np.where(c >= 0, self.pwm_trim + c * (self.pwm_max - self.pwm_trim),
                        self.pwm_trim + c * (self.pwm_trim - self.pwm_min))

    def command_from_pwm(self, pwm: np.ndarray) -> np.ndarray:
        """Inverse of ``pwm_from_command``, including SERVOn_REVERSED."""
        p = np.asarray(pwm, dtype=float)
        c = np.where(p >= self.pwm_trim, (p - self.pwm_trim) / (self.pwm_max - self.pwm_trim),
                     (p - self.pwm_trim) / (self.pwm_trim - self.pwm_min))
        return -c if self.reversed else c

    def de_from_command(self, cmd: np.ndarray) -> np.ndarray:
        """Deflection [rad, trailing edge down positive] from a normalised command."""
        return self.elevator.sign * np.asarray(cmd, dtype=float) * self.elevator.throw_rad
