"""Options shared by several commands: the aircraft, the settings file and the topic map."""

from __future__ import annotations

import argparse

from indicial.model import Aircraft

from ..settings import Settings, SettingsError
from ..topic_map import load_topic_map
from .errors import UsageError

DEFAULT_AIRCRAFT = "paper-table3"


def add_aircraft(p: argparse.ArgumentParser, help: str = "preset name or TOML file (default paper-table3)") -> None:
    p.add_argument("--aircraft", default=None, help=help)


def add_topic_map(p: argparse.ArgumentParser) -> None:
    p.add_argument("--topic-map", metavar="FILE.toml",
                   help="where an MCAP recording keeps channels the presets do not know ([q] topic/field/scale ...)")


def add_settings(p: argparse.ArgumentParser) -> None:
    p.add_argument("--settings", metavar="FILE.toml",
                   help="options of detection, records, band, estimator, ensemble and diagnose (see pipeline.settings)")
    # With the settings: every command that reads them fits the same model (identify, ensemble, diagnose).
    p.add_argument("--with", dest="with_effects", action="append", metavar="EFFECT", default=None,
                   help="fit the base model plus this effect's terms (repeatable; e.g. --with CLq --with input_delay)")


def aircraft(args: argparse.Namespace) -> Aircraft:
    return Aircraft.load(args.aircraft or DEFAULT_AIRCRAFT)


def settings(args: argparse.Namespace) -> Settings:
    """The settings file's tree (or the defaults), with ``--topic-map`` on top of it."""
    try:
        s = Settings.from_toml(args.settings) if getattr(args, "settings", None) else Settings()
    except SettingsError as exc:
        raise UsageError(str(exc)) from None
    if getattr(args, "with_effects", None):
        try:
            s = s.with_effects(tuple(args.with_effects))
        except SettingsError as exc:
            raise UsageError(str(exc)) from None
    if getattr(args, "topic_map", None):
        try:
            s = s.with_topic_map(load_topic_map(args.topic_map))
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    return s
