"""Mechanism descriptions: the 3-PRS of the paper and two more, by name or file.

``load("prs3")`` (also ``"sprint-z3"``, ``"3-prs"``), ``load("rps3")``
(``"3-rps"``), ``load("tricept")``, ``load("exechon")`` (``"2-upr-spr"``), or ``load("path/to/file.toml")``.
"""

from __future__ import annotations

import os
import tomllib
from functools import cache
from importlib import resources
from pathlib import Path

from parakin.mechanisms.spec import (
    DescriptionError,
    MechanismSpec,
    load_description,
    parse_description,
)

__all__ = ["BUILTIN", "ALIASES", "load", "DescriptionError", "MechanismSpec", "parse_description",
           "load_description"]

BUILTIN = ("prs3", "rps3", "tricept", "delta", "exechon")
ALIASES = {"sprint-z3": "prs3", "3-prs": "prs3", "3prs": "prs3", "3-rps": "rps3", "3rps": "rps3",
           "tricept": "tricept", "3-ups-up": "tricept", "delta": "delta", "clavel": "delta",
           "exechon": "exechon", "2-upr-spr": "exechon"}


def load(name_or_path: str | os.PathLike) -> MechanismSpec:
    """A built-in description by name (or alias), or a description file.

    Parameters
    ----------
    name_or_path : str or path
        ``'prs3'`` (aliases ``'sprint-z3'``, ``'3-prs'``), ``'rps3'``, ``'tricept'``,
        or the path of a ``.toml`` description file.

    Returns
    -------
    MechanismSpec

    Raises
    ------
    DescriptionError
        An unknown name, or a file that cannot be read or is not a valid description.
    """
    key = str(name_or_path)
    key = ALIASES.get(key.lower(), key)
    if key in BUILTIN:
        return _builtin(key)
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return load_description(path)
    raise DescriptionError(
        f"unknown mechanism {name_or_path!r}: use one of {', '.join(BUILTIN)} (aliases "
        f"{', '.join(sorted(ALIASES))}) or a description file (.toml)"
    )


@cache
def _builtin(key: str) -> MechanismSpec:
    """A packaged description, parsed once per process (a MechanismSpec is immutable)."""
    text = resources.files(__name__).joinpath(f"{key}.toml").read_text(encoding="utf-8")
    return parse_description(tomllib.loads(text), f"{key}.toml", text)
