"""The clairvoyant chair (issue 22): the benchmark's physical limit on blind scenes.

Where people ignore the chair their whole future is fixed by the seed
(:mod:`~hawheel_core.oracle.future`). A space-time A* over the chair's motions
(:mod:`~hawheel_core.oracle.kernel`, driven by :mod:`~hawheel_core.oracle.search`) finds
a witness, the fastest collision-free trajectory of its lattice to the goal, which is
replayed through the benchmark's closed loop (:mod:`~hawheel_core.oracle.policy`); a
reachable-set certificate (:mod:`~hawheel_core.oracle.certificate`) proves a seed
infeasible for every chair with our footprint and limits, or bounds any chair's arrival
from below; seeds with neither are unknown. :mod:`~hawheel_core.oracle.report` writes the
per-suite bound; ``docs/benchmark.md`` (section *Oracle*) states it.
"""
