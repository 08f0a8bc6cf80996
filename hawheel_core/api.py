"""The one facade the workbench and the CLI call.

Each section below belongs to one part of the core; functions here only wire
(load, plan, run, measure) and hold no algorithm code.
"""

from __future__ import annotations

# --- scenarios -------------------------------------------------------------
from hawheel_core.scenario import (  # noqa: E402, F401  (re-exported)
    Problem,
    Scenario,
    ScenarioError,
    dump_scenario,
    load_scenario,
    load_world,
    parse_scenario,
    save_scenario,
    scenario_json_schema,
    to_world,
    validate_data,
)

# --- closed loop (sim, metrics) --------------------------------------------

# --- global planning (rrt, lattice, segmentation) --------------------------

# --- primitives ------------------------------------------------------------
