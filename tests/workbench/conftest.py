"""Shared fixtures of the workbench tests."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture()
def small_path() -> Path:
    return DATA / "small.yaml"
