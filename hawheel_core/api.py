"""The one facade the workbench and the CLI call.

Each section below belongs to one part of the core; functions here only wire
(load, plan, run, measure) and hold no algorithm code.
"""

from __future__ import annotations

# --- scenarios -------------------------------------------------------------

# --- closed loop (sim, metrics) --------------------------------------------

# --- global planning (rrt, lattice, segmentation) --------------------------

# --- primitives ------------------------------------------------------------
