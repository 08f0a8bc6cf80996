"""The clairvoyant chair (issue 22): the benchmark's physical limit on blind scenes.

Where people ignore the chair their whole future is fixed by the seed
(:mod:`~hawheel_core.oracle.future`); a space-time A* over the chair's motions
(:mod:`~hawheel_core.oracle.kernel`, driven by :mod:`~hawheel_core.oracle.search`) then
finds the fastest collision-free trajectory to the goal, or brackets the seed as
infeasible. The trajectory is replayed through the benchmark's closed loop
(:mod:`~hawheel_core.oracle.policy`); :mod:`~hawheel_core.oracle.report` writes the
per-suite bound. ``docs/benchmark.md`` (section *Oracle*) states the bound's tolerance.
"""
