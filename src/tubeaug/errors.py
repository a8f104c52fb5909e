"""The project's one user-facing error type.

Every validation failure raises :class:`ConfigError` naming the offending field (or input) and the
reason, before any work starts; the CLI prints its message and exits non-zero without a traceback.
"""

from __future__ import annotations


class ConfigError(Exception):
    """Invalid configuration value or input, with a message naming the field and the reason.

    Deliberately not a ValueError: the command-line parser would catch and reformat those,
    while this error must reach the CLI's handler and print as one line.
    """

    def __init__(self, field: str, reason: str) -> None:
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


def require(condition: bool, field: str, reason: str) -> None:
    """Raise :class:`ConfigError` for ``field`` with ``reason`` unless ``condition`` holds."""
    if not condition:
        raise ConfigError(field, reason)
