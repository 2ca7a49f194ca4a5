"""The paper's four parameters in words: what each means physically, with its unit.

Shown by ``indicial identify --help`` and in the ensemble report; plain strings, so that ``--help``
imports nothing heavy. The coefficients are the model's (``model.response.PARAMETERS``): lift and
moment coefficients per radian, pitch rate made dimensionless as q c/(2U).
"""

from __future__ import annotations

from typing import Final

__all__ = ["GLOSSARY", "glossary_text"]

#: parameter -> (unit, what it is, physically)
GLOSSARY: Final = {
    "CLa_t": ("per rad", "the horizontal tail's lift-curve slope: the tail's lift coefficient per radian of "
                         "angle of attack it sees; with the downwash it sets how strongly the tail restores alpha"),
    "Cmq": ("per rad", "pitch damping: pitching-moment coefficient per unit of dimensionless pitch rate q c/(2U); "
                       "negative, a moment that opposes the rotation"),
    "Cmde": ("per rad", "elevator control power: pitching-moment coefficient per radian of elevator (trailing edge "
                        "down positive); negative for a tail behind the centre of gravity"),
    "CLde": ("per rad", "elevator lift effectiveness: lift coefficient per radian of elevator; positive, trailing "
                        "edge down adds lift at the tail"),
}


def glossary_text(indent: str = "  ", width: int = 100) -> str:
    """One entry per parameter ("CLa_t [per rad]: ..."), wrapped at ``width`` characters."""
    import textwrap

    return "\n".join(textwrap.fill(f"{k} [{unit}]: {what}", width, initial_indent=indent,
                                   subsequent_indent=indent + "    ") for k, (unit, what) in GLOSSARY.items())
