"""The error every input check raises: which file, which field, what was expected."""

from __future__ import annotations


class ScenarioError(ValueError):
    """Input that cannot be used: ``source`` (file), ``field`` (path or row inside it), ``message``."""

    def __init__(self, source: str, field: str, message: str) -> None:
        super().__init__(f"{source}: {field}: {message}" if field else f"{source}: {message}")
        self.source = source
        self.field = field
        self.message = message
