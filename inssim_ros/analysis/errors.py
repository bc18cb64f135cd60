"""The analysis programs' one error for a user's input (numpy-free): the report, the evaluation and the filter
raise it with a message that names the file (and the line and column, or the field), and their programs print it
as one line with exit status 2."""

from __future__ import annotations


class ReportInputError(Exception):
    """An input the report, the evaluation or the filter cannot use; the message names the file."""
