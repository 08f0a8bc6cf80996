"""The workbench's only door into the core: scenario edge, maps, planner, closed loop.

Thin on purpose: each function forwards to ``hawheel_core.scenario`` or
``hawheel_core.api`` (and ``maps`` for the floor layer). A part of the core that
is not importable yet raises :class:`CoreUnavailableError` with the missing name, so
the GUI can say so instead of crashing.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hawheel_core import scenario as _sc
from hawheel_core.trace import Plan, Trace
from hawheel_core.world import World

REPO_DIR = Path(__file__).resolve().parent.parent
SCENARIO_DIR = REPO_DIR / "scenarios"
DEFAULT_SCENARIO = SCENARIO_DIR / "default.yaml"
#: Largest upload accepted [bytes].
MAX_UPLOAD_BYTES = 1024 * 1024

Scenario = _sc.Scenario
ScenarioError = _sc.ScenarioError
Progress = Callable[[float, str], None]


class CoreUnavailableError(RuntimeError):
    """A core function the workbench needs is not there (yet)."""


def _core(module: str, name: str) -> Callable[..., Any]:
    try:
        mod = importlib.import_module(f"hawheel_core.{module}")
        return getattr(mod, name)
    except (ImportError, AttributeError) as exc:
        raise CoreUnavailableError(
            f"hawheel_core.{module}.{name} is not available: {exc}") from None


# --- scenarios -----------------------------------------------------------------
def list_scenarios() -> list[str]:
    """Scenario files under ``scenarios/`` (paths relative to it, sorted)."""
    if not SCENARIO_DIR.is_dir():
        return []
    return sorted(str(p.relative_to(SCENARIO_DIR)) for p in SCENARIO_DIR.rglob("*.yaml"))


def resolve_scenario(name: str | Path) -> Path:
    """A path as given, else relative to ``scenarios/``."""
    p = Path(name)
    if p.exists() or p.is_absolute():
        return p
    return SCENARIO_DIR / p


def load(path: str | Path) -> Scenario:
    return _sc.load_scenario(path)


def read_text(path: str | Path) -> str | None:
    """The text of a scenario file (the template a save keeps comments from), if readable."""
    try:
        return Path(path).read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError):
        return None


def store_ros_map(dest_dir: Path, name: str, yaml_bytes: bytes,
                  image_bytes: bytes) -> tuple[Path, np.ndarray]:
    """Write an uploaded ROS map pair into ``dest_dir`` (checked first): (YAML, extent)."""
    return _core("ros_map", "store_map_files")(dest_dir, name, yaml_bytes, image_bytes)


def with_ros_map(scenario: Scenario, yaml_path: str, extent: np.ndarray) -> Scenario:
    """The scenario importing that ROS map, bounds = the map's extent."""
    return _core("scenario.convert", "with_ros_map")(scenario, yaml_path, extent)


def parse(text: str | bytes, source: str = "<upload>") -> Scenario:
    """Parse an upload (safe YAML loading in the edge), size-capped."""
    if len(text) > MAX_UPLOAD_BYTES:
        raise ScenarioError([_sc.Problem("", None, f"file larger than {MAX_UPLOAD_BYTES} bytes",
                                         source)], source)
    return _sc.parse_scenario(text, source=source)


def parse_value(text: str, field: str) -> Any:
    """One GUI field's text read as the scenario file would read it (YAML scalar, the
    edge's safe loader): ``"0.5"`` -> 0.5, ``"20"`` -> 20, ``"abc"`` -> "abc" (which the
    model then refuses for a number). Syntax errors name ``field``."""
    from hawheel_core.scenario.yamlio import YamlSyntaxError, parse_yaml

    s = str(text)
    if len(s) > 100 or "\n" in s:
        raise ScenarioError([_sc.Problem(field, None, "expected one value", "<edit>")],
                            "<edit>")
    try:
        return parse_yaml(s).data if s.strip() else None
    except YamlSyntaxError as exc:
        raise ScenarioError([_sc.Problem(field, None, f"cannot read {s!r}: {exc}", "<edit>")],
                            "<edit>") from None


@dataclass(frozen=True)
class ParamDecl:
    """One parameter as declared once (``paramspec.param`` in the core's dataclasses)."""

    key: str
    """``section.field`` as in the scenario file."""
    unit: str
    """SI unit, "" for a count or a pure number."""
    bounds: dict[str, float]
    """The declared bounds by pydantic's names (``ge``, ``gt``, ``le``, ``lt``)."""
    default: Any
    """The default (None when the field has none)."""
    doc: str
    """The field's docstring, one line."""


def _section_class(section: str) -> type:
    """The dataclass of a World section (``mpc`` -> MpcParams, ``crowds`` -> CrowdCluster)."""
    tp = typing.get_type_hints(World)[section]
    for arg in (tp, *typing.get_args(tp)):
        if dataclasses.is_dataclass(arg):
            return arg
    raise KeyError(f"no parameter section {section!r}")


def param_decl(key: str) -> ParamDecl:
    """The declaration of parameter ``section.field`` (unit, bounds, default, docstring)."""
    from hawheel_core.paramspec import spec_of
    from hawheel_core.scenario.models import field_docs

    section, name = key.split(".")
    cls = _section_class(section)
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    spec = spec_of(f)
    default = None if f.default is dataclasses.MISSING else f.default
    return ParamDecl(key, spec.unit, spec.bounds(), default, field_docs(cls).get(name, ""))


def dump(scenario: Scenario, template: str | None = None) -> str:
    """YAML of ``scenario``; with ``template`` (the text it was read from) its comments
    and layout are kept and only edits change."""
    return _sc.dump_scenario(scenario, template)


def to_data(scenario: Scenario) -> dict:
    """The plain data an edit works on (what the YAML file would hold)."""
    return _sc.scenario_to_data(scenario)


def validate(data: dict) -> Scenario:
    return _sc.validate_data(data, source="<edit>")


def save(scenario: Scenario, path: str | Path, template: str | None = None) -> str:
    """Save atomically (keeping ``template``'s comments); returns the text written."""
    return _sc.save_scenario(scenario, path, template)


def to_world(scenario: Scenario, base_dir: str | Path | None = None) -> World:
    return _sc.to_world(scenario, base_dir)


def describe_error(exc: BaseException) -> str:
    """Human-readable lines for a ScenarioError (one per problem) or any error."""
    problems = getattr(exc, "problems", None)
    if not problems:
        return str(exc) or type(exc).__name__
    lines = []
    for p in problems:
        where = f"line {p.line}: " if getattr(p, "line", None) else ""
        path = f"{p.path}: " if getattr(p, "path", "") else ""
        lines.append(f"{where}{path}{p.message}")
    return "\n".join(lines)


# --- maps, planning, closed loop ----------------------------------------------
def layered_map(world: World) -> Any:
    """The layered map (probability layer for the floor)."""
    return _core("maps", "build_layered_map")(world)


def _progress_adapter(progress: Progress | None, label: str) -> Callable[..., None] | None:
    """Accept ``f(fraction)``, ``f(done, total)`` or ``f(fraction, text)`` from the core."""
    if progress is None:
        return None

    def cb(*args: Any, **_kw: Any) -> None:
        frac = 0.0
        if len(args) >= 2 and all(isinstance(a, int | float | np.integer | np.floating)
                                  for a in args[:2]) and float(args[1]) > 0:
            frac = float(args[0]) / float(args[1])
        elif args and isinstance(args[0], int | float | np.integer | np.floating):
            frac = float(args[0])
        progress(min(max(frac, 0.0), 1.0), label)

    return cb


def _call(fn: Callable[..., Any], **kwargs: Any) -> Any:
    """Call with the keyword arguments ``fn`` accepts."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return fn(**kwargs)
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return fn(**kwargs)
    return fn(**{k: v for k, v in kwargs.items() if k in params})


def planner_ready(world: World) -> bool:
    """True when the primitive database of the world's planner is on disk (shipped,
    like ``wheelchair``, or cached), else the first plan builds it, which takes minutes
    (``thesis``: 144,400 TPBVP solves; docs/performance.md). The rest of a first plan's
    setup takes seconds and is not checked here: the swept cells and the planner's run
    geometry are computed by the first plan and cached under ``HAWHEEL_CACHE``."""
    gp = world.global_planner
    if gp is None:
        return False
    return Path(_core("primitives.database", "resolve")(gp.database)).exists()


def plan(world: World, planner: str | None = None, iterations: int | None = None,
         seed: int | None = None, progress: Progress | None = None,
         status: Callable[[str], None] | None = None) -> Plan:
    """Global plan (RRT* or lattice) through ``api.plan``; ``status(text)`` hears of a
    phase without a fraction (the planner's first setup in this process)."""
    fn = _core("api", "plan")
    rng = np.random.default_rng(world.seed if seed is None else seed)
    if status is None and progress is not None:
        status = lambda text: progress(0.0, text)  # noqa: E731
    return _call(fn, world=world, planner=planner, iterations=iterations, rng=rng,
                 progress=_progress_adapter(progress, "planning"), status=status)


#: The chair policies of ``sim.chair`` (``sim.CHAIRS``) as the GUI names them.
CHAIR_LABELS = {"mpc": "MPC", "orca": "ORCA", "sf": "social force", "straight": "straight line"}
BASELINES = ("orca", "sf", "straight")


def chair_label(name: str) -> str:
    return CHAIR_LABELS.get(name, name)


def run(world: World, plan_: Plan | None = None, seed: int | None = None,
        progress: Progress | None = None, chair: str | None = None) -> Trace:
    """Closed loop through ``api.run_closed_loop`` (``sim.simulate`` until the api has
    it); ``chair``: drive with that ``sim.chair`` policy instead of the scenario's."""
    if chair is not None and chair != world.sim.chair:
        import dataclasses

        world = dataclasses.replace(world, sim=dataclasses.replace(world.sim, chair=chair))
    try:
        fn = _core("api", "run_closed_loop")
    except CoreUnavailableError:
        fn = _core("sim", "simulate")
    rng = np.random.default_rng(world.seed if seed is None else seed)
    return _call(fn, world=world, plan=plan_, rng=rng,
                 progress=_progress_adapter(progress, "closed loop"))


def metrics(trace: Trace, world: World) -> dict:
    """Metrics of a run through ``api.run_metrics``."""
    return _core("api", "run_metrics")(trace, world)


# --- benchmark folders (``hawheel bench --out``) -------------------------------------
#: Largest ``episodes.jsonl`` read [bytes].
MAX_EPISODES_BYTES = 64 * 1024 * 1024
OUTCOMES = ("success", "collision", "timeout", "error")


def load_episodes(folder: str | Path) -> list[dict]:
    """The episode records of a bench output folder (``episodes.jsonl``, one JSON object
    a line); ValueError naming the line for a broken one."""
    import json

    path = Path(folder) / "episodes.jsonl"
    if path.stat().st_size > MAX_EPISODES_BYTES:
        raise ValueError(f"{path}: larger than {MAX_EPISODES_BYTES} bytes")
    out = []
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ValueError(f"{path}: line {i}: {exc.msg}") from None
        if not isinstance(rec, dict) or not {"suite", "seed", "planner"} <= rec.keys():
            raise ValueError(f"{path}: line {i}: not an episode (suite, seed, planner)")
        out.append(rec)
    return out


def _clearance(rec: dict) -> float:
    v = rec.get("min_dist_m")
    try:
        x = float(v)
    except (TypeError, ValueError):
        return float("inf")
    return x if np.isfinite(x) else float("inf")


def list_episodes(records: list[dict], outcome: str | None = None,
                  planner: str | None = None, sort: str = "clearance") -> list[dict]:
    """Records with ``outcome`` / ``planner`` (None: all), sorted by smallest clearance
    (``min_dist_m``, surface to surface, episodes without people last), ``"worst"``
    (``bench.plots.worst_first``: collisions, timeouts, then clearance) or ``"seed"``."""
    rows = [r for r in records if (outcome is None or r.get("outcome") == outcome)
            and (planner is None or r.get("planner") == planner)]
    if sort == "worst":
        from hawheel_core.bench.plots import worst_first

        return worst_first(rows)
    if sort == "seed":
        return sorted(rows, key=lambda r: (str(r["planner"]), int(r["seed"])))
    if sort != "clearance":
        raise ValueError(f"unknown sort {sort!r}; expected clearance, worst or seed")
    return sorted(rows, key=lambda r: (_clearance(r), str(r["planner"]), int(r["seed"])))


def worst_episode(records: list[dict], planner: str) -> dict | None:
    """The first episode of ``worst_<planner>.png`` (``bench.plots.worst_first``)."""
    rows = list_episodes(records, planner=planner, sort="worst")
    return rows[0] if rows else None


def episode_run(rec: dict) -> tuple[World, Trace, dict]:
    """Rebuild an episode from its record (suite, seed, planner and the runner's
    overrides: ``bench.runner.job_scene``) and run it through ``sim.simulate``
    (``bench.episode.run_episode``): its world, trace and metrics."""
    from hawheel_core.bench.episode import episode_world, run_episode
    from hawheel_core.bench.metrics import episode_metrics
    from hawheel_core.bench.runner import Job, job_scene

    if rec.get("planner") == "oracle":
        raise ValueError("oracle episodes are replayed by hawheel_core.oracle, not here")
    humans = rec.get("humans") if rec.get("humans") in ("orca", "sf") else None
    variant = None
    if isinstance(rec.get("variant"), dict):  # a named MPC variant (hawheel bench --mpc)
        from hawheel_core.bench.variants import from_record

        variant = from_record(str(rec["planner"]), rec["variant"])
    job = Job(str(rec["suite"]), int(rec["seed"]), str(rec["planner"]), humans,
              rec.get("time_limit"), realtime=bool(rec.get("realtime", False)),
              blind=rec.get("see_robot") is False, perception=bool(rec.get("perception")),
              variant=variant)
    scene = job_scene(job)
    ep = run_episode(scene, job.runs, job.perception)
    return episode_world(scene, job.runs, job.perception), ep.trace, episode_metrics(ep)


def world_scenario(world: World, description: str = "") -> Scenario:
    """The scenario of a world (what ``hawheel bench --save-scenes`` writes)."""
    from hawheel_core.scenario.fromworld import world_to_scenario

    return world_to_scenario(world, description)
