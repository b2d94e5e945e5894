"""The exception raised when a file being read is not in the expected format."""

from __future__ import annotations

from dynamics.errors import ArpoError

__all__ = ["ExportFormatError"]


class ExportFormatError(ArpoError, ValueError):
    """A file read by :mod:`guidance.io.export` is malformed or not of the expected kind.

    The message names the file, the line or key at fault, what was found and what the
    format requires.
    """
