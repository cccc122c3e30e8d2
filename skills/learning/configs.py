"""Nested dataclass configs given as mappings (a YAML file, a training summary read back)."""

from __future__ import annotations

from collections.abc import Mapping


def coerce_nested(config: object, fields: Mapping[str, type]) -> None:
    """Replace each of ``config``'s ``fields`` that holds a dict by the config class built from it.

    For a frozen dataclass's ``__post_init__``: ``SlapTrainConfig(interaction_fit={"epochs": 60})``
    then holds a `FitConfig`, validated by that class as if it had been given directly.
    """
    for name, cls in fields.items():
        value = getattr(config, name)
        if isinstance(value, dict):
            object.__setattr__(config, name, cls(**value))
