"""Shared small foams for the Potts tests."""

import numpy as np
import pytest

from .foams import periodic_voronoi


@pytest.fixture
def random_foam() -> np.ndarray:
    """A 32 x 40 periodic Voronoi foam of 12 bubbles (several straddle the periodic edges)."""
    rng = np.random.default_rng(7)
    seeds = rng.random((12, 2)) * [40, 32]
    return periodic_voronoi((32, 40), seeds)
