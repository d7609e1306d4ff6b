import numpy as np
import pytest

from hexaplan.config import load_config
from hexaplan.mechanism import build_mechanism
from hexaplan.problem import make_problem


@pytest.fixture(scope="session")
def config():
    return load_config()


@pytest.fixture(scope="session")
def mech(config):
    return build_mechanism(config)


@pytest.fixture(scope="session")
def problem(config, mech):
    return make_problem(config, mech)


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)
