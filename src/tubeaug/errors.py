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


def one_line(exc: BaseException, limit: int = 200) -> str:
    """A third-party exception's text as one line for a ConfigError's reason: its type, then its
    message with every run of whitespace (newlines too) made one space, cut at ``limit``
    characters; the type alone when the message is empty."""
    text = " ".join(str(exc).split())
    if len(text) > limit:
        text = text[: limit - 3].rstrip() + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
