"""The one error type for bad user input: it names the file and the field so a user can fix it at once."""

from __future__ import annotations

from pathlib import Path


class InputError(ValueError):
    """Bad input that a user can fix: ``str(err)`` reads ``FILE: FIELD: what is wrong``.

    ``field`` is a dotted path into the input (``results.objects[3].extent``); ``path`` the file it came from.
    Readers that catch an InputError raised deeper down re-raise it with ``with_context`` so that the message
    gains the file name and the full field path without losing the original reason.
    """

    def __init__(self, message: str, *, field: str | None = None, path: str | Path | None = None):
        self.message = message
        self.field = field
        self.path = None if path is None else Path(path)
        super().__init__(str(self))

    def __str__(self) -> str:
        parts = [str(self.path)] if self.path is not None else []
        if self.field:
            parts.append(self.field)
        parts.append(self.message)
        return ": ".join(parts)

    def with_context(self, *, path: str | Path | None = None, prefix: str | None = None) -> "InputError":
        """A copy with the file set (if not set already) and ``prefix`` put before the field path."""
        field = self.field
        if prefix:
            field = f"{prefix}.{field}" if field else prefix
        return InputError(self.message, field=field, path=self.path if self.path is not None else path)
