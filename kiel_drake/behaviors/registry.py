"""The registry: every behaviour of kiel_drake, in the order the report presents them.

The command line, the demo and the evaluation read names, report sections, entry points,
options and targets from here (:class:`~kiel_drake.behaviors.description.Behaviour`).
"""

from __future__ import annotations

from kiel_drake.behaviors import arrange, boundary, fridge, pick_place, spanner
from kiel_drake.behaviors.description import Behaviour

__all__ = ["BEHAVIOURS", "UnknownBehaviourError", "get", "names"]

#: All behaviours, in the order of the report (the station's first loop, then chapters 1–4).
BEHAVIOURS: tuple[Behaviour, ...] = (
    pick_place.BEHAVIOUR,
    arrange.BEHAVIOUR,
    boundary.BEHAVIOUR,
    spanner.BEHAVIOUR,
    fridge.BEHAVIOUR,
)


class UnknownBehaviourError(ValueError):
    """A behaviour name the registry does not know."""


def names() -> list[str]:
    """The command-line names of all behaviours."""
    return [b.name for b in BEHAVIOURS]


def get(name: str) -> Behaviour:
    """The behaviour called ``name`` (``pick-place`` or ``pick_place``); an
    :class:`UnknownBehaviourError` listing the known ones otherwise."""
    for behaviour in BEHAVIOURS:
        if name in (behaviour.name, behaviour.key):
            return behaviour
    raise UnknownBehaviourError(f"unknown behaviour '{name}' (known: {', '.join(names())})")
