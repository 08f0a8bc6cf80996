"""The controller workspace's QP setup (mpc.workspace): a slot-capacity growth copies a
per-process template that equals a new build to the bit, and copies share nothing."""

from __future__ import annotations

import numpy as np

from hawheel_core.mpc import controller as ctl
from hawheel_core.mpc import workspace as mws
from hawheel_core.params import MpcParams, VehicleParams

WP = np.array([[0.0, 0.0, np.nan], [10.0, 0.0, np.nan]])


def _arrays(obj, seen=None) -> dict:
    """Every array reachable through ``obj``'s attributes and named tuples, by path."""
    out: dict = {}

    def walk(o, path: str) -> None:
        if isinstance(o, np.ndarray):
            out[path] = o
        elif isinstance(o, tuple) and hasattr(o, "_fields"):
            for f in o._fields:
                walk(getattr(o, f), f"{path}.{f}")
        elif hasattr(o, "__dict__") and not isinstance(o, type):
            for k, v in vars(o).items():
                if k != "params":
                    walk(v, f"{path}.{k}")

    walk(obj, "")
    return out


def test_a_growth_copies_a_template_equal_to_a_new_build() -> None:
    p = MpcParams()
    ws = ctl.make_controller(p, VehicleParams(), WP)
    for cap, walls in ((8, 0), (16, 0), (16, 4)):
        ws.max_obstacles, ws.wall_slots = cap, walls
        mws.setup(ws)
        new_struct, new_qp = mws._build(p, cap, walls, ws.backend, ws.solver_settings)
        for got, want in ((ws.struct, new_struct), (ws.qp, new_qp)):
            a, b = _arrays(got), _arrays(want)
            assert a.keys() == b.keys() and len(a) > 10
            for k in a:
                assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape, k
                assert a[k].tobytes() == b[k].tobytes(), k
        assert (ws.struct.P != new_struct.P).nnz == 0
        assert ws.qp._fac.TLinvT is not new_qp._fac.TLinvT
        assert ws.qp._fac.Linv is ws.qp.Linv  # the copy keeps the arrays' sharing


def test_copies_share_no_array_with_the_template_or_each_other() -> None:
    p = MpcParams()
    a = ctl.make_controller(p, VehicleParams(), WP)
    b = ctl.make_controller(p, VehicleParams(), WP)
    key = mws._template_key(a, a.max_obstacles, a.wall_slots)
    tpl = mws._TEMPLATES[key]
    lay = a.struct.layout
    before = tpl[1].Linv.copy()
    a.qp.update_diagonal(np.array([lay.i_spos]), np.array([600.0]))
    a.struct.values[:] = 3.0
    assert np.array_equal(tpl[1].Linv, before) and np.array_equal(b.qp.Linv, before)
    assert not np.any(tpl[0].values == 3.0) and not np.any(b.struct.values == 3.0)
    ids = {id(x) for x in _arrays(a.qp).values()} | {id(x) for x in _arrays(a.struct).values()}
    for other in (tpl[0], tpl[1], b.struct, b.qp):
        assert not ids & {id(x) for x in _arrays(other).values()}


def test_the_people_capacities_are_built_with_the_controller() -> None:
    p = MpcParams(max_people=12, horizon=17)  # a key no other test built
    ws = ctl.make_controller(p, VehicleParams(), WP, max_obstacles=4)
    for cap in (8, 16):
        assert mws._template_key(ws, cap, 0) in mws._TEMPLATES
    assert mws._template_key(ws, 32, 0) not in mws._TEMPLATES
