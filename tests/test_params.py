"""Parameter sets: derived quantities against the thesis's numbers."""

import math

import pytest

from hawheel_core.params import MpcParams, VehicleParams


def test_terminal_weight_matches_thesis() -> None:
    # Thesis 6.1.1: q = r = 1, k = -1/(2 tau) -> s = 9.67.
    assert MpcParams().s == pytest.approx(9.6667, abs=1e-3)


def test_terminal_weight_solves_the_lyapunov_equation() -> None:
    # Scalar (A + B k)' s (A + B k) - s = -(q + k^2 r) for the double integrator.
    p = MpcParams(q=2.0, r=0.5, n_aux=3.0, tau=0.1)
    a_cl = 1.0 + p.tau * p.k_aux
    assert a_cl * p.s * a_cl - p.s == pytest.approx(-(p.q + p.k_aux**2 * p.r))


def test_virtual_box_radius_for_a_square_of_half_a_metre() -> None:
    assert MpcParams().ped_radius == pytest.approx(0.5 / math.sqrt(2.0))


def test_dv_max_and_footprint_circumradius() -> None:
    assert MpcParams().dv_max == pytest.approx(0.07)
    assert VehicleParams().circumradius == pytest.approx(math.hypot(0.525, 0.33))
