"""Sending a scenario to another process: as its schema and its YAML text.

Drake's typed objects inside a scenario (``ModelDirective``, ``CameraConfig``) do not
pickle, so a scenario crosses process boundaries (to Ray workers) as the text that
``yaml_dump_typed`` writes and ``yaml_load_typed`` reads back into the same schema. The
text also fingerprints the scenario (its SHA-256) for results files.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

__all__ = ["ShippedScenario", "ship", "unship"]


@dataclass(frozen=True)
class ShippedScenario:
    """A picklable scenario: its dataclass (pickled by reference) and its YAML text."""

    schema: type
    text: str

    @property
    def fingerprint(self) -> str:
        """SHA-256 of the scenario's text: equal scenarios, equal fingerprints."""
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()


def ship(scenario: Any) -> ShippedScenario:
    """Pack ``scenario`` (a scenario dataclass, or ``None``) for another process."""
    if scenario is None:
        return ShippedScenario(type(None), "")
    return ShippedScenario(type(scenario), yaml_dump_typed(scenario))


def unship(shipped: ShippedScenario) -> Any:
    """The scenario packed by :func:`ship`."""
    if shipped.schema is type(None):
        return None
    return yaml_load_typed(schema=shipped.schema, data=shipped.text)
