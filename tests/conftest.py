"""Shared fixtures: headless simulations only (PyBullet DIRECT)."""

from __future__ import annotations

import numpy as np
import pytest

from robots.camera import Camera
from robots.sim import Sim


@pytest.fixture
def sim():
    with Sim() as s:
        yield s


@pytest.fixture
def camera() -> Camera:
    return Camera()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(0)
