"""Transcriptions of an OCP into one parametric NLP: multiple shooting and collocation."""

from __future__ import annotations

from ocp.transcription.base import IntervalPieces, TranscribedOcp, Transcription
from ocp.transcription.collocation import (
    CollocationScheme,
    DirectCollocation,
    collocation_coefficients,
)
from ocp.transcription.multiple_shooting import MultipleShooting

__all__ = [
    "CollocationScheme",
    "DirectCollocation",
    "IntervalPieces",
    "MultipleShooting",
    "TranscribedOcp",
    "Transcription",
    "collocation_coefficients",
]
