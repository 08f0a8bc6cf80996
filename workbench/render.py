"""Scene nodes of the workbench: one node per kind, updated in place.

The renderer turns a World (+ its layered map), a Plan and a Trace into viser
nodes under fixed names (``/floor``, ``/walls``, ``/tree``, ...). Nodes are created
once and later updated by assigning their properties inside ``server.atomic()``,
so a playback frame is a handful of property assignments on arrays that
:meth:`SceneRenderer.set_trace` precomputed (pedestrian boxes, lidar rays).

Pedestrian boxes follow ``pedestrian.box_phi0`` (velocity-aligned, robot-facing
when slower than ``v_still``) and ``pedestrian.virtual_boxes``. Playback time t
between controller steps k and k+1 interpolates the chair and pedestrian
positions linearly; boxes keep the orientation of step k, lidar and horizon show
step k.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from hawheel_core.pedestrian import box_phi0, virtual_boxes
from hawheel_core.trace import Plan, Trace
from hawheel_core.world import World
from workbench import geometry3d as g3
from workbench.geometry3d import (
    HIDDEN,
    grid_segments,
    merge_meshes,
    scale_bar_length,
    traced_wall_mesh,
    velocity_arrows,
)
from workbench.make_mesh import CHAIR_RGB, wheelchair_glb

WALL_HEIGHT_M = 0.8
WALL_RGB = (150, 140, 128)
OBSTACLE_RGB = (70, 110, 125)
CROWD_RGB = (150, 60, 170)
PED_RGB = (40, 110, 210)
BOX_RGB = (20, 60, 160)
TREE_RGB = (110, 160, 200)
PATH_RGB = (220, 30, 40)
WAYPOINT_RGB = (250, 200, 0)
HORIZON_RGB = (0, 190, 220)
GOAL_RGB = (20, 180, 60)
LIDAR_RAY_RGB = (255, 170, 170)
LIDAR_HIT_RGB = (200, 0, 0)
DRAFT_RGB = (255, 0, 200)
VELOCITY_RGB = (240, 120, 0)
BASELINE_RGB = (90, 30, 210)  # the compared baseline chair's upholstery and path
CURSOR_RGB = (0, 0, 0)
LIDAR_Z = 0.3
RAY_STRIDE = 8  # show every eighth beam as a ray; every hit as a point


@dataclass
class _TraceFrames:
    """Per-step arrays precomputed for playback (float32, ready to send)."""

    t: np.ndarray
    pose: np.ndarray  # (K, 3)
    ped_xy: np.ndarray  # (K, J, 2), NaN where absent
    ped_yaw: np.ndarray  # (K, J)
    box_rel: np.ndarray  # (K, J*n, 2, 2) box edges relative to the pedestrian
    horizon: np.ndarray  # (K, N, 2, 3)
    rays: np.ndarray  # (K, R, 2, 3)
    hits: np.ndarray  # (K, H, 3)
    ped_v: np.ndarray  # (K, J, 2) [m/s]


#: What each colour is (the Play tab's legend).
LEGEND = (("chair path (plan)", PATH_RGB), ("RRT* tree", TREE_RGB),
          ("MPC horizon", HORIZON_RGB), ("waypoints", WAYPOINT_RGB), ("goals, start", GOAL_RGB),
          ("pedestrians", PED_RGB), ("virtual boxes", BOX_RGB),
          ("velocity arrows (1 s ahead)", VELOCITY_RGB), ("crowd area", CROWD_RGB),
          ("walls", WALL_RGB), ("obstacles", OBSTACLE_RGB), ("lidar rays", LIDAR_RAY_RGB),
          ("lidar returns", LIDAR_HIT_RGB), ("polygon being drawn", DRAFT_RGB),
          ("MPC chair and its driven path (compare)", CHAIR_RGB),
          ("baseline chair and its driven path (compare)", BASELINE_RGB))


def legend_markdown() -> str:
    """The legend as markdown: a coloured square (HTML) and the name per entry."""
    rows = [f'<span style="color:rgb{rgb}">&#9632;</span> {name}' for name, rgb in LEGEND]
    return "  \n".join(rows)


def setup_scene(scene: Any) -> None:
    """Lights without the environment map (its download delays the first frame ~3x) and
    without shadow maps (costly in software WebGL)."""
    scene.configure_environment_map(hdri=None)
    scene.configure_default_lights(enabled=True, cast_shadow=False)
    scene.add_light_ambient("/lights/ambient", intensity=1.1)
    scene.add_light_directional("/lights/sun", intensity=2.2, position=(6.0, -8.0, 12.0))
    scene.add_light_hemisphere("/lights/sky", intensity=0.6)


class SceneRenderer:
    """Owns the scene nodes; every public method is safe to call from any thread."""

    def __init__(self, scene: Any, atomic: Callable[[], Any] | None = None,
                 parts: str = "all") -> None:
        """``parts``: "static" (floor, walls, obstacles, crowd outlines, goals, start:
        the shared scene), "moving" (one tab's scene: what its layer toggles hide, the
        plan, grid and crowd labels, and the chair, people, lidar, horizon, draft,
        cursor and a compared baseline) or "all"."""
        self.scene = scene
        self.static, self.moving = parts in ("all", "static"), parts in ("all", "moving")
        self._server_atomic = atomic or contextlib.nullcontext
        self._lock = threading.RLock()
        self.nodes: dict[str, Any] = {}
        self.world: World | None = None
        self.trace: Trace | None = None
        self._frames: _TraceFrames | None = None
        self._ped_count = 0
        self._ped_mesh = g3.pedestrian_figure()
        self._chair_key: Any = None
        self.goal_nodes: list[Any] = []
        self._shown_step = -1
        self.hidden: set[str] = set()
        self.crowd_labels: list[Any] = []
        self.baseline: Trace | None = None
        self._base_frames: tuple[np.ndarray, np.ndarray] | None = None  # (t, pose)
        self._base_key: Any = None
        self._base_t = 0.0
        self.floor_drag: Callable[[Any], None] | None = None  # set on each new floor

    # --- layers ------------------------------------------------------------------
    #: Toggleable layers: label -> node-name prefix.
    LAYERS = {"RRT* tree": "/plan/tree", "lidar": "/lidar", "MPC horizon": "/mpc",
              "virtual boxes": "/peds/boxes", "velocity arrows": "/peds/velocity",
              "crowd labels": "/crowds/labels", "grid and scale": "/grid",
              "baseline chair": "/compare", "driven paths": "/compare/paths",
              "cursor": "/cursor"}

    def is_hidden(self, name: str) -> bool:
        return any(name.startswith(p) for p in self.hidden)

    def set_layer(self, prefix: str, visible: bool) -> None:
        """Show or hide every node under ``prefix`` (kept across updates)."""
        if visible:
            self.hidden.discard(prefix)
        else:
            self.hidden.add(prefix)
        with self._atomic():
            for name, h in self.nodes.items():
                if name.startswith(prefix):
                    h.visible = visible and self._has_content(h)
            if prefix == "/crowds/labels":
                for h in self.crowd_labels:
                    h.visible = visible

    @staticmethod
    def _has_content(h: Any) -> bool:
        pts = getattr(h, "points", None)
        return pts is None or not np.allclose(np.asarray(pts).reshape(-1, 3)[0], HIDDEN)

    # --- helpers -------------------------------------------------------------
    @contextlib.contextmanager
    def _atomic(self) -> Iterator[None]:
        """One thread at a time makes or updates this renderer's nodes (two tabs'
        clicks must not both create a node: viser removes the first of two with one
        name), and the server groups the messages."""
        with self._lock, self._server_atomic():
            yield

    def _replace(self, name: str, make: Callable[[], Any]) -> Any:
        with self._lock:
            old = self.nodes.pop(name, None)
            if old is not None:
                with contextlib.suppress(Exception):
                    old.remove()
            h = make()
            self.nodes[name] = h
            return h

    def _segments(self, name: str, points: np.ndarray, color: tuple[int, int, int],
                  thickness: float, visible: bool = True) -> Any:
        """Create or update a line-segments node (empty arrays hide it)."""
        pts = np.asarray(points, np.float32).reshape(-1, 2, 3)
        show = visible and len(pts) > 0 and not self.is_hidden(name)
        if len(pts) == 0:
            pts = np.zeros((1, 2, 3), np.float32) + HIDDEN
        with self._lock:
            h = self.nodes.get(name)
            if h is None:
                h = self.scene.add_line_segments(name, pts, color, thickness=thickness,
                                                 thickness_units="screen", visible=show)
                self.nodes[name] = h
            else:
                h.points = pts
                h.visible = show
            return h

    def _points(self, name: str, points: np.ndarray, color: tuple[int, int, int],
                size: float, visible: bool = True) -> Any:
        pts = np.asarray(points, np.float32).reshape(-1, 3)
        show = visible and len(pts) > 0 and not self.is_hidden(name)
        if len(pts) == 0:
            pts = HIDDEN[None, :].copy()
        with self._lock:
            h = self.nodes.get(name)
            if h is None:
                h = self.scene.add_point_cloud(name, pts, color, point_size=size,
                                               precision="float32", point_shape="circle",
                                               visible=show)
                self.nodes[name] = h
            else:
                h.points = pts
                h.visible = show
            return h

    # --- world ---------------------------------------------------------------
    def show_world(self, world: World, layered_map: Any | None = None) -> None:
        """Floor + crowd layer, walls, obstacles, crowds, goals, start, pedestrians at t=0."""
        self.world = world
        with self._atomic():
            if self.moving:
                self._show_chair(world)  # first: its GLB takes the longest on the client
                self._show_initial(world)
                self._show_grid(world)
                self._show_crowd_labels(world)
            if not self.static:
                return
            self._show_floor(world, layered_map)
            n_drawn = len(world.map.walls) - world.map.traced_walls
            walls = [np.asarray(w, float) for w in world.map.walls[:n_drawn]]
            v, f = merge_meshes(g3.extrude_polygons(walls, WALL_HEIGHT_M),
                                 traced_wall_mesh(world.map.walls[n_drawn:], WALL_HEIGHT_M))
            self._replace("/walls", lambda: self.scene.add_mesh_simple(
                "/walls", v if len(v) else np.zeros((3, 3), np.float32),
                f if len(f) else np.array([[0, 1, 2]], np.uint32), color=WALL_RGB,
                flat_shading=True, visible=len(v) > 0))
            obs = [self._obstacle_polygon(o) for o in world.map.obstacles]
            v, f = g3.extrude_polygons(obs, 1.0)
            self._replace("/obstacles", lambda: self.scene.add_mesh_simple(
                "/obstacles", v if len(v) else np.zeros((3, 3), np.float32),
                f if len(f) else np.array([[0, 1, 2]], np.uint32), color=OBSTACLE_RGB,
                flat_shading=True, visible=len(v) > 0))
            self._show_crowd_outlines(world)
            self._show_goals(world)
            self._show_start(world)

    def _show_initial(self, world: World) -> None:
        """Chair and pedestrians where the scenario starts them; no lidar, no horizon."""
        with self._atomic():
            self.set_chair_pose(np.asarray(world.robot.pose, float))
            self._init_pedestrians(len(world.pedestrians))
            if world.pedestrians:
                xy = np.array([p.position for p in world.pedestrians], float)
                vel = np.array([p.velocity for p in world.pedestrians], float)
                self._set_pedestrians(xy, vel, np.asarray(world.robot.pose[:2], float))
            for name in ("/lidar/rays", "/lidar/hits", "/mpc/horizon"):
                if name in self.nodes:
                    self.nodes[name].visible = False
            self._shown_step = -1

    @staticmethod
    def _obstacle_polygon(o: Any) -> np.ndarray:
        k = max(3, int(o.n_sides))
        ang = 2 * np.pi * np.arange(k) / k
        return np.asarray(o.position, float) + o.radius * np.column_stack([np.cos(ang),
                                                                              np.sin(ang)])

    def _show_floor(self, world: World, lm: Any | None) -> None:
        b = np.asarray(world.map.bounds, float)
        ros = world.map.ros_occupancy
        if ros is not None and world.map.ros_origin is not None and world.map.ros_resolution:
            # the imported map image at its own resolution (non-free cells dark) with the
            # crowd layer read at its cells' centres
            res, o = float(world.map.ros_resolution), np.asarray(world.map.ros_origin, float)
            ny, nx = ros.shape
            prob = np.zeros(ros.shape)
            if lm is not None:
                iy, ix = np.mgrid[0:ny, 0:nx]
                prob = lm.probability_at(o + (np.stack([ix, iy], axis=-1) + 0.5) * res)
            img = g3.probability_image(prob, ros)
            w, h = nx * res, ny * res
            cx, cy = o[0] + w / 2, o[1] + h / 2
        elif lm is not None:
            img = g3.probability_image(lm.probability, getattr(lm, "occupancy", None))
            ny, nx = lm.probability.shape
            w, h = nx * lm.resolution, ny * lm.resolution
            cx, cy = lm.origin[0] + w / 2, lm.origin[1] + h / 2
        else:
            img = np.full((2, 2, 3), 235, np.uint8)
            w, h = b[1] - b[0]
            cx, cy = (b[0] + b[1]) / 2
        floor = self._replace("/floor", lambda: self.scene.add_image(
            "/floor", img, float(w), float(h), format="png", position=(cx, cy, -0.002),
            cast_shadow=False, receive_shadow=False))
        if self.floor_drag is not None:  # shift + drag on the floor: the cursor's position
            floor.on_drag("left", modifier="shift")(self.floor_drag)

    def _show_crowd_outlines(self, world: World) -> None:
        polys = [np.asarray(c.polygon, float) for c in world.crowds]
        self._segments("/crowds/outline", g3.polygon_outline_segments(polys, 0.01), CROWD_RGB, 2.5)

    def _show_crowd_labels(self, world: World) -> None:
        self.scene.remove_by_name("/crowds/labels")
        self.crowd_labels = []
        for i, c in enumerate(world.crowds):
            centre = np.asarray(c.polygon, float).mean(axis=0)
            self.crowd_labels.append(self.scene.add_label(
                f"/crowds/labels/c{i}", f"crowd {i}: p={c.probability:.2f}",
                position=(float(centre[0]), float(centre[1]), 0.3),
                visible=not self.is_hidden("/crowds/labels")))

    def _show_goals(self, world: World) -> None:
        self.scene.remove_by_name("/goals")
        self.goal_nodes = []
        for i, g in enumerate(world.goals):
            self.goal_nodes.append(self.scene.add_icosphere(
                f"/goals/g{i}", radius=0.15, color=GOAL_RGB,
                position=(float(g[0]), float(g[1]), 0.15)))
            self.scene.add_label(f"/goals/g{i}/label", f"goal {i + 1}", position=(0, 0, 0.35))
        gp = world.global_planner
        if gp is not None:
            c = np.asarray(gp.goal_region.center, float)
            s = np.asarray(gp.goal_region.size, float)
            self.scene.add_box("/goals/region", color=GOAL_RGB, dimensions=(s[0], s[1], 0.04),
                               opacity=0.45, position=(float(c[0]), float(c[1]), 0.02))
            self.scene.add_label("/goals/region/label", "goal region", position=(0, 0, 0.4))

    def _show_grid(self, world: World) -> None:
        """A 1 m grid (5 m sections) over the map bounds and a scale bar below them."""
        b = np.asarray(world.map.bounds, float)
        size = b[1] - b[0]
        # Plain line segments (one node per weight): viser's shader grid costs a
        # full-screen pass per frame in software WebGL.
        self._segments("/grid/lines", grid_segments(b, 1.0), (200, 200, 200), 1.0)
        self._segments("/grid/sections", grid_segments(b, 5.0), (130, 130, 130), 1.5)
        length = scale_bar_length(float(size[0]))
        x0, y0 = float(b[0, 0]), float(b[0, 1]) - 0.6
        bar = np.array([[[x0, y0, 0.02], [x0 + length, y0, 0.02]],
                        [[x0, y0 - 0.15, 0.02], [x0, y0 + 0.15, 0.02]],
                        [[x0 + length, y0 - 0.15, 0.02], [x0 + length, y0 + 0.15, 0.02]]])
        self._segments("/grid/scale", bar, (0, 0, 0), 3.0)
        self._replace("/grid/scale_label", lambda: self.scene.add_label(
            "/grid/scale_label", f"{length:g} m", position=(x0 + length / 2, y0 - 0.4, 0.05),
            visible=not self.is_hidden("/grid")))

    def _show_start(self, world: World) -> None:
        x, y, th = (float(a) for a in world.robot.pose)
        seg = np.array([[[x, y, 0.03], [x + 0.8 * np.cos(th), y + 0.8 * np.sin(th), 0.03]]])
        self._segments("/start/heading", seg, GOAL_RGB, 4.0)
        self._replace("/start/label", lambda: self.scene.add_label(
            "/start/label", "start", position=(x, y, 1.3)))

    def _show_chair(self, world: World) -> None:
        vp = world.robot.vehicle
        if self._chair_key == vp and "/chair" in self.nodes:
            return
        data = wheelchair_glb(vp)
        self._replace("/chair", lambda: self.scene.add_glb("/chair", data))
        self._chair_key = vp

    def set_chair_pose(self, pose: np.ndarray) -> None:
        h = self.nodes.get("/chair")
        if h is not None:
            h.position = (float(pose[0]), float(pose[1]), 0.0)
            h.wxyz = g3.yaw_wxyz(float(pose[2]))

    # --- pedestrians -----------------------------------------------------------
    def _init_pedestrians(self, count: int) -> None:
        if count == self._ped_count and "/peds/figures" in self.nodes:
            return
        v, f = self._ped_mesh
        n = max(count, 1)
        pos = np.tile(HIDDEN, (n, 1))
        wxyz = np.tile(np.array([1.0, 0, 0, 0], np.float32), (n, 1))
        self._replace("/peds/figures", lambda: self.scene.add_batched_meshes_simple(
            "/peds/figures", v, f, wxyz, pos, batched_colors=PED_RGB, lod="off",
            visible=count > 0))
        self._ped_count = count

    def _ped_params(self) -> tuple[float, int, float]:
        mpc = self.world.mpc if self.world is not None else None
        if mpc is None:
            return 0.5 / (2 * np.sin(np.pi / 4)), 4, 0.05
        return mpc.ped_radius, mpc.ped_sides, mpc.v_still

    def _box_edges_rel(self, xy: np.ndarray, vel: np.ndarray, robot: np.ndarray) -> np.ndarray:
        """Box edges relative to each pedestrian (J*n, 2, 2)."""
        radius, n, v_still = self._ped_params()
        phi = np.array([box_phi0(vel[j], xy[j], robot, v_still) if np.all(np.isfinite(xy[j]))
                        else 0.0 for j in range(len(xy))])
        boxes = virtual_boxes(np.zeros_like(xy), radius, n, phi)  # (J, n, 2)
        edges = np.stack([boxes, np.roll(boxes, -1, axis=1)], axis=2)  # (J, n, 2, 2)
        return edges.reshape(-1, 2, 2)

    def _set_pedestrians(self, xy: np.ndarray, vel: np.ndarray, robot: np.ndarray,
                         rel: np.ndarray | None = None, yaw: np.ndarray | None = None) -> None:
        J = len(xy)
        if J == 0:
            return
        if rel is None:
            rel = self._box_edges_rel(xy, vel, robot)
        if yaw is None:
            yaw = np.arctan2(vel[:, 1], vel[:, 0])
        n = len(rel) // J
        ok = np.all(np.isfinite(xy), axis=1)
        pos = np.zeros((J, 3), np.float32)
        pos[:, :2] = np.where(ok[:, None], xy, 0.0)
        pos[~ok] = HIDDEN
        h = self.nodes["/peds/figures"]
        h.batched_positions = pos
        h.batched_wxyzs = g3.yaw_wxyz(np.nan_to_num(yaw)).astype(np.float32)
        seg = np.empty((J * n, 2, 3), np.float32)
        seg[..., :2] = rel + np.repeat(pos[:, None, None, :2], n, axis=0).reshape(-1, 1, 2)
        seg[..., 2] = 0.05
        seg[np.repeat(~ok, n)] = HIDDEN
        self._segments("/peds/boxes", seg, BOX_RGB, 2.0)
        self._segments("/peds/velocity", velocity_arrows(pos[:, :2], vel, ok), VELOCITY_RGB,
                       2.5)

    # --- plan ----------------------------------------------------------------
    def show_plan(self, plan: Plan | None) -> None:
        """The RRT* tree (one node), the chosen trajectory and its waypoints."""
        with self._atomic():
            if plan is None:
                for name in ("/plan/tree", "/plan/path", "/plan/waypoints"):
                    if name in self.nodes:
                        self.nodes[name].visible = False
                return
            self._segments("/plan/tree", g3.segments_2d_to_3d(plan.tree_segments, 0.015),
                           TREE_RGB, 1.0)
            xy = plan.samples[:, 1:3] if len(plan.samples) else plan.path[:, :2]
            self._segments("/plan/path", g3.polyline_segments(xy, 0.04), PATH_RGB, 4.0)
            self.show_waypoints(plan.waypoints)

    def show_waypoints(self, waypoints: np.ndarray) -> None:
        wp = np.asarray(waypoints, float).reshape(-1, 3)
        pts = np.column_stack([wp[:, :2], np.full(len(wp), 0.06)])
        self._points("/plan/waypoints", pts, WAYPOINT_RGB, 0.18)

    def show_draft(self, points: list[tuple[float, float]], closed: bool) -> None:
        """The polygon or polyline being drawn."""
        xy = np.asarray(points, float).reshape(-1, 2)
        seg = g3.polygon_outline_segments([xy], 0.06, closed=closed) if len(xy) >= 2 else \
            np.zeros((0, 2, 3))
        with self._atomic():
            self._segments("/edit/draft", seg, DRAFT_RGB, 3.0)
            self._points("/edit/draft_pts", np.column_stack([xy, np.full(len(xy), 0.06)]),
                         DRAFT_RGB, 0.15)

    def show_cursor(self, xy: tuple[float, float] | None) -> None:
        """A crosshair and its world coordinates at ``xy`` [m] (None: none)."""
        if xy is None:
            pts = np.zeros((0, 2, 3))
        else:
            x, y, a = float(xy[0]), float(xy[1]), 0.3
            pts = np.array([[[x - a, y, 0.03], [x + a, y, 0.03]],
                            [[x, y - a, 0.03], [x, y + a, 0.03]]])
        with self._atomic():
            self._segments("/cursor/cross", pts, CURSOR_RGB, 2.0)
            h = self.nodes.get("/cursor/label")
            if xy is None:
                if h is not None:
                    h.visible = False
                return
            text = f"x {float(xy[0]):.2f} m, y {float(xy[1]):.2f} m"
            pos = (float(xy[0]), float(xy[1]) - 0.45, 0.05)
            if h is None:
                h = self.scene.add_label("/cursor/label", text, position=pos)
                self.nodes["/cursor/label"] = h
            else:
                h.text, h.position = text, pos
            h.visible = not self.is_hidden("/cursor")

    # --- compared baseline -------------------------------------------------------
    def set_baseline(self, trace: Trace | None, mpc: Trace | None = None) -> None:
        """A baseline chair's run next to the MPC's (``mpc``): a second chair in
        :data:`BASELINE_RGB` that playback moves, and both driven paths; None: none."""
        self.baseline = trace
        with self._atomic():
            if trace is None or not len(trace.t):
                self._base_frames = None
                old = self.nodes.pop("/compare/chair", None)
                if old is not None:
                    with contextlib.suppress(Exception):
                        old.remove()
                for name in ("/compare/paths/baseline", "/compare/paths/mpc"):
                    if name in self.nodes:
                        self._segments(name, np.zeros((0, 2, 3)), BASELINE_RGB, 3.0)
                return
            self._base_frames = (np.asarray(trace.t, float), np.asarray(trace.pose, float))
            vp = self.world.robot.vehicle if self.world is not None else None
            if "/compare/chair" not in self.nodes or self._base_key != vp:
                data = wheelchair_glb(vp, seat_rgb=BASELINE_RGB)
                self._replace("/compare/chair", lambda: self.scene.add_glb("/compare/chair",
                                                                           data))
                self._base_key = vp
            self.nodes["/compare/chair"].visible = not self.is_hidden("/compare")
            self._segments("/compare/paths/baseline", g3.polyline_segments(trace.pose[:, :2], 0.05),
                           BASELINE_RGB, 3.0)
            mpc_xy = np.zeros((0, 2)) if mpc is None else mpc.pose[:, :2]
            self._segments("/compare/paths/mpc", g3.polyline_segments(mpc_xy, 0.05), CHAIR_RGB,
                           3.0)
            self._show_baseline_at(self._base_t)

    def _show_baseline_at(self, t: float) -> None:
        self._base_t = t
        f = self._base_frames
        h = self.nodes.get("/compare/chair")
        if f is None or h is None:
            return
        tt, pose = f
        k = int(np.clip(np.searchsorted(tt, t, side="right") - 1, 0, len(tt) - 1))
        k1 = min(k + 1, len(tt) - 1)
        a = float(np.clip((t - tt[k]) / (tt[k1] - tt[k]), 0, 1)) if tt[k1] > tt[k] else 0.0
        p = pose[k].copy()
        p[:2] += a * (pose[k1, :2] - pose[k, :2])
        p[2] += a * float(np.angle(np.exp(1j * (pose[k1, 2] - pose[k, 2]))))
        h.position = (float(p[0]), float(p[1]), 0.0)
        h.wxyz = g3.yaw_wxyz(float(p[2]))

    # --- trace ---------------------------------------------------------------
    def set_trace(self, trace: Trace | None) -> None:
        """Precompute the per-step arrays of a trace for playback and show step 0."""
        self.trace = trace
        self._shown_step = -1
        if trace is None:
            self._frames = None
            if self.world is not None:
                self._show_initial(self.world)
            return
        K = len(trace.t)
        J = len(trace.ped_ids)
        ped_xy = np.asarray(trace.ped_pos, float).reshape(K, J, 2)
        ped_vel = np.asarray(trace.ped_vel, float).reshape(K, J, 2)
        n = self._ped_params()[1]
        box_rel = np.zeros((K, J * n, 2, 2), np.float32)
        if J:
            for k in range(K):
                box_rel[k] = self._box_edges_rel(ped_xy[k], ped_vel[k], trace.pose[k, :2])
        yaw = np.arctan2(ped_vel[..., 1], ped_vel[..., 0])
        pred = np.asarray(trace.predicted, float)
        horizon = np.zeros((K, max(pred.shape[1] - 1, 0) if pred.ndim == 3 else 0, 2, 3),
                           np.float32)
        if pred.ndim == 3 and pred.shape[1] >= 2:
            horizon[..., 0, :2], horizon[..., 1, :2] = pred[:, :-1], pred[:, 1:]
            horizon[..., 2] = 0.08
        rays, hits = self._lidar_frames(trace, K)
        self._frames = _TraceFrames(np.asarray(trace.t, float), np.asarray(trace.pose, float),
                                    ped_xy, yaw, box_rel, horizon, rays, hits,
                                    np.nan_to_num(ped_vel))
        with self._atomic():
            self._init_pedestrians(J)
        self.show_time(float(trace.t[0]) if K else 0.0)

    @staticmethod
    def _lidar_frames(trace: Trace, K: int) -> tuple[np.ndarray, np.ndarray]:
        origin = np.asarray(trace.lidar_origin, float)
        hits = np.asarray(trace.lidar_hits, float)
        if origin.shape[:1] != (K,) or hits.ndim != 4 or hits.shape[0] != K or hits.shape[2] == 0:
            return np.zeros((K, 0, 2, 3), np.float32), np.zeros((K, 0, 3), np.float32)
        U, B = hits.shape[1], hits.shape[2]
        h3 = np.empty((K, U, B, 3), np.float32)
        h3[..., :2], h3[..., 2] = hits, LIDAR_Z
        # A beam without a return (NaN end point) is hidden as a whole point: a
        # per-component mask would keep z and draw it at (0, 0, LIDAR_Z).
        h3 = np.where(np.isfinite(h3).all(-1, keepdims=True), h3, HIDDEN)
        sel = h3[:, :, ::RAY_STRIDE]
        rays = np.empty((K, U, sel.shape[2], 2, 3), np.float32)
        rays[..., 0, :2] = origin[:, :, None, :]
        rays[..., 0, 2] = LIDAR_Z
        rays[..., 1, :] = sel
        # A beam without a return has no ray: both ends hidden (not a line to HIDDEN).
        rays[..., 0, :] = np.where((sel == HIDDEN).all(-1)[..., None], HIDDEN, rays[..., 0, :])
        return rays.reshape(K, -1, 2, 3), h3.reshape(K, -1, 3)

    def step_at(self, t: float) -> tuple[int, float]:
        """(k, alpha): the step at or before time t and the fraction towards k+1."""
        f = self._frames
        if f is None or len(f.t) == 0:
            return 0, 0.0
        k = int(np.clip(np.searchsorted(f.t, t, side="right") - 1, 0, len(f.t) - 1))
        if k + 1 < len(f.t) and f.t[k + 1] > f.t[k]:
            return k, float(np.clip((t - f.t[k]) / (f.t[k + 1] - f.t[k]), 0.0, 1.0))
        return k, 0.0

    def show_time(self, t: float) -> int:
        """Set every moving node to playback time t [s]; returns the step shown."""
        if self._base_frames is not None:
            with self._atomic():
                self._show_baseline_at(t)
        f = self._frames
        if f is None or len(f.t) == 0:
            return 0
        k, a = self.step_at(t)
        k1 = min(k + 1, len(f.t) - 1)
        pose = f.pose[k].copy()
        pose[:2] += a * (f.pose[k1, :2] - f.pose[k, :2])
        pose[2] += a * float(np.angle(np.exp(1j * (f.pose[k1, 2] - f.pose[k, 2]))))
        with self._atomic():
            self.set_chair_pose(pose)
            J = f.ped_xy.shape[1]
            if J:
                xy = f.ped_xy[k] + a * (f.ped_xy[k1] - f.ped_xy[k])
                xy = np.where(np.isfinite(xy), xy, f.ped_xy[k])
                self._set_pedestrians(xy, f.ped_v[k], pose[:2], rel=f.box_rel[k],
                                      yaw=f.ped_yaw[k])
            if k != self._shown_step:  # lidar and horizon change per controller step only
                self._segments("/mpc/horizon", f.horizon[k], HORIZON_RGB, 3.0)
                self._segments("/lidar/rays", f.rays[k], LIDAR_RAY_RGB, 0.7)
                self._points("/lidar/hits", f.hits[k], LIDAR_HIT_RGB, 0.06)
                self._shown_step = k
        return k
