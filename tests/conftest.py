"""Shared fixtures: headless simulations only (PyBullet DIRECT)."""

from __future__ import annotations

import numpy as np
import pytest

from cgnet.model.threads import torch_threads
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


@pytest.fixture
def one_torch_thread():
    """One torch thread: on a busy 2-core machine two threads wait on each other (a
    module asks for it with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``)."""
    with torch_threads(1):
        yield
