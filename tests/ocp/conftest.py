"""Fixtures of the OCP tests (problem data lives in ocp_cases.py)."""

from __future__ import annotations

import pytest
from ocp_cases import N_MEAN_MOTION

from dynamics.cw import ClohessyWiltshire


@pytest.fixture(scope="module")
def cw() -> ClohessyWiltshire:
    """The LEO CW model of the test case (n = 0.0011 rad/s)."""
    return ClohessyWiltshire(n=N_MEAN_MOTION)
