"""ROS message values of our runs (``rosbags`` type stores, no ROS install needed).

Frames (REP 105): ``odom`` is the world frame of the scenario, ``base_link`` the chair's
point C with x along the heading, ``laser_u`` unit u of the TiM561 pair at its mount
(``lidar.mount_poses``: corner of the footprint, axis ``UNIT_YAW[u]`` from the heading).
A unit's LaserScan has beams from ``-fov/2`` to ``+fov/2`` about its x axis,
``angle_increment = fov / (B - 1)``; no return is ``+inf`` (REP 117).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_typestore

from hawheel_core.lidar import UNIT_YAW, mount_poses
from hawheel_core.params import LidarParams, VehicleParams

ODOM_FRAME = "odom"
BASE_FRAME = "base_link"
SCAN_TYPE = "sensor_msgs/msg/LaserScan"
ODOM_TYPE = "nav_msgs/msg/Odometry"
TF_TYPE = "tf2_msgs/msg/TFMessage"
PATH_TYPE = "nav_msgs/msg/Path"
MARKERS_TYPE = "visualization_msgs/msg/MarkerArray"


def laser_frame(u: int) -> str:
    """Frame id of lidar unit u."""
    return f"laser_{u}"


def typestore(ros: int = 2) -> Any:
    """The ROS 2 Humble (ros=2) or ROS 1 Noetic (ros=1, plus tf2_msgs/TFMessage) types."""
    if ros == 2:
        return get_typestore(Stores.ROS2_HUMBLE)
    from rosbags.typesys import get_types_from_msg
    ts = get_typestore(Stores.ROS1_NOETIC)
    if TF_TYPE not in ts.types:
        ts.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", TF_TYPE))
    return ts


def yaw_of(q: Any) -> float:
    """Yaw [rad] of a geometry_msgs Quaternion (rotation about z of the plane's pose)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def stamp_s(stamp: Any) -> float:
    """Seconds of a builtin_interfaces Time."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def unit_mounts(vp: VehicleParams) -> np.ndarray:
    """Each unit's pose in base_link (2, 3): x, y [m], yaw [rad]."""
    origin, yaw = mount_poses(np.zeros(3), vp)
    return np.column_stack([origin, yaw])


class Builder:
    """Message values of one type store (ROS 1 or 2)."""

    def __init__(self, ros: int = 2) -> None:
        self.ros = ros
        self.ts = typestore(ros)
        self.T = self.ts.types

    def serialize(self, msg: Any, msgtype: str) -> bytes:
        """CDR (ROS 2) or ROS 1 wire bytes of a message."""
        if self.ros == 2:
            return bytes(self.ts.serialize_cdr(msg, msgtype))
        return bytes(self.ts.serialize_ros1(msg, msgtype))

    def deserialize(self, raw: bytes, msgtype: str) -> Any:
        if self.ros == 2:
            return self.ts.deserialize_cdr(raw, msgtype)
        return self.ts.deserialize_ros1(raw, msgtype)

    def time(self, t: float) -> Any:
        ns = int(round(t * 1e9))
        return self.T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    def header(self, t: float, frame: str) -> Any:
        h = self.T["std_msgs/msg/Header"]
        if self.ros == 1:
            return h(seq=0, stamp=self.time(t), frame_id=frame)
        return h(stamp=self.time(t), frame_id=frame)

    def point(self, x: float, y: float, z: float = 0.0) -> Any:
        return self.T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z))

    def quat(self, yaw: float) -> Any:
        return self.T["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))

    def pose(self, x: float, y: float, yaw: float) -> Any:
        return self.T["geometry_msgs/msg/Pose"](position=self.point(x, y),
                                                orientation=self.quat(yaw))

    def transform(self, t: float, parent: str, child: str, x: float, y: float, yaw: float
                  ) -> Any:
        tr = self.T["geometry_msgs/msg/Transform"](
            translation=self.T["geometry_msgs/msg/Vector3"](x=float(x), y=float(y), z=0.0),
            rotation=self.quat(yaw))
        return self.T["geometry_msgs/msg/TransformStamped"](
            header=self.header(t, parent), child_frame_id=child, transform=tr)

    def tf(self, transforms: list[Any]) -> Any:
        return self.T[TF_TYPE](transforms=transforms)

    def static_tf(self, t: float, vp: VehicleParams) -> Any:
        """base_link -> laser_u of both units."""
        return self.tf([self.transform(t, BASE_FRAME, laser_frame(u), *m)
                        for u, m in enumerate(unit_mounts(vp))])

    def laser_scan(self, t: float, u: int, ranges: np.ndarray, lp: LidarParams) -> Any:
        r = np.asarray(ranges, dtype=np.float32)
        return self.T[SCAN_TYPE](
            header=self.header(t, laser_frame(u)), angle_min=-lp.fov / 2.0,
            angle_max=lp.fov / 2.0, angle_increment=lp.fov / max(len(r) - 1, 1),
            time_increment=0.0, scan_time=1.0 / lp.rate_hz, range_min=0.05,
            range_max=float(lp.range_max), ranges=r, intensities=np.zeros(0, np.float32))

    def odometry(self, t: float, pose: np.ndarray, v: float, w: float) -> Any:
        cov = np.zeros(36)
        pwc = self.T["geometry_msgs/msg/PoseWithCovariance"](
            pose=self.pose(pose[0], pose[1], pose[2]), covariance=cov)
        v3 = self.T["geometry_msgs/msg/Vector3"]
        tw = self.T["geometry_msgs/msg/Twist"](linear=v3(x=float(v), y=0.0, z=0.0),
                                               angular=v3(x=0.0, y=0.0, z=float(w)))
        twc = self.T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=cov.copy())
        return self.T[ODOM_TYPE](header=self.header(t, ODOM_FRAME), child_frame_id=BASE_FRAME,
                                 pose=pwc, twist=twc)

    def path(self, t: float, xy_yaw: np.ndarray) -> Any:
        ps = self.T["geometry_msgs/msg/PoseStamped"]
        poses = [ps(header=self.header(t, ODOM_FRAME), pose=self.pose(*row))
                 for row in np.asarray(xy_yaw, float).reshape(-1, 3)]
        return self.T[PATH_TYPE](header=self.header(t, ODOM_FRAME), poses=poses)

    def marker(self, t: float, ns: str, mid: int, kind: int, points: np.ndarray | None = None,
               pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
               scale: tuple[float, float, float] = (0.05, 0.05, 0.05),
               rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0),
               text: str = "", lifetime: float = 0.0) -> Any:
        m = self.T["visualization_msgs/msg/Marker"]
        v3 = self.T["geometry_msgs/msg/Vector3"]
        col = self.T["std_msgs/msg/ColorRGBA"](r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])
        pts = [] if points is None else [self.point(x, y, 0.05) for x, y in
                                          np.asarray(points, float).reshape(-1, 2)]
        dur = self.T["builtin_interfaces/msg/Duration"]
        ns_l = int(round(lifetime * 1e9))
        life = dur(sec=ns_l // 10**9, nanosec=ns_l % 10**9)
        kw: dict[str, Any] = dict(
            header=self.header(t, ODOM_FRAME), ns=ns, id=int(mid), type=kind, action=0,
            pose=self.pose(*pose), scale=v3(x=scale[0], y=scale[1], z=scale[2]), color=col,
            lifetime=life, frame_locked=False, points=pts, colors=[], text=text,
            mesh_resource="", mesh_use_embedded_materials=False)
        if self.ros == 2:
            uv = self.T["sensor_msgs/msg/CompressedImage"]
            kw.update(texture_resource="", texture=uv(header=self.header(t, ""), format="",
                                                      data=np.zeros(0, np.uint8)),
                      uv_coordinates=[], mesh_file=self.T["visualization_msgs/msg/MeshFile"](
                          filename="", data=np.zeros(0, np.uint8)))
        return m(**kw)

    def markers(self, items: list[Any]) -> Any:
        return self.T[MARKERS_TYPE](markers=items)

    def msgdef(self, msgtype: str) -> str:
        """Message definition text (dependencies after ``===`` lines), as MCAP's ros2msg."""
        return self.ts.generate_msgdef(msgtype, ros_version=self.ros)[0]


__all__ = [
    "BASE_FRAME",
    "MARKERS_TYPE",
    "ODOM_FRAME",
    "ODOM_TYPE",
    "PATH_TYPE",
    "SCAN_TYPE",
    "TF_TYPE",
    "UNIT_YAW",
    "Builder",
    "laser_frame",
    "stamp_s",
    "typestore",
    "unit_mounts",
    "yaw_of",
]
