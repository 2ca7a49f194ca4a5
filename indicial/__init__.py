"""indicial: longitudinal aerodynamic parameters with honest error bars from flight logs.

The rooms install under this one namespace: ``indicial.ingest`` (logs in),
``indicial.model`` (physics and statistics), ``indicial.synth`` (synthetic flights written
as real logs) and ``indicial.pipeline`` (the work a user asks for, and the CLI).
"""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("indicial")
except _metadata.PackageNotFoundError:  # running from a checkout that was never installed
    __version__ = "0+unknown"

__all__ = ["__version__"]
