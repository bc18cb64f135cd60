"""Output files that appear complete or not at all."""

from __future__ import annotations

import os
from pathlib import Path
from types import TracebackType
from typing import TextIO


class AtomicOutputFiles:
    """A set of files in ``directory``, written under temporary names and renamed into
    place when the ``with`` block ends normally; removed if it does not.

    A file appears only complete. If a rename itself fails, the files renamed
    before it stay (each complete) and the remaining temporaries are removed.
    """

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self._open: list[tuple[TextIO, Path, Path]] = []

    def __enter__(self) -> AtomicOutputFiles:
        self.directory.mkdir(parents=True, exist_ok=True)
        return self

    def open_text(self, name: str) -> TextIO:
        """A text file that becomes ``directory/name`` on success."""
        final = self.directory / name
        temporary = self.directory / f".{name}.partial"
        handle = temporary.open("w", encoding="utf-8", newline="\n")
        self._open.append((handle, temporary, final))
        return handle

    @property
    def paths(self) -> list[Path]:
        """Final paths of the files, in the order they were opened."""
        return [final for _, _, final in self._open]

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        for handle, _, _ in self._open:
            handle.close()
        try:
            if exc_type is None:
                for _, temporary, final in self._open:
                    os.replace(temporary, final)
        finally:
            for _, temporary, _ in self._open:
                temporary.unlink(missing_ok=True)
