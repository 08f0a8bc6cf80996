"""Files tab: a ROS map (image, then YAML) imported into the current scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.workbench.test_app import app, workspace  # noqa: F401  (fixtures)
from workbench.app import Workbench

MAPS = Path(__file__).resolve().parents[2] / "assets" / "maps"


def test_import_depot_into_the_scenario(app: Workbench) -> None:  # noqa: F811
    files = app.files
    yaml_bytes = (MAPS / "depot.yaml").read_bytes()
    assert not files.import_ros_map("depot.yaml", yaml_bytes)  # no image yet
    assert app.notes and "image" in app.notes[-1][1]
    before = app.store.snapshot
    files.take_ros_image("depot.pgm", b"P5\n4 4\n255\n" + bytes(3))  # truncated image
    assert not files.import_ros_map("depot.yaml", yaml_bytes)
    assert app.store.snapshot is before
    assert "rejected" in files.message.content and "truncated" in files.message.content
    assert not (app.workspace.root / "maps").exists()  # nothing written
    files.take_ros_image("depot.pgm", (MAPS / "depot.pgm").read_bytes())
    assert files.import_ros_map("depot.yaml", yaml_bytes)
    snap = app.store.snapshot
    w = snap.world
    assert w.map.traced_walls > 1000 and w.map.ros_occupancy.shape == (307, 604)
    np.testing.assert_allclose(w.map.bounds, [[0, 0], [30.2, 15.35]])
    assert snap.scenario.map.ros_map.yaml == "maps/depot.yaml"
    assert (app.workspace.root / "maps" / "depot.pgm").read_bytes() == \
        (MAPS / "depot.pgm").read_bytes()
    assert "depot.pgm" in (app.workspace.root / "maps" / "depot.yaml").read_text()
    # rendered: the walls' mesh holds the traced walls over the map image
    walls = app.renderer.nodes["/walls"]
    assert len(walls.vertices) > 10_000
    assert app.renderer.nodes["/floor"] is not None
    app.store.undo()  # undoable like any edit
    assert app.store.snapshot.scenario.map.ros_map is None
