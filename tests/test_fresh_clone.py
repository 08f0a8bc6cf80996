"""A copy of the repository without ``../shared`` replays a recorded pedestrian (issue 20).

The copy holds what a fresh clone holds (the files git tracks or would track), sits in
a directory with no sibling ``shared/``, and runs with no pedestrian-data variable and
an empty cache: the ETH/UCY tracks come from the copy's own ``assets/pedestrians``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent("""
    import sys
    from pathlib import Path

    import numpy as np

    from hawheel_core import api, datasets
    from hawheel_core.scenario import parse_scenario, to_world

    here = Path.cwd().resolve()
    assert datasets.data_dir().resolve() == here / "assets" / "pedestrians", datasets.data_dir()
    assert not (here.parent / "shared").exists()
    rows = np.loadtxt(datasets.data_dir() / "zara1.csv", delimiter=",", skiprows=1)
    pid = int(rows[0, 1])
    mine = rows[rows[:, 1] == pid]
    text = (
        "version: 1\\nmap:\\n  bounds: [[-20, -20], [30, 30]]\\n"
        "robot:\\n  pose: [-15, -15, 0]\\ngoals: [[-12, -15]]\\nsim: {duration: 1.2}\\n"
        "pedestrians:\\n  - {id: z, behaviour: replay, "
        f"replay: {{file: zara1, ped_id: {pid}, t_start: {mine[0, 0]}}}}}\\n")
    world = to_world(parse_scenario(text))
    trace = api.run_closed_loop(world)
    t = trace.t
    want = np.stack([np.interp(t, mine[:, 0] - mine[0, 0], mine[:, c]) for c in (2, 3)], 1)
    got = trace.ped_pos[:, 0]
    ok = ~np.isnan(got[:, 0])
    assert ok.sum() >= 5, ok
    assert np.abs(got[ok] - want[ok]).max() < 1e-6, np.abs(got[ok] - want[ok]).max()
    print("replayed", int(ok.sum()), "samples of zara1 pedestrian", pid)
""")


def _clone_files() -> list[str]:
    """Paths (relative to ROOT) a clone of the working tree would hold."""
    if shutil.which("git") and (ROOT / ".git").exists():
        out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others",
                              "--exclude-standard"], cwd=ROOT, capture_output=True,
                             check=True).stdout
        return [p for p in out.decode().split("\0") if p and (ROOT / p).is_file()]
    skip = {".git", "__pycache__", ".pytest_cache", ".ruff_cache"}
    return [str(p.relative_to(ROOT)) for p in ROOT.rglob("*")
            if p.is_file() and not skip & set(p.relative_to(ROOT).parts)]


def test_a_copy_without_shared_replays_a_pedestrian(tmp_path: Path) -> None:
    repo = tmp_path / "clone" / "hawheel"
    for rel in _clone_files():
        if rel.startswith("assets/primitives/"):
            continue   # not needed to replay, and the largest files
        dst = repo / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, dst)
    assert (repo / "assets" / "pedestrians" / "SOURCE.md").is_file()
    env = {k: v for k, v in os.environ.items()
           if k not in ("HAWHEEL_PEDESTRIAN_DATA", "HAWHEEL_PEDESTRIANS")}
    env["PYTHONPATH"] = str(repo)
    env["HAWHEEL_CACHE"] = str(tmp_path / "cache")
    r = subprocess.run([sys.executable, "-c", SCRIPT], cwd=repo, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "replayed" in r.stdout
