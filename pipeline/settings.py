"""One settings object for everything that shapes a result, hashed whole to key stored results.

Every choice between a log and its statistics lives here, in nested frozen tables
(detection, records, band, estimator, ensemble, diagnose, topic map), with the defaults the
tool has always used: ``[detection]`` is ``ingest.signals.DetectionOptions``, ``[estimator]``
``pipeline.settings_estimator``, the others ``pipeline.settings_tables``; this module is the tree.
``Settings.digest(aircraft)`` hashes all of it together with the aircraft and the tool version:
the batch runner keys its finished parts by that digest, so a rerun after changing *any* option
recomputes instead of reusing stale parts.

``Settings.from_toml(path)`` reads the same tree from a file (``--settings FILE.toml``)::

    [band]
    max_hz = 2.0

    [estimator]
    models = ["unsteady"]
    tol = 1e-9

    [estimator.bounds]
    tau_de = [0.0, 0.2]     # merged into the default table

    [detection]
    activity_k = 6.0

    [hand]
    force = true            # keep maneuvers that fail vetting, their reasons as warnings

    [topic_map.q]
    topic = "/my_robot/imu"
    field = "angular_velocity.y"
    scale = -1.0
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from indicial.ingest.signals import DetectionOptions
from indicial.model import EFFECTS, Aircraft
from indicial.model.response import PARAMETERS, PHUGOID_OUTPUTS

from indicial import __version__

from .settings_estimator import EstimatorOptions, ModelName
from .settings_file import SettingsError, read_settings, settings_toml
from .settings_tables import BandOptions, DiagnoseOptions, EnsembleOptions, HandOptions, RecordOptions, WindowItem
from .topic_map import TopicMapItems

TOOL_VERSION = __version__


class SettingsLogError(SettingsError):
    """A setting that one log cannot honour (a hand window outside it, a band above its Nyquist
    frequency): a usage error, one line naming the log, the option and what is allowed."""


@dataclass(frozen=True, kw_only=True)
class Settings:
    """Every option from a log to its statistics; hashed whole into every result's provenance.

    Parameters
    ----------
    detection : ingest.signals.DetectionOptions
        Maneuver detection thresholds.
    records : RecordOptions
        Resampling and analysis records.
    band : BandOptions
        Frequency band of each maneuver.
    estimator : EstimatorOptions
        Models, free parameters and the fit.
    ensemble : EnsembleOptions
        Ensemble statistics.
    diagnose : DiagnoseOptions
        The discrepancy workflow.
    hand : HandOptions
        Windows by hand and ``force``.
    topic_map : tuple
        Where an MCAP recording keeps channels the presets do not know, as sorted
        ``(canonical, ((key, value), ...))`` pairs (``pipeline.topic_map.load_topic_map``).
    """

    detection: DetectionOptions = field(default_factory=DetectionOptions)
    records: RecordOptions = field(default_factory=RecordOptions)
    band: BandOptions = field(default_factory=BandOptions)
    estimator: EstimatorOptions = field(default_factory=EstimatorOptions)
    ensemble: EnsembleOptions = field(default_factory=EnsembleOptions)
    diagnose: DiagnoseOptions = field(default_factory=DiagnoseOptions)
    hand: HandOptions = field(default_factory=HandOptions)
    topic_map: TopicMapItems = ()

    def __repr__(self) -> str:  # what differs from the defaults, not the whole tree
        changed = []
        for table in fields(self):
            if table.name == "topic_map":
                continue
            mine, default = getattr(self, table.name), getattr(Settings(), table.name)
            for f in fields(mine):
                v, d = getattr(mine, f.name), getattr(default, f.name)
                if f.name == "bounds":
                    changed += [f"{table.name}.bounds.{k}={b}" for k, b in v if dict(d)[k] != b]
                elif v != d:
                    changed.append(f"{table.name}.{f.name}={v!r}")
        if self.topic_map:
            changed.append(f"topic_map={', '.join(name for name, _ in self.topic_map)}")
        return f"Settings({', '.join(changed) or 'defaults'})"

    @property
    def topic_map_dict(self) -> dict[str, dict[str, Any]]:
        return {name: dict(items) for name, items in self.topic_map}

    @classmethod
    def from_toml(cls, path: str | Path) -> Settings:
        """Read a settings file; unknown keys and wrong types raise SettingsError naming file and key."""
        return read_settings(cls, Path(path))

    def to_toml(self) -> str:
        """This tree as TOML text that ``from_toml`` reads back to an equal object."""
        return settings_toml(self)

    def to_dict(self) -> dict[str, Any]:
        """Every option, nested (JSON-ready)."""
        return json.loads(json.dumps(asdict(self), default=str))

    def with_models(self, models: tuple[ModelName, ...]) -> Settings:
        return replace(self, estimator=replace(self.estimator, models=models))

    def with_effects(self, names: tuple[str, ...]) -> Settings:
        """The estimator's free parameters plus those of effects ``names`` (``--with EFFECT``).

        They join ``estimator.free``, so the hash, the JSON, the Parquet rows and the
        ensemble's statistics all carry them; an effect already free adds nothing.
        """
        unknown = [n for n in names if n not in EFFECTS]
        if unknown:
            raise SettingsError(f"--with {unknown[0]}: unknown effect; effects are {', '.join(EFFECTS)}")
        free = list(self.estimator.free)
        for n in names:
            free += [p for p in EFFECTS[n].params if p not in free]
        outputs = self.estimator.outputs
        if "phugoid" in names:  # the 4-state model predicts the speed and the attitude: fit them too
            outputs = (*outputs, *(o for o in PHUGOID_OUTPUTS if o not in outputs))
        return replace(self, estimator=replace(self.estimator, free=tuple(free), outputs=outputs))

    def with_free(self, names: tuple[str, ...]) -> Settings:
        """These parameters free instead of the settings' (``--free``); unknown names list the allowed."""
        unknown = [n for n in names if n not in PARAMETERS]
        if unknown or not names:
            raise SettingsError(f"--free {','.join(names)}: unknown parameter {unknown[0] if unknown else '(none)'}; "
                                f"allowed: {', '.join(PARAMETERS)}")
        return replace(self, estimator=replace(self.estimator, free=tuple(dict.fromkeys(names))))

    def with_fixed(self, values: dict[str, float]) -> Settings:
        """Parameters held at values (``--fix NAME=VALUE``): taken out of ``free`` and fixed."""
        free = tuple(p for p in self.estimator.free if p not in values)
        if not free:
            raise SettingsError(f"--fix {','.join(values)}: nothing would be left free; "
                                f"free at least one of {', '.join(self.estimator.free)}")
        fixed = {**dict(self.estimator.fixed), **values}
        return replace(self, estimator=replace(self.estimator, free=free, fixed=tuple(fixed.items())))

    def with_band(self, band_hz: tuple[float, float] | None) -> Settings:
        """A fixed band [Hz] for every maneuver (``--band LO:HI``)."""
        return replace(self, band=replace(self.band, fixed_hz=band_hz))

    def with_hand(self, windows: tuple[WindowItem, ...] | None = None, force: bool | None = None) -> Settings:
        """Hand windows and/or ``force`` on top of the settings'."""
        h = self.hand
        return replace(self, hand=HandOptions(windows=h.windows if windows is None else windows,
                                              force=h.force if force is None else force))

    def with_keep_flagged(self, keep: bool) -> Settings:
        return replace(self, ensemble=replace(self.ensemble, keep_flagged=keep))

    def with_topic_map(self, topic_map: TopicMapItems) -> Settings:
        return replace(self, topic_map=topic_map)

    def digest(self, aircraft: Aircraft) -> str:
        """Hash of all these settings, the aircraft and the tool version (provenance and resume key)."""
        doc = {"settings": self.to_dict(), "aircraft": aircraft.to_dict(), "version": TOOL_VERSION}
        return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:16]
