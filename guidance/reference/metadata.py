"""Descriptive data carried with a reference trajectory and written to every export: the
scenario, the chaser and target names, and the UTC epoch of ``t = 0`` (ISO-8601,
normalised to end in ``Z``; the CCSDS exports need it, their time tags being absolute)."""

from __future__ import annotations

import datetime
import re
from dataclasses import dataclass

from dynamics.errors import ModelParameterError

__all__ = ["ReferenceMetadata", "normalize_epoch_utc"]

_EPOCH_RE = re.compile(
    r"^(\d{4})-(\d{2})-(\d{2})T(\d{2}):(\d{2}):(\d{2})(\.\d+)?(Z|[+-]\d{2}:\d{2})?$"
)


def normalize_epoch_utc(epoch: str) -> str:
    """Validate an ISO-8601 UTC time ``YYYY-MM-DDThh:mm:ss[.f...][Z|+00:00]``.

    Returns it with a trailing ``Z`` (no offset: read as UTC). Offsets other than
    ``+00:00`` are refused (convert to UTC first). Raises ``ModelParameterError``.
    """
    m = _EPOCH_RE.match(epoch.strip()) if isinstance(epoch, str) else None
    if m is None:
        raise ModelParameterError(
            f"epoch_utc = {epoch!r} is not an ISO-8601 UTC time; expected "
            "'YYYY-MM-DDThh:mm:ss[.fff]Z', e.g. '2025-03-01T12:00:00Z'"
        )
    if m.group(8) not in (None, "Z", "+00:00", "-00:00"):
        raise ModelParameterError(
            f"epoch_utc = {epoch!r} has the UTC offset {m.group(8)}; give the time in UTC "
            "(ending in 'Z')"
        )
    body = epoch.strip()[: m.end(7) if m.group(7) else m.end(6)]
    try:
        datetime.datetime.fromisoformat(body[:19])
    except ValueError as exc:
        raise ModelParameterError(
            f"epoch_utc = {epoch!r} is not a valid calendar date and time "
            "(leap seconds, :60, are not supported)"
        ) from exc
    return body + "Z"


@dataclass(frozen=True)
class ReferenceMetadata:
    """Descriptive data carried with a :class:`Reference` and written to every export."""

    scenario: str = ""
    """Name of the scenario that produced the reference."""
    epoch_utc: str | None = None
    """UTC time of ``t = 0`` (ISO-8601, e.g. ``'2025-03-01T12:00:00Z'``); required by the
    CCSDS exports, optional otherwise. Normalised to end with ``Z``."""
    chaser: str = "chaser"
    """Name of the chaser (the body whose reference this is; OBJECT_NAME in CCSDS)."""
    target: str = "target"
    """Name of the target (whose LVLH frame a ``TARGET_LVLH`` reference uses)."""

    def __post_init__(self) -> None:
        for name in ("scenario", "chaser", "target"):
            if not isinstance(getattr(self, name), str):
                raise ModelParameterError(
                    f"ReferenceMetadata.{name} = {getattr(self, name)!r} must be a string"
                )
        if self.epoch_utc is not None:
            object.__setattr__(self, "epoch_utc", normalize_epoch_utc(self.epoch_utc))
