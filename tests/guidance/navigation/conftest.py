"""Fixtures of the navigation tests."""

from __future__ import annotations

import pytest
from nav_common import CHASER, N_400KM, TARGET

from guidance.navigation.models import NavigationModel


@pytest.fixture(scope="session")
def model() -> NavigationModel:
    """The filter's models with the shipped scenario's nominal mass properties."""
    return NavigationModel(N_400KM, CHASER, TARGET, n_substeps=2)
