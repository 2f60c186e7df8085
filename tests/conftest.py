"""Shared fixtures: the built-in world (generated once per session, into a private cache)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    """Keep the tests' world cache apart from the user's, so generation is exercised."""
    old = os.environ.get("OMPL_TACTICAL_CACHE")
    os.environ["OMPL_TACTICAL_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    yield
    if old is None:
        os.environ.pop("OMPL_TACTICAL_CACHE", None)
    else:
        os.environ["OMPL_TACTICAL_CACHE"] = old


@pytest.fixture(scope="session")
def builtin(_private_cache):
    """(world, cloud) of the default built-in world."""
    from ompl_tactical.world import builtin_cloud

    return builtin_cloud()


@pytest.fixture(scope="session")
def builtin_segmented(builtin):
    from ompl_tactical.terrain import segment_cloud

    world, cloud = builtin
    return segment_cloud(cloud, seed=0)


def shared_file(name: str) -> Path:
    path = SHARED_DATA / name
    if not path.is_file():
        pytest.skip(f"{path} is absent (the shared data folder is not beside the repository)")
    return path


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
