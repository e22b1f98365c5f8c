"""Where the ``kiel_drake`` Drake package (``models/``) lives, from a checkout or a wheel.

The wheel ships ``models/`` as the sub-package ``kiel_drake.models`` (see ``pyproject.toml``);
in a source checkout the folder sits beside the ``kiel_drake`` package. Either way the models
are found through ``package://kiel_drake/...`` once :func:`add_package` has run on a parser.
"""

from __future__ import annotations

import importlib.resources
from functools import cache
from pathlib import Path

from pydrake.multibody.parsing import Parser

__all__ = ["models_dir", "add_package", "resolve"]

PACKAGE_NAME = "kiel_drake"


@cache
def models_dir() -> Path:
    """The folder holding ``package.xml`` of the ``kiel_drake`` model package."""
    checkout = Path(__file__).resolve().parents[2] / "models"
    if (checkout / "package.xml").is_file():
        return checkout
    try:
        installed = Path(str(importlib.resources.files("kiel_drake.models")))
    except ModuleNotFoundError:
        installed = None
    if installed is not None and (installed / "package.xml").is_file():
        return installed
    raise FileNotFoundError(
        "the kiel_drake model package (models/package.xml) is neither in the checkout nor "
        "installed with the wheel"
    )


def add_package(parser: Parser) -> None:
    """Register the ``kiel_drake`` package with ``parser``'s package map (idempotent)."""
    package_map = parser.package_map()
    if not package_map.Contains(PACKAGE_NAME):
        package_map.Add(PACKAGE_NAME, str(models_dir()))


def resolve(url: str) -> Path:
    """Filesystem path of a ``package://kiel_drake/...`` URL."""
    prefix = f"package://{PACKAGE_NAME}/"
    if not url.startswith(prefix):
        raise ValueError(f"expected a URL starting with {prefix!r}, got {url!r}")
    return models_dir() / url[len(prefix):]
