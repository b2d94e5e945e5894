"""UTC time tags for the exports: epoch + offset with exact arithmetic (12 decimals).

Times are handled as whole seconds of ``numpy.datetime64`` plus an exact
``fractions.Fraction`` of a second, so adding a float offset [s] to an ISO-8601 epoch and
formatting it with 12 decimals (1 ps) loses nothing beyond that rounding: a chaser at
8 km/s moves 4e-9 m in 0.5 ps. Leap seconds are not represented (as in ``datetime64``): an
interval spanning one is off by that second.
"""

from __future__ import annotations

import re
from fractions import Fraction

import numpy as np

from guidance.io.export.errors import ExportFormatError

#: Decimal places of the seconds written in CCSDS time tags.
TIME_DIGITS = 12

_TIME_RE = re.compile(r"^(\d{4}-\d{2}-\d{2}T\d{2}:\d{2}:\d{2})(\.\d*)?(Z)?$")


def parse_utc(text: str, what: str = "time") -> Fraction:
    """Seconds since 1970-01-01T00:00:00 (no leap seconds) of ``YYYY-MM-DDThh:mm:ss[.f][Z]``.

    Exact (a ``Fraction``). Raises ``ExportFormatError`` on any other form.
    """
    m = _TIME_RE.match(text.strip())
    if m is None:
        raise ExportFormatError(
            f"{what} = {text!r} is not a UTC time of the form YYYY-MM-DDThh:mm:ss[.d...][Z]"
        )
    try:
        whole = int(np.datetime64(m.group(1), "s").astype(np.int64))
    except ValueError as exc:
        raise ExportFormatError(f"{what} = {text!r} is not a valid date and time") from exc
    if np.datetime_as_string(np.datetime64(whole, "s"), unit="s") != m.group(1):
        raise ExportFormatError(f"{what} = {text!r} is not a valid date and time")
    frac = m.group(2) or "."
    digits = frac[1:]
    return Fraction(whole) + (Fraction(int(digits), 10 ** len(digits)) if digits else 0)


def format_utc(seconds: Fraction, digits: int = TIME_DIGITS) -> str:
    """``YYYY-MM-DDThh:mm:ss.d...`` (``digits`` decimals, no ``Z``) of :func:`parse_utc` seconds."""
    q = round(seconds * 10**digits)
    whole, frac = divmod(q, 10**digits)
    stamp = np.datetime_as_string(np.datetime64(int(whole), "s"), unit="s")
    return f"{stamp}.{frac:0{digits}d}" if digits > 0 else stamp


def offset_utc(epoch_utc: str, t_s: float, digits: int = TIME_DIGITS) -> str:
    """The time ``t_s`` [s] after ``epoch_utc``, formatted by :func:`format_utc`."""
    return format_utc(parse_utc(epoch_utc, "epoch_utc") + Fraction(float(t_s)), digits)
