"""Shared fixtures of the Python test suite."""

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parents[1] / "data"
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def flange_reference() -> np.ndarray:
    """The 1000 reference joint vectors and flange poses of tests/data (see its README)."""
    return np.loadtxt(DATA / "iiwa14_flange_fk.csv", delimiter=",", skiprows=1)


@pytest.fixture()
def rng() -> np.random.Generator:
    """A seeded random generator."""
    return np.random.default_rng(1234)


def _training_run(folder: Path) -> Path:
    """A training run folder as ``bundle`` reads it, around the bundled actor."""
    from trigrasp.training.config import load_config

    bundled = REPO / "policies" / "td3_grasp"
    (folder / "best").mkdir(parents=True)
    shutil.copyfile(bundled / "actor.npz", folder / "best" / "actor.npz")
    (folder / "config.json").write_text(json.dumps(load_config(bundled / "config.toml")))
    point = {
        "timesteps": 1,
        "wall_s": 1.0,
        "success_rate": 0.5,
        "successes": 1,
        "episodes": 2,
        "wilson_95": [0.09, 0.91],
    }
    state = {"num_timesteps": 1, "wall_s": 1.0, "curve": [point], "best": point}
    (folder / "state.json").write_text(json.dumps(state))
    return folder


@pytest.fixture()
def training_run() -> Callable[[Path], Path]:
    """Makes a training run folder (the bundled actor, its configuration, a one-point curve)."""
    return _training_run
