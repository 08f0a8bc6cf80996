"""Hostile scenario files against the scenario edge (issue 21): nothing crashes, hangs,
leaks a file's content or gives a traceback.

Generates ``--cases`` bad (and some valid) files of every kind issue 21 names, seeded:
mutations of the shipped scenarios (wrong types, missing and unknown keys, huge and
non-finite numbers, booleans for numbers, duplicate keys), every size limit exceeded
(horizon, polygon sides, vertices per polygon and in total, obstacles, pedestrians,
goals, grid cells, lidar beams, substeps, tau, iterations, duration), big structures
(5,000-20,000-vertex walls, self-intersecting ones, 5,000 unknown keys, 100,000 goals,
alias bombs, deep nesting, 5,000-digit integers, ``version: true``), broken bytes (binary,
not UTF-8, control characters, over the size cap) and referenced files (replay CSVs and
ROS map YAML/images that are FIFOs, ``/dev/zero``, directories, text files holding a
secret, garbage, over the cap; the scenario file itself as a FIFO or a device).

Each file is loaded with ``scenario.load_world`` (parse, validate, convert: what
``hawheel validate`` does) in a worker process, one case at a time. A case is a hang
when it has used more than ``--hang`` CPU seconds (5) or run ``--hang-wall`` wall
seconds (30: a read blocked on a FIFO uses no CPU); the worker is then killed and
restarted. CPU time is the figure that holds on the shared machine, where a case may
wait for a core most of its wall time; both are reported. Counted: cases, accepted,
refusals (``ScenarioError``), tracebacks (any
other exception), crashes (the worker died), hangs, refusals whose problems do not all
start with the file's name, leaks (a secret planted in a referenced file appearing in a
message), problems naming a field, the slowest case and the worker's peak RSS.

    python benchmarks/fuzz.py --cases 2000 [--seed 0] [--hang 5] [--hang-wall 30] [--keep DIR]

Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import random
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

SECRET = "hawheel-fuzz-secret-7f3a"
BASE = """version: 1
name: fuzz
map:
  bounds: [[0, 0], [20, 20]]
  resolution: 0.1
  walls:
    - [[0, 0], [20, 0], [20, 0.2], [0, 0.2]]
  obstacles:
    - {position: [12, 12], radius: 0.5}
crowds:
  - {polygon: [[7, 8.5], [13, 8.5], [13, 11.5], [7, 11.5]], probability: 0.8}
pedestrians:
  - {id: p1, position: [5, 5], velocity: [0.5, 0]}
robot:
  pose: [1, 18, 0]
goals:
  - [15, 15]
mpc:
  horizon: 20
sim:
  duration: 30
"""

# --- generators: each returns (file name, text or bytes, extra files {name: content}) -----

LIMITS = [  # (section, key, a value past the limit)
    ("mpc", "horizon", lambda r: r.choice([201, 10_000, 10**9])),
    ("mpc", "speed_polygon_sides", lambda r: r.choice([65, 10**7])),
    ("mpc", "ped_sides", lambda r: r.choice([65, 10**6])),
    ("mpc", "tau", lambda r: r.choice([1e-9, 0.001, 0.0099])),
    ("mpc", "max_iter", lambda r: r.choice([10**7, 10**12])),
    ("sim", "substeps", lambda r: r.choice([101, 10**9])),
    ("sim", "duration", lambda r: r.choice([3601.0, 1e9, 1e300])),
    ("lidar", "resolution", lambda r: r.choice([1e-7, 1e-4, 5e-5])),
    ("lidar", "rate_hz", lambda r: r.choice([1e6, 1e12])),
    ("global_planner", "iterations", lambda r: r.choice([10**9, 10**12])),
]


def _yaml_list(pts: list[list[float]]) -> str:
    return "[" + ", ".join(f"[{x:.5f}, {y:.5f}]" for x, y in pts) + "]"


def _circle(n: int, r: float, cx: float, cy: float) -> list[list[float]]:
    return [[cx + r * math.cos(2 * math.pi * i / n), cy + r * math.sin(2 * math.pi * i / n)]
            for i in range(n)]


def gen_limit(r: random.Random) -> tuple:
    sec, key, val = r.choice(LIMITS)
    v = val(r)
    if sec == "global_planner":
        return "limit.yaml", BASE + f"global_planner:\n  goal_region: {{center: [15, 15]}}\n" \
            f"  {key}: {v!r}\n", {}
    text = BASE.replace(f"{sec}:\n", f"{sec}:\n  {key}: {v!r}\n") if f"\n{sec}:\n" in BASE \
        else BASE + f"{sec}:\n  {key}: {v!r}\n"
    return "limit.yaml", text, {}


def gen_sizes(r: random.Random) -> tuple:
    kind = _kind(r, ["obstacles", "pedestrians", "goals", "walls", "grid", "n_sides",
                     "steps", "beams"])
    if kind == "obstacles":
        n = r.choice([1001, 5000])
        items = "".join(f"    - {{position: [{1 + i % 18}, {1 + (i // 18) % 18}], "
                        f"radius: 0.01}}\n" for i in range(n))
        return "n.yaml", BASE.replace("  obstacles:\n", "  obstacles:\n" + items), {}
    if kind == "pedestrians":
        n = r.choice([501, 2000, 10_000])
        items = "".join(f"  - {{id: q{i}, position: [{1 + i % 18}, 3], velocity: [0, 0]}}\n"
                        for i in range(n))
        return "n.yaml", BASE.replace("pedestrians:\n", "pedestrians:\n" + items), {}
    if kind == "goals":
        n = r.choice([1001, 20_000, 100_000])
        items = "".join(f"  - [{1 + i % 18}, 15]\n" for i in range(n))
        return "n.yaml", BASE.replace("goals:\n", "goals:\n" + items), {}
    if kind == "walls":
        polys = [_circle(1000, 0.4, 1 + (i % 19), 1 + (i // 19) % 19) for i in range(21)]
        items = "".join(f"    - {_yaml_list(p)}\n" for p in polys)
        return "n.yaml", BASE.replace("  walls:\n", "  walls:\n" + items), {}
    if kind == "grid":
        res = r.choice([1e-4, 1e-3, 0.005])
        return "n.yaml", BASE.replace("resolution: 0.1", f"resolution: {res}"), {}
    if kind == "n_sides":
        v = r.choice([65, 10**9])
        return "n.yaml", BASE.replace("radius: 0.5}", f"radius: 0.5, n_sides: {v}}}"), {}
    if kind == "steps":
        return "n.yaml", BASE.replace("mpc:\n", "mpc:\n  tau: 0.01\n").replace(
            "duration: 30", "duration: 3600"), {}
    return "n.yaml", BASE + "lidar: {fov: 6.28, resolution: 0.0001}\n", {}


def gen_big(r: random.Random) -> tuple:
    kind = _kind(r, ["wall", "crossed_wall", "unknown_keys", "bomb", "deep_flow",
                     "deep_block", "long_int", "version_true", "long_hex", "big_string"])
    if kind in ("wall", "crossed_wall"):
        n = r.choice([5000, 10_000, 10_001, 20_000])
        pts = _circle(n, 5, 10, 10)
        if kind == "crossed_wall":
            i = r.randrange(n - 1)
            pts[i], pts[i + 1] = pts[i + 1], pts[i]
        return "big.yaml", BASE.replace("  walls:\n", f"  walls:\n    - {_yaml_list(pts)}\n"), {}
    if kind == "unknown_keys":
        n = r.choice([1000, 5000, 20_000])
        return "big.yaml", BASE + "".join(f"key_{i}: {i}\n" for i in range(n)), {}
    if kind == "bomb":
        lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
        for k in range(1, r.choice([6, 9, 12])):
            lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]")
        return "big.yaml", BASE + "\n".join(lines) + f"\ngoals2: *a{k}\n", {}
    if kind == "deep_flow":
        d = r.choice([101, 1000, 100_000])
        return "big.yaml", BASE + "x: " + "[" * d + "]" * d + "\n", {}
    if kind == "deep_block":
        d = r.choice([150, 2000])
        return "big.yaml", BASE + "x:\n" + "".join(" " * (i + 1) + f"k{i}:\n"
                                                    for i in range(d)) + "\n", {}
    if kind == "long_int":
        key = r.choice(["seed", "mpc_horizon", "goal"])
        big = "9" * r.choice([101, 5000, 100_000])
        if key == "seed":
            return "big.yaml", BASE + f"seed: {big}\n", {}
        if key == "goal":
            return "big.yaml", BASE.replace("  - [15, 15]", f"  - [{big}, 15]"), {}
        return "big.yaml", BASE.replace("  horizon: 20", f"  horizon: {big}"), {}
    if kind == "long_hex":
        return "big.yaml", BASE + "seed: 0x" + "f" * 50_000 + "\n", {}
    if kind == "big_string":
        return "big.yaml", BASE.replace("name: fuzz", "name: " + "x" * 3_000_000), {}
    return "big.yaml", BASE.replace("version: 1", "version: true"), {}


def gen_bytes(r: random.Random) -> tuple:
    kind = _kind(r, ["binary", "not_utf8", "control", "oversize", "empty", "nul"])
    if kind == "binary":
        return "b.yaml", bytes(r.randrange(256) for _ in range(r.choice([10, 1000]))), {}
    if kind == "not_utf8":
        raw = BASE.encode()
        i = r.randrange(len(raw))
        return "b.yaml", raw[:i] + b"\xff\xfe" + raw[i:], {}
    if kind == "control":
        i = r.randrange(len(BASE))
        return "b.yaml", BASE[:i] + "\x07" + BASE[i:], {}
    if kind == "oversize":
        return "b.yaml", BASE + "#" * (9 * 1024 * 1024) + "\n", {}
    if kind == "nul":
        return "b.yaml", BASE.replace("fuzz", "fu\x00zz"), {}
    return "b.yaml", "", {}


def gen_referenced(r: random.Random) -> tuple:
    """Replay CSVs and ROS maps that are not what they claim to be."""
    target = r.choice(["replay", "ros_yaml", "ros_image"])
    kind = r.choice(["fifo", "dev_zero", "dir", "secret", "garbage", "huge", "missing",
                     "bomb"])
    _KIND[0] = f"{target}/{kind}"
    extra: dict[str, object] = {}
    name = {"fifo": "ref.fifo", "dev_zero": "/dev/zero", "dir": "refdir",
            "secret": "ref.txt", "garbage": "ref.bin", "huge": "ref.big",
            "missing": "nope.csv", "bomb": "ref.bomb"}[kind]
    if kind == "fifo":
        extra[name] = "FIFO"
    elif kind == "dir":
        extra[name] = "DIR"
    elif kind == "secret":
        extra[name] = f"header\n{SECRET}: {SECRET}\n{SECRET},1,2,3\n"
    elif kind == "garbage":
        extra[name] = bytes(r.randrange(256) for _ in range(2000))
    elif kind == "bomb":  # a billion laughs in 1 KB: 10^9 values once expanded
        lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
        lines += [f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]" for k in range(1, 9)]
        extra[name] = "\n".join(lines) + "\nimage: *a8\n"
    elif kind == "huge":
        extra[name] = "SPARSE"  # a sparse file over every cap
    ref = name if name.startswith("/") else f"./{name}"
    if target == "replay":
        text = BASE.replace("pedestrians:\n", "pedestrians:\n  - {id: r1, behaviour: replay, "
                            f"replay: {{file: '{ref}', ped_id: 1}}}}\n")
        return "ref.yaml", text, extra
    if target == "ros_yaml":
        text = BASE.replace("  resolution: 0.1\n", f"  resolution: 0.1\n  ros_map: {{yaml: "
                            f"'{ref}'}}\n")
        return "ref.yaml", text, extra
    extra["map.yaml"] = (f"image: '{ref}'\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
                         "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    text = BASE.replace("  resolution: 0.1\n", "  resolution: 0.1\n  ros_map: {yaml: "
                        "./map.yaml}\n")
    return "ref.yaml", text, extra


def gen_self(r: random.Random) -> tuple:
    kind = _kind(r, ["fifo", "device", "dir"])
    return {"fifo": "SELF_FIFO", "device": "SELF_DEV", "dir": "SELF_DIR"}[kind], "", {}


def _mutate_value(r: random.Random) -> object:
    return r.choice([
        True, False, None, "", "x" * r.randrange(1, 50), -1, 0, 10**30, -(10**30), 1e308,
        float("inf"), float("nan"), -1e-300, [], {}, [1], [1, 2, 3], {"a": 1},
        r.uniform(-1e6, 1e6), r.randrange(-10**6, 10**6), [[0, 0], [1, 1]], "1e999",
    ])


def gen_mutation(r: random.Random) -> tuple:
    """A shipped scenario with a few random changes (wrong types, keys, values)."""
    from hawheel_core.scenario.yamlio import dump_yaml, parse_yaml

    files = sorted((REPO / "scenarios").rglob("*.yaml"))
    data = parse_yaml(r.choice(files).read_text() if files else BASE).data
    data = data if isinstance(data, dict) else {}
    for _ in range(r.randint(1, 4)):
        node, path = data, []
        for _depth in range(r.randint(1, 4)):
            if isinstance(node, dict) and node:
                k = r.choice(list(node))
            elif isinstance(node, list) and node:
                k = r.randrange(len(node))
            else:
                break
            path.append((node, k))
            node = node[k]
        if not path:
            continue
        parent, k = path[-1]
        op = r.random()
        if op < 0.5:
            parent[k] = _mutate_value(r)
        elif op < 0.7 and isinstance(parent, dict):
            del parent[k]
        elif isinstance(parent, dict):
            parent[k + "_typo" if isinstance(k, str) else "typo"] = _mutate_value(r)
        else:
            parent[k] = _mutate_value(r)
    text = dump_yaml(data)
    if r.random() < 0.2:  # a key given twice
        first = text.splitlines()[0] if text else "version: 1"
        text = text + first + "\n"
    return "mut.yaml", text, {}


GENERATORS = [(gen_mutation, 0.35), (gen_limit, 0.15), (gen_sizes, 0.12), (gen_big, 0.12),
              (gen_bytes, 0.08), (gen_referenced, 0.15), (gen_self, 0.03)]


_KIND: list[str] = [""]


def _kind(r: random.Random, kinds: list[str]) -> str:
    """Pick a case kind and remember it for the report."""
    k = r.choice(kinds)
    _KIND[0] = k
    return k


def make_case(i: int, seed: int, root: Path, only: str | None = None
              ) -> tuple[str, str, Path]:
    """Write case i into its own folder; (generator/kind, file name, scenario path)."""
    r = random.Random(f"{seed}-{i}")
    gens, weights = zip(*[g for g in GENERATORS if only in (None, g[0].__name__[4:])],
                        strict=True)
    gen = r.choices(gens, weights)[0]
    _KIND[0] = ""
    name, content, extra = gen(r)
    d = root / f"case{i:05d}"
    d.mkdir()
    for fname, body in extra.items():
        p = d / fname
        if body == "FIFO":
            os.mkfifo(p)
        elif body == "DIR":
            p.mkdir()
        elif body == "SPARSE":
            with open(p, "wb") as fh:
                fh.truncate(200 * 1024 * 1024)
        else:
            p.write_bytes(body if isinstance(body, bytes) else str(body).encode())
    if name == "SELF_FIFO":
        path = d / "self.yaml"
        os.mkfifo(path)
    elif name == "SELF_DEV":
        path = Path("/dev/zero")
    elif name == "SELF_DIR":
        path = d
    else:
        path = d / name
        path.write_bytes(content if isinstance(content, bytes) else content.encode())
    label = gen.__name__[4:] + (f"/{_KIND[0]}" if _KIND[0] else "")
    return label, name, path


# --- the worker -------------------------------------------------------------------------


def worker(conn) -> None:  # noqa: ANN001 - a multiprocessing connection
    from hawheel_core.scenario import ScenarioError, load_world

    while True:
        job = conn.recv()
        if job is None:
            return
        t0, c0 = time.perf_counter(), time.process_time()
        out: dict = {}
        try:
            load_world(job)
            out["outcome"] = "accepted"
        except ScenarioError as exc:
            out["outcome"] = "refused"
            out["problems"] = [(p.path, p.source, str(p)) for p in exc.problems]
        except BaseException as exc:  # noqa: BLE001 - counted as a traceback
            out["outcome"] = "traceback"
            out["error"] = f"{type(exc).__name__}: {str(exc)[:300]}"
        out["seconds"] = time.perf_counter() - t0
        out["cpu_s"] = time.process_time() - c0
        out["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        conn.send(out)


class Runner:
    """One worker process at a time; restarted after a hang or a crash."""

    def __init__(self) -> None:
        self.ctx = mp.get_context("fork")
        self.proc = None
        self.conn = None
        self.peak_rss = 0.0
        self.peak_seen = 0.0

    def _start(self) -> None:
        parent, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=worker, args=(child,), daemon=True)
        self.proc.start()
        self.conn = parent

    def _cpu(self) -> float:
        """CPU seconds the worker has used (utime + stime from /proc)."""
        try:
            f = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            return 0.0

    def run(self, path: Path, hang: float, hang_wall: float) -> dict:
        """A hang: the case used more than ``hang`` CPU seconds, or ran ``hang_wall``
        seconds of wall time (a blocked read uses no CPU). On a loaded machine wall time
        alone would count slow-because-starved cases as hangs."""
        if self.proc is None or not self.proc.is_alive():
            self._start()
        cpu0, t0 = self._cpu(), time.perf_counter()
        self.conn.send(str(path))
        while not self.conn.poll(0.25):
            used, wall = self._cpu() - cpu0, time.perf_counter() - t0
            if used > hang or wall > hang_wall or not self.proc.is_alive():
                if not self.proc.is_alive():
                    break
                self.kill()
                return {"outcome": "hang", "seconds": wall, "cpu_s": used,
                        "error": f"{used:.1f} s CPU, {wall:.1f} s wall"}
        try:
            res = self.conn.recv()
        except EOFError:
            code = self.proc.exitcode if self.proc is not None else None
            self.kill()
            return {"outcome": "crash", "error": f"worker exit code {code}", "seconds": 0.0}
        self.peak_rss = max(self.peak_rss, res["rss_mb"])
        return res

    def kill(self) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.join(5)
        self.proc = None

    def close(self) -> None:
        if self.proc is not None and self.proc.is_alive():
            self.conn.send(None)
            self.proc.join(5)
        self.kill()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0, help="first seed of the generators")
    ap.add_argument("--hang", type=float, default=5.0,
                    help="CPU seconds after which a case is a hang")
    ap.add_argument("--hang-wall", type=float, default=30.0,
                    help="wall seconds after which a case is a hang (blocked reads)")
    ap.add_argument("--only", default=None, help="one generator (mutation, limit, sizes, "
                    "big, bytes, referenced, self)")
    ap.add_argument("--keep", default=None, help="write the cases here (default: a temp dir, "
                    "removed)")
    args = ap.parse_args()
    root = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="hawheel-fuzz-"))
    root.mkdir(parents=True, exist_ok=True)
    counts = dict.fromkeys(("accepted", "refused", "traceback", "crash", "hang"), 0)
    by_gen: dict[str, dict[str, int]] = {}
    unnamed, leaks, field_named, problems_total = 0, 0, 0, 0
    slowest, slowest_cpu = (0.0, ""), (0.0, "")
    examples: dict[str, list[str]] = {"traceback": [], "crash": [], "hang": [], "unnamed": [],
                                      "leak": []}
    runner = Runner()
    rss_steps: list[str] = []
    t_start = time.perf_counter()
    try:
        for i in range(args.cases):
            gen, _, path = make_case(i, args.seed, root, args.only)
            res = runner.run(path, args.hang, args.hang_wall)
            out = res["outcome"]
            counts[out] += 1
            by_gen.setdefault(gen.split("/")[0], dict.fromkeys(counts, 0))[out] += 1
            if res.get("rss_mb", 0) > runner.peak_seen + 20:
                rss_steps.append(f"case{i:05d} ({gen}): {res['rss_mb']:.0f} MB")
            runner.peak_seen = max(runner.peak_seen, res.get("rss_mb", 0))
            if out != "hang" and res["seconds"] > slowest[0]:
                slowest = (res["seconds"], f"case{i:05d} ({gen})")
            if out != "hang" and res.get("cpu_s", 0.0) > slowest_cpu[0]:
                slowest_cpu = (res["cpu_s"], f"case{i:05d} ({gen})")
            if out in ("traceback", "crash", "hang") and len(examples[out]) < 5:
                examples[out].append(f"case{i:05d} ({gen}): {res.get('error', '')}")
            for fpath, source, text in res.get("problems", []):
                problems_total += 1
                field_named += bool(fpath)
                if not source or not text.startswith(source):
                    unnamed += 1
                    if len(examples["unnamed"]) < 5:
                        examples["unnamed"].append(f"case{i:05d}: {text[:200]}")
                if SECRET in text:
                    leaks += 1
                    if len(examples["leak"]) < 5:
                        examples["leak"].append(f"case{i:05d}: {text[:200]}")
            if (i + 1) % 100 == 0 or i + 1 == args.cases:
                el = time.perf_counter() - t_start
                print(f"{i + 1}/{args.cases} cases, {el:.0f} s: {counts}", file=sys.stderr,
                      flush=True)
    finally:
        runner.close()
        if not args.keep:
            shutil.rmtree(root, ignore_errors=True)
    print("by generator:")
    for gen, c in sorted(by_gen.items()):
        print(f"  {gen:<12} " + "  ".join(f"{k} {v}" for k, v in c.items()))
    for e in rss_steps[-8:]:
        print(f"peak RSS raised by {e}")
    for k, ex in examples.items():
        for e in ex:
            print(f"{k}: {e}")
    load = os.getloadavg()[0]
    summary = {
        "cases": args.cases, "seed": args.seed, **counts,
        "refusals_not_naming_the_file": unnamed, "content_leaks": leaks,
        "problems": problems_total, "problems_naming_a_field": field_named,
        "slowest_s_excluding_hangs": round(slowest[0], 3), "slowest_case": slowest[1],
        "slowest_cpu_s_excluding_hangs": round(slowest_cpu[0], 3),
        "slowest_cpu_case": slowest_cpu[1],
        "peak_rss_mb": round(runner.peak_rss, 1), "seconds": round(time.perf_counter() -
                                                                   t_start, 1),
        "load_avg_1min": round(load, 2),
    }
    print(f"cases {args.cases}: accepted {counts['accepted']}, refusals {counts['refused']}, "
          f"tracebacks {counts['traceback']}, crashes {counts['crash']}, hangs "
          f"{counts['hang']} (> {args.hang:g} s CPU or {args.hang_wall:g} s wall); "
          f"refusals not naming the file {unnamed}, "
          f"content leaks {leaks}; slowest (not a hang) {slowest[0]:.2f} s wall ({slowest[1]}), "
          f"{slowest_cpu[0]:.2f} s CPU ({slowest_cpu[1]}); peak RSS "
          f"{runner.peak_rss:.0f} MB; load {load:.1f}")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
