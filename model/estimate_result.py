"""``Estimate``: the immutable result of one output-error fit (``model.estimate``).

Its own module because everything downstream reads it (the pipeline's rows and reports, the
diagnosis's searches) while only the estimator builds it: a reader of the result need not read the
fit, and the fit's module stays the algorithm.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
import numpy.typing as npt

from .derived import Derived
from .response import OUTPUTS


@dataclass(frozen=True, kw_only=True, eq=False)
class Estimate:
    """An immutable identification result.

    ``params`` holds the free parameters' estimates; ``std`` the conventional Cramer-Rao
    standard deviations and ``std_corrected`` those corrected for coloured residuals;
    ``outputs`` the outputs fitted (alpha, q, and nz where the data carried it and the estimator
    was asked for it); ``residuals`` is (alpha and q, frequency) and ``nz_residuals`` nz's (None
    when nz was not fitted), so that what reads two outputs reads them unchanged; ``noise_psd``
    each fitted output's noise density (in the order of ``outputs``; [rad^2 s^2], [rad^2],
    [m^2/s^2]) that weighted it; ``fit_percent`` is 100 (1 - |v| / |Y|) per fitted output;
    ``cifer_cost`` CIFER's coherence-weighted magnitude/phase cost averaged over the outputs and
    ``cifer_cost_outputs`` that of each output (alpha/de, q/de; J <= 100 is a good fit,
    ``model.fit_quality``); ``whiteness`` each output's whiteness test of the residuals
    (``{"Q", "dof", "p", "lines"}``; empty for a fit to a measured frequency response, whose
    smoothed spectra correlate neighbouring lines by construction); ``wrong_sign`` the free
    parameters whose sign a conventional aircraft cannot have, one line each; ``adequacy`` each
    output's residual against the noise the data hold (``model.fit_quality.adequacy``; empty where not
    tested), ``inadequate`` the outputs where the model misses more than noise;
    ``predicted`` what the geometry predicts for a free parameter that has such a prior (CLq:
    ``Aircraft.predicted_CLq``), to show beside the fitted value; ``derived`` the dimensional
    derivatives and short period at the fit's flight condition (``model.derived``), filled by the
    estimator (None for an Estimate built by hand).
    """

    model: str
    params: Mapping[str, float]
    covariance: npt.NDArray[np.float64]
    covariance_corrected: npt.NDArray[np.float64]
    std: Mapping[str, float]
    std_corrected: Mapping[str, float]
    cost: float
    residuals: npt.NDArray[np.complex128]
    omega: npt.NDArray[np.float64]
    noise_psd: tuple[float, ...]
    fit_percent: Mapping[str, float]
    cifer_cost: float
    iterations: int
    converged: bool
    message: str
    on_bound: tuple[str, ...]
    settings: Mapping[str, Any] = field(default_factory=dict)
    predicted: Mapping[str, float] = field(default_factory=dict)
    at_limit: tuple[str, ...] = ()
    derived: Derived | None = None
    cifer_cost_outputs: Mapping[str, float] = field(default_factory=dict)
    whiteness: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    wrong_sign: tuple[str, ...] = ()
    outputs: tuple[str, ...] = OUTPUTS
    nz_residuals: npt.NDArray[np.complex128] | None = None
    adequacy: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    @property
    def inadequate(self) -> tuple[str, ...]:
        """The outputs whose residual is significantly above the noise (``adequacy``): the model misses
        something these data hold, and the error bars, which assume it does not, do not hold."""
        return tuple(o for o, a in self.adequacy.items() if not a["adequate"])

    def __repr__(self) -> str:  # the values with their corrected std, not the arrays
        vals = ", ".join(f"{k}={v:.4g}±{self.std_corrected[k]:.2g}" for k, v in self.params.items())
        flags = "" if self.converged else ", NOT converged"
        flags += f", on a bound: {', '.join(self.on_bound)}" if self.on_bound else ""
        flags += f", at a physical limit: {', '.join(self.at_limit)}" if self.at_limit else ""
        return f"Estimate({self.model}: {vals}; {self.omega.size} frequencies{flags})"

    def __post_init__(self) -> None:
        for name in ("params", "std", "std_corrected", "fit_percent", "settings", "predicted", "cifer_cost_outputs"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))
        for name in ("whiteness", "adequacy"):
            object.__setattr__(self, name, MappingProxyType({k: MappingProxyType(dict(v))
                                                             for k, v in getattr(self, name).items()}))
        object.__setattr__(self, "wrong_sign", tuple(self.wrong_sign))
        object.__setattr__(self, "outputs", tuple(self.outputs))
        for name in ("covariance", "covariance_corrected", "residuals", "omega", "nz_residuals"):
            if getattr(self, name) is None:
                continue
            arr = np.array(getattr(self, name))
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def free(self) -> tuple[str, ...]:
        return tuple(self.params)

    def param_dict(self, name: str) -> dict[str, float]:
        """One parameter's value, std, corrected std and, where the geometry gives one, ``predicted``."""
        out = {"value": self.params[name], "std": self.std[name], "std_corrected": self.std_corrected[name]}
        if name in self.predicted:
            out["predicted"] = self.predicted[name]
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no arrays)."""
        return {
            "model": self.model,
            "params": {k: self.param_dict(k) for k in self.params},
            "cost": self.cost, "converged": self.converged, "iterations": self.iterations,
            "message": self.message, "fit_percent": dict(self.fit_percent), "cifer_cost": self.cifer_cost,
            "on_bound": list(self.on_bound), "at_limit": list(self.at_limit), "settings": dict(self.settings),
            "derived": self.derived.to_dict() if self.derived is not None else None,
            "cifer_cost_outputs": dict(self.cifer_cost_outputs),
            "whiteness": {k: dict(v) for k, v in self.whiteness.items()}, "wrong_sign": list(self.wrong_sign),
            "adequacy": {k: {**v, "adequate": bool(v["adequate"])} for k, v in self.adequacy.items()},
            "outputs": list(self.outputs), "noise_psd": dict(zip(self.outputs, self.noise_psd)),
        }

