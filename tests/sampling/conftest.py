import numpy as np
import pytest


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: a test taking several seconds (subprocess/cluster)")


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
