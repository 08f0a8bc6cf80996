"""The vectorised constraint building gives the stored rows, to the bit.

The thesis scenarios are fragile (6.1.5b passes only with the exact row construction),
so speed work on ``constraints.halfplanes``, ``constraints.point_offsets`` and
``footprint.support``/``predicted_headings`` must not change a single row. The expected
rows are stored in ``data/equivalence.npz`` with their inputs (written by
``make_reference_data.py``; equal to those functions before the speed-ups): random and
hand-built geometry with pedestrians (moving 4-gons), fixed 6-gons, thin walls, an
unused slot, the robot outside, on a vertex diagonal and inside. Rows of unused slots
are unspecified (the QP zeroes them) and not compared.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hawheel_core.mpc import constraints as cons
from hawheel_core.mpc import footprint as fp
from tests.mpc.make_reference_data import GEOM, MODES, RADIUS, ROWS, SIDES

DATA = np.load(Path(__file__).resolve().parent / "data" / "equivalence.npz")
IDS = ["thesis", "footprint", "cone", "bias-walls"]


def _geometry(prefix: str, i: int | None) -> cons.SlotGeometry:
    return cons.SlotGeometry(*(DATA[f"{prefix}_{g}"] if i is None else DATA[f"{prefix}_{g}"][i]
                               for g in GEOM))


def _assert_rows(geom: cons.SlotGeometry, robot, vel, prefix: str, m: int, i: int) -> None:
    new = cons.halfplanes(geom, robot, vel, *MODES[m])
    a = geom.active
    for name in ROWS:
        np.testing.assert_array_equal(getattr(new, name)[a],
                                      DATA[f"{prefix}_mode{m}_{name}"][i][a],
                                      err_msg=f"{prefix} case {i}: {name}")


@pytest.mark.parametrize("m", range(len(MODES)), ids=IDS)
def test_halfplanes_equal_the_stored_rows_on_random_geometry(m: int) -> None:
    n = len(DATA["random_robot"])
    assert n == 60
    for i in range(n):
        _assert_rows(_geometry("random", i), DATA["random_robot"][i], DATA["random_vel"][i],
                     "random", m, i)


@pytest.mark.parametrize("m", range(len(MODES)), ids=IDS)
def test_halfplanes_equal_the_stored_rows_inside_and_on_diagonals(m: int) -> None:
    geom = _geometry("probe", None)
    for i, (robot, vel) in enumerate(zip(DATA["probe_robot"], DATA["probe_vel"], strict=True)):
        _assert_rows(geom, robot, vel, "probe", m, i)


def test_point_offsets_equal_the_stored_polygons() -> None:
    for phi0, want in zip(DATA["random_phi0"], DATA["random_point_offsets"], strict=True):
        np.testing.assert_array_equal(cons.point_offsets(RADIUS, SIDES, phi0, 8), want)


def test_support_and_headings_equal_the_stored_values() -> None:
    corners = DATA["support_corners"]
    for i in range(len(DATA["support_u"])):
        theta = fp.predicted_headings(float(DATA["support_theta0"][i]), DATA["support_u"][i],
                                      0.3, 0.2, 1.0)
        np.testing.assert_array_equal(theta, DATA["support_theta"][i])
        lo, hi = fp.heading_intervals(theta, 0.2)
        np.testing.assert_array_equal(fp.support(DATA["support_h"][i], lo, hi, corners),
                                      DATA["support_value"][i])
