"""Shared fixtures: headless simulations only (PyBullet DIRECT); the
``system_package`` marker for tests that need a Debian package."""

from __future__ import annotations

import ctypes.util
import shutil
from pathlib import Path

import numpy as np
import pytest

from cgnet.model.threads import torch_threads
from robots.camera import Camera
from robots.sim import Sim

# What pip cannot install: Debian package -> (is it here?, what it is). A test marked
# ``@pytest.mark.system_package("espeak-ng")`` is skipped without it, the reason
# saying how to get it; ``make test`` passes on a fresh machine without any of them.
SYSTEM_PACKAGES = {
    "espeak-ng": (lambda: shutil.which("espeak-ng"), "espeak-ng"),
    "sox": (lambda: shutil.which("sox"), "sox"),
    "libportaudio2": (lambda: ctypes.util.find_library("portaudio"), "PortAudio"),
}


def missing_system_package(package: str) -> str | None:
    """None if the Debian ``package`` is installed, else a skip reason that says how to
    get it ("espeak-ng not installed: apt-get install espeak-ng")."""
    try:
        found, what = SYSTEM_PACKAGES[package]
    except KeyError:
        raise pytest.UsageError(
            f"system_package({package!r}): known packages are {', '.join(SYSTEM_PACKAGES)}"
        ) from None
    return None if found() else f"{what} not installed: apt-get install {package}"


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "system_package(name, ...): needs these Debian packages "
        f"({', '.join(SYSTEM_PACKAGES)}); skipped, saying how to get them, without them")


def pytest_collection_modifyitems(config, items):
    for item in items:
        for mark in item.iter_markers("system_package"):
            reasons = [r for r in map(missing_system_package, mark.args) if r is not None]
            if reasons:
                item.add_marker(pytest.mark.skip(reason="; ".join(reasons)))


def overfit(model, items: list[dict], steps: int, lr: float):
    """``model`` trained on the scene ``items`` for ``steps`` Adam steps, the learning rate
    falling linearly from ``lr`` to 0 (the overfit tests); returned in eval mode."""
    import torch

    opt = torch.optim.Adam(model.parameters(), lr=lr)
    model.train()
    for step in range(steps):
        for group in opt.param_groups:
            group["lr"] = lr * (1 - step / steps)
        loss = sum(model.losses(items).values())
        opt.zero_grad()
        loss.backward()
        opt.step()
    return model.eval()


@pytest.fixture(scope="session")
def overfit_trainer():
    """``overfit``, for the tests that train a network on a few scenes."""
    return overfit


MESH_DATA = Path(__file__).parent / "data" / "objects"  # the test objects and their manifest


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A mesh cache of the test module's own (prepared objects, registered views)."""
    return tmp_path_factory.mktemp("mesh-cache")


@pytest.fixture(scope="module")
def objects(cache: Path) -> dict:
    """``tests/data/objects`` by name, prepared once a module (decomposed and labelled)."""
    from objects.meshes import load_dir

    return {o.name: o for o in load_dir(MESH_DATA, cache, report=None)}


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
