"""hawheel_core.api: the facade names what it exports."""

from __future__ import annotations


def test_the_facade_exports_what_it_names() -> None:
    from hawheel_core import api

    assert len(api.__all__) == len(set(api.__all__))
    for name in api.__all__:
        assert hasattr(api, name), name
    for name in ("load_world", "with_params", "plan", "run_closed_loop", "run_metrics",
                 "run_pipeline"):
        assert name in api.__all__
