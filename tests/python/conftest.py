"""Shared fixtures of the Python test suite."""

from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parents[1] / "data"


@pytest.fixture(scope="session")
def flange_reference() -> np.ndarray:
    """The 1000 reference joint vectors and flange poses of tests/data (see its README)."""
    return np.loadtxt(DATA / "iiwa14_flange_fk.csv", delimiter=",", skiprows=1)


@pytest.fixture()
def rng() -> np.random.Generator:
    """A seeded random generator."""
    return np.random.default_rng(1234)
