import numpy as np
import pytest

import qvision
from qvision.problems.kmeans import generate_clusters


def pytest_runtest_setup(item):
    # @pytest.mark.needs("module", ...): skipped, saying which, where an optional extra is absent.
    for marker in item.iter_markers("needs"):
        for module in marker.args:
            pytest.importorskip(module)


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


def plugin_registering(cls):
    """A plugin object whose ``register_solvers`` hook registers ``cls``."""
    class Plugin:
        @qvision.hookimpl
        def register_solvers(self, register):
            register(cls)
    return Plugin()


@pytest.fixture
def fresh_registry():
    """A registry of this test's own (entry points loaded anew): what the test registers
    cannot leak into another, pass or fail."""
    from qvision.plugins_api.registry import use_registry

    with use_registry() as registry:
        yield registry


@pytest.fixture
def registered_solver(fresh_registry):
    """``registered_solver(cls)`` registers ``cls`` through a run-time plugin, in this
    test's own registry."""
    def register(cls):
        fresh_registry.register(plugin_registering(cls))

    return register
