import numpy as np
import pytest

from qvision.problems.kmeans import generate_clusters


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture
def small_task():
    """10 points in 2 clusters of 5."""
    return generate_clusters((5, 5), dim=2, seed=42)


def all_states(n: int) -> np.ndarray:
    """Every binary vector of length n, one per row."""
    return ((np.arange(1 << n)[:, None] >> np.arange(n)) & 1).astype(float)
