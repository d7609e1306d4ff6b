import subprocess
import sys

import hexaplan  # noqa: F401  (first: it pins the numerics before numpy loads, see _numerics)

import os

import numpy as np
import pytest
from hypothesis import settings

# property tests draw the same examples on every run (a suite that passes once passes again:
# a random draw found a generator's flaw in one run of ten); HEXAPLAN_HYPOTHESIS=random
# explores new examples, as a search for bugs rather than a check
settings.register_profile("fixed", derandomize=True, database=None)
settings.register_profile("random", database=None)
settings.load_profile("random" if os.environ.get("HEXAPLAN_HYPOTHESIS") == "random" else "fixed")

from hexaplan.config import load_config
from hexaplan.mechanism import build_mechanism
from hexaplan.problem import make_problem

# Compiling the numba kernels (hexaplan.kernels) takes about 13 s on this machine, once per
# machine (numba caches them on disk). Under xdist, every worker would compile the same kernels
# at the same time; instead the controller fills the cache before the workers start, in two
# processes that compile disjoint halves (the sampled motion, and the constraints' kernels).
_WARM_UP = (
    """
import numpy as np
from hexaplan import kernels
from hexaplan.config import load_config
from hexaplan.problem import make_problem
from hexaplan.trajectory import decode, interval_samples
p = make_problem(load_config())
x = p.layout.lower + 0.5 * (p.layout.upper - p.layout.lower)
spline = decode(p.layout, x[None])
p.profile(spline, interval_samples(spline, 3))
kernels.format_g(np.ones((1, 2)), 9)
""",
    """
import numpy as np
from hexaplan import kernels
legs, l0, rot = np.ones((1, 2, 6, 3)), np.ones((1, 2, 6)), np.tile(np.eye(3), (1, 2, 1, 1))
kernels.scaled_singular_extremes(legs, l0, rot, np.ones((6, 3)), 1.0)
kernels.singular_extremes(np.tile(np.eye(6), (1, 2, 1, 1)))
kernels.segment_distances(np.zeros((6, 3)), legs, np.array([0]), np.array([1]))
kernels.joint_angles(legs, l0, rot, np.ones((6, 3)), np.ones((6, 3)))
""")


def pytest_configure(config):
    """Fill numba's on-disk cache before the tests (see ``_WARM_UP``), in the controller of an
    xdist run only: its workers then load the kernels instead of each compiling them."""
    if hasattr(config, "workerinput") or not config.getoption("numprocesses", None):
        return
    from hexaplan import kernels

    if not kernels.enabled():
        return
    procs = [subprocess.Popen([sys.executable, "-c", code]) for code in _WARM_UP]
    for proc in procs:
        proc.wait()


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
