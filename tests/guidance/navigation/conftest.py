"""Fixtures of the navigation tests."""

from __future__ import annotations

import pytest
from nav_common import CHASER, MHE_SIGMA, MHE_WINDOW, N_400KM, TARGET

from guidance.navigation.mhe import InertiaMhe
from guidance.navigation.models import NavigationModel


@pytest.fixture(scope="session")
def model() -> NavigationModel:
    """The filter's models with the shipped scenario's nominal mass properties."""
    return NavigationModel(N_400KM, CHASER, TARGET, n_substeps=2)


@pytest.fixture(scope="session")
def mhe() -> InertiaMhe:
    """The inertia-ratio MHE over 40 s of the shipped pose sensor's attitude samples (built
    once for the MHE tests)."""
    return InertiaMhe(window=MHE_WINDOW, dt=1.0, sigma_rad=MHE_SIGMA)
