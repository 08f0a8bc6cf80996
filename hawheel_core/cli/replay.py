"""`hawheel replay BAG --scan-topic T [--scan-topic T2] --odom-topic T [--out DIR]`.

Streams sensor_msgs/LaserScan and nav_msgs/Odometry from a rosbag1 or rosbag2 file
(``rosbag_io``), runs the live loop's perception and tracker on every scan pair
(``replay.py``) and writes into DIR (default ``BAG.replay``): ``tracks.csv`` (the
pedestrian CSV format), ``tracks_state.csv`` (Kalman estimates and covariances),
``replay.yaml`` (a scenario replaying the perceived people around the recorded chair)
and ``summary.json``. ``--scenario FILE`` gives perception the map. Every output is
written through ``fileio.atomic_writer`` and renamed at the end, so a failed replay
leaves nothing half-written. Exit codes: 0 done, 1 bad input (topic or field named),
2 unexpected failure.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from hawheel_core.fileio import atomic_writer


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay", help="run perception on a recorded bag's scans and write the tracks",
        description="Run the chair's lidar perception and tracker on LaserScan and Odometry "
                    "topics of a rosbag1/rosbag2 file.")
    p.add_argument("bag", metavar="BAG", help="rosbag1 .bag file or rosbag2 directory")
    p.add_argument("--scan-topic", action="append", required=True, metavar="T",
                   help="sensor_msgs/LaserScan topic (give it twice for the two units)")
    p.add_argument("--odom-topic", required=True, metavar="T", help="nav_msgs/Odometry topic")
    p.add_argument("--tf-topic", default="/tf_static", metavar="T",
                   help="tf2_msgs/TFMessage topic of the static laser mounts (default "
                        "/tf_static)")
    p.add_argument("--scenario", metavar="FILE", default=None,
                   help="scenario whose map (walls, fixed obstacles) perception may use")
    p.add_argument("--out", metavar="DIR", default=None, help="output folder")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=_run)


class _Writer:
    """Rows of the two CSVs, streamed into temporary files in the output folder
    (``fileio.atomic_writer``); :meth:`finish` renames every output, :meth:`abort`
    removes them all."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.stack = contextlib.ExitStack()
        self.files: dict[str, Any] = {}
        for name, head in (("tracks.csv", "t,ped_id,x,y"),
                           ("tracks_state.csv",
                            "t,ped_id,x,y,vx,vy,var_x,cov_xy,var_y,var_vx,cov_vxy,var_vy")):
            self.files[name] = self._open(name)
            self.files[name].write(head + "\n")
        self.t0: float | None = None
        self.first_pose: Any = None
        self.last_pose: Any = None
        self.t_last = 0.0
        self.samples: dict[int, int] = {}
        self.lo = [float("inf")] * 2
        self.hi = [float("-inf")] * 2

    def __call__(self, frame: Any, tracks: Any) -> None:
        if self.t0 is None:
            self.t0, self.first_pose = frame.t, frame.pose
        t = frame.t - self.t0
        self.t_last, self.last_pose = t, frame.pose
        self._extent(frame.pose[:2])
        a, b = self.files["tracks.csv"], self.files["tracks_state.csv"]
        for i, tid in enumerate(tracks.ids):
            x, y = tracks.pos[i]
            vx, vy = tracks.vel[i]
            c, cv = tracks.pos_cov[i], tracks.vel_cov[i]
            a.write(f"{t:.6f},{int(tid)},{x:.6f},{y:.6f}\n")
            b.write(f"{t:.6f},{int(tid)},{x:.6f},{y:.6f},{vx:.6f},{vy:.6f},"
                    f"{c[0, 0]:.8g},{c[0, 1]:.8g},{c[1, 1]:.8g},"
                    f"{cv[0, 0]:.8g},{cv[0, 1]:.8g},{cv[1, 1]:.8g}\n")
            self.samples[int(tid)] = self.samples.get(int(tid), 0) + 1
            self._extent((x, y))

    def _extent(self, p: Any) -> None:
        for k in range(2):
            self.lo[k] = min(self.lo[k], float(p[k]))
            self.hi[k] = max(self.hi[k], float(p[k]))

    def _open(self, name: str) -> io.TextIOWrapper:
        return io.TextIOWrapper(self.stack.enter_context(atomic_writer(self.out / name)),
                                encoding="utf-8")

    def abort(self) -> None:
        """Remove every temporary file; no output is written."""
        self.stack.__exit__(RuntimeError, RuntimeError("aborted"), None)

    def finish(self, extra: dict[str, str]) -> None:
        """Write ``extra`` (name: text) beside the CSVs, then rename every output."""
        for name, text in extra.items():
            self.files[name] = self._open(name)
            self.files[name].write(text)
        for f in self.files.values():
            f.flush()
        self.stack.close()


def _scenario_yaml(w: _Writer, bag: str, world: Any) -> str:
    """A scenario (YAML text) replaying the perceived people around the recorded chair."""
    import math

    from hawheel_core.scenario.yamlio import dump_yaml

    m = 2.0
    bounds = [[math.floor(w.lo[0] - m), math.floor(w.lo[1] - m)],
              [math.ceil(w.hi[0] + m), math.ceil(w.hi[1] + m)]]
    mp: dict[str, Any] = {"bounds": bounds, "resolution": 0.1}
    if world is not None:
        mp["walls"] = [[[float(x), float(y)] for x, y in wall] for wall in world.map.walls]
        mp["obstacles"] = [{"position": [float(o.position[0]), float(o.position[1])],
                            "radius": float(o.radius), "n_sides": int(o.n_sides)}
                           for o in world.map.obstacles]
        lo = world.map.bounds[0]
        hi = world.map.bounds[1]
        mp["bounds"] = [[min(bounds[0][0], float(lo[0])), min(bounds[0][1], float(lo[1]))],
                        [max(bounds[1][0], float(hi[0])), max(bounds[1][1], float(hi[1]))]]
    peds = [{"id": f"track{tid}", "behaviour": "replay",
             "replay": {"file": "tracks.csv", "ped_id": tid}}
            for tid, n in sorted(w.samples.items()) if n >= 2]
    p0, p1 = w.first_pose, w.last_pose
    doc = {"version": 1, "name": f"replay of {Path(bag).name}",
           "description": f"Perceived people of {bag} (hawheel replay), replayed; the chair "
                          "from its first recorded pose to its last.",
           "seed": 0, "map": mp, "pedestrians": peds,
           "robot": {"pose": [float(p0[0]), float(p0[1]), float(p0[2])]},
           "goals": [[float(p1[0]), float(p1[1])]],
           "sim": {"duration": max(1.0, round(w.t_last + 10.0, 1))}}
    return dump_yaml(doc)


def _run(args: argparse.Namespace) -> int:
    from hawheel_core import replay, rosbag_io
    from hawheel_core.cli.common import load_world_or_report

    bag = Path(args.bag)
    out = Path(args.out) if args.out else bag.parent / f"{bag.name}.replay"
    problem = _bad_arguments(args, out)
    if problem is not None:
        print(problem, file=sys.stderr)
        return 1
    world = None
    if args.scenario is not None:
        world = load_world_or_report(args.scenario)
        if world is None:
            return 1
    stats = rosbag_io.ReadStats()
    frames = _frames(args, bag, stats)
    if frames is None:
        return 1
    created = not out.exists()
    try:
        out.mkdir(exist_ok=True)
    except OSError as exc:
        print(f"hawheel replay: --out {out}: {exc.strerror}", file=sys.stderr)
        return 1
    w = _Writer(out)
    prior = replay.map_prior(world) if world is not None else replay.NO_MAP
    code, n = _track(args, w, frames, prior, world, stats, created)
    if code:
        return code
    for note in stats.notes():
        print(f"replay: {note}", file=sys.stderr)
    if not args.quiet:
        print(f"replay: {n} frames, {len(w.samples)} tracks -> {out}", file=sys.stderr)
    return 0


def _bad_arguments(args: argparse.Namespace, out: Path) -> str | None:
    """Why the arguments cannot run (a missing --out folder, a topic twice), or None."""
    if not out.resolve().parent.is_dir():
        return f"hawheel replay: --out {out}: folder {out.resolve().parent} does not exist"
    if len(set(args.scan_topic)) != len(args.scan_topic):
        return "hawheel replay: --scan-topic given twice with the same topic"
    return None


def _frames(args: argparse.Namespace, bag: Path, stats: Any) -> Iterator | None:
    """The bag's scan frames (first one read already: a bag without any, or unreadable,
    is reported here and gives None)."""
    from hawheel_core import rosbag_io

    frames = rosbag_io.read_frames(bag, args.scan_topic, args.odom_topic, stats,
                                   tf_topic=args.tf_topic)
    try:
        first = next(frames)
    except StopIteration:
        print(f"{bag}: no scan frames on {', '.join(args.scan_topic)} with odometry on "
              f"{args.odom_topic}", file=sys.stderr)
        return None
    except rosbag_io.BagError as exc:
        print(str(exc), file=sys.stderr)
        return None
    return itertools.chain([first], frames)


def _track(args: argparse.Namespace, w: _Writer, frames: Iterator, prior: Any, world: Any,
           stats: Any, created: bool) -> tuple[int, int]:
    """Track the frames (progress bar) and write the outputs: (0, frames), or the exit
    code after removing what was written (1: a bag error, 2: an unexpected failure)."""
    from tqdm import tqdm

    from hawheel_core import replay, rosbag_io

    out, bag = w.out, Path(args.bag)

    def counted(bar: tqdm) -> Iterator:
        t0 = None
        for f in frames:
            t0 = f.t if t0 is None else t0
            bar.update()
            bar.set_postfix_str(f"t = {f.t - t0:.1f} s", refresh=False)
            yield f

    try:
        with tqdm(desc="replay", unit="frame", file=sys.stderr, disable=args.quiet,
                  dynamic_ncols=True) as bar:
            n = replay.track_frames(counted(bar), w, prior)
        summary = {"bag": str(bag), "frames": n, "scans": stats.scans,
                   "duration_s": w.t_last, "tracks": len(w.samples),
                   "tracks_replayed": sum(1 for v in w.samples.values() if v >= 2),
                   "notes": stats.notes()}
        w.finish({"replay.yaml": _scenario_yaml(w, str(bag), world),
                  "summary.json": json.dumps(summary, indent=2) + "\n"})
    except rosbag_io.BagError as exc:
        w.abort()
        if created:
            out.rmdir()
        print(str(exc), file=sys.stderr)
        return 1, 0
    except Exception as exc:  # an unexpected failure: one line, nothing half-written
        w.abort()
        if created and not any(out.iterdir()):
            out.rmdir()
        print(f"hawheel replay: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2, 0
    except BaseException:  # an interrupt: nothing half-written either
        w.abort()
        raise
    return 0, n
