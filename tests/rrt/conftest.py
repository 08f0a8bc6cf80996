"""Shared fixtures of the planner tests: the synthetic database and its swept cells."""

from __future__ import annotations

import pytest

from hawheel_core.params import VehicleParams
from tests.rrt.synthetic_db import SyntheticDB


@pytest.fixture(scope="session")
def vehicle() -> VehicleParams:
    return VehicleParams()


@pytest.fixture(scope="session")
def db() -> SyntheticDB:
    return SyntheticDB()


@pytest.fixture(scope="session")
def swept(db, vehicle):
    return db.swept(0.1, vehicle)


@pytest.fixture(scope="session")
def db2() -> SyntheticDB:
    return SyntheticDB(two_speeds=True)


@pytest.fixture(scope="session")
def swept2(db2, vehicle):
    return db2.swept(0.1, vehicle)


@pytest.fixture(autouse=True)
def _run_geometry_cache(request, tmp_path_factory, monkeypatch):
    """Fast tests keep the persisted run geometry out of the user's cache folder."""
    if request.node.get_closest_marker("slow") is None:
        from hawheel_core.primitives import database

        monkeypatch.setattr(database, "CACHE", tmp_path_factory.getbasetemp() / "cache")
