"""A tiny grid and its database, built once per test session."""

from __future__ import annotations

import numpy as np
import pytest

from hawheel_core.primitives import grid as pg
from hawheel_core.primitives.build import build_database
from hawheel_core.primitives.database import PrimitiveDatabase, open_database


def tiny_grid():
    """4 headings, +-1 cell of 0.5 m, speeds {0, 0.35}: ~40 representative pairs."""
    return pg.custom_grid(pg.wheelchair_grid(), extent=1, headings=4,
                          speeds=[0.0, 0.35], t_max=12.0)


@pytest.fixture(scope="session")
def tiny_db(tmp_path_factory) -> PrimitiveDatabase:
    out = tmp_path_factory.mktemp("prim") / "tiny.npz"
    return open_database(build_database(tiny_grid(), out, workers=1))


@pytest.fixture(scope="session")
def rng() -> np.random.Generator:
    return np.random.default_rng(7)
