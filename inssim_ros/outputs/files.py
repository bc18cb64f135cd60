"""The text files of one output folder, opened and closed together."""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import TextIO


class OutputFiles:
    """Text files in ``directory`` (UTF-8, ``\\n`` line ends), all closed when the ``with`` block ends.

    The folder is a scratch folder (:class:`inssim_ros.scratch.Scratch`): it becomes the output only once
    complete, so the files carry their final names.
    """

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self._open: list[TextIO] = []
        self.names: list[str] = []

    def __enter__(self) -> OutputFiles:
        return self

    def open_text(self, name: str) -> TextIO:
        """A new text file ``directory/name``."""
        handle = (self.directory / name).open("x", encoding="utf-8", newline="\n")
        self._open.append(handle)
        self.names.append(name)
        return handle

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        failure = None
        for handle in self._open:
            try:
                handle.close()  # flushes: a full disk shows here
            except OSError as error:
                failure = failure or error
        if failure is not None and exc_type is None:
            raise failure
