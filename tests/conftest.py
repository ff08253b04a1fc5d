"""Shared test configuration: seeded generators, headless plotting."""

from __future__ import annotations

import os

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

# Two test workers share two cores: a BLAS or OpenMP pool per worker (CasADi's bundled
# OpenBLAS spins a second thread on sched_yield) only competes with the other worker. Set
# before CasADi loads its IPOPT plugin, which brings that OpenBLAS and reads these once; a
# value the caller set wins.
for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_name, "1")


@pytest.fixture
def rng() -> np.random.Generator:
    """A generator seeded per test, so every run draws the same cases."""
    return np.random.default_rng(20261213)


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")
