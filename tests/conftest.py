import os

import numpy as np
import pytest

os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def a1():
    from hiercontrol.robots import load_robot

    return load_robot("a1")


@pytest.fixture
def rng():
    return np.random.default_rng(0)
