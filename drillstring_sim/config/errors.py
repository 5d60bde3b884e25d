"""The error of an invalid configuration, with every problem found (one message each)."""

from __future__ import annotations


class ConfigError(ValueError):
    """An invalid configuration. ``errors`` holds one message per problem found."""

    def __init__(self, message: str, errors: list[str] | None = None) -> None:
        super().__init__(message)
        self.errors: list[str] = list(errors) if errors else [message]


def config_error(errors: list[str], prefix: str = "") -> ConfigError:
    """One ConfigError for ``errors``: the message itself when there is one, else a count and
    one indented line per message; ``prefix`` names where they come from (file, overrides)."""
    if len(errors) == 1:
        return ConfigError(prefix + errors[0], errors)
    lines = "\n  ".join(errors)
    return ConfigError(f"{prefix}{len(errors)} configuration errors:\n  {lines}", errors)
