"""The MPC settings of situations recorded before ``ped_growth`` 0.15 and
``personal_gap_ramp`` 4 s became the defaults (docs/benchmark.md, "the ramp with a
faster-growing box"): tests whose premise is such a situation (a time-out, a swerve, an
at-fault contact the feature under test removes) pin these, as they pin their other
recorded settings."""

from __future__ import annotations

#: ``MpcParams`` fields as they were when those situations were recorded.
EARLIER_GAP = {"ped_growth": 0.1, "personal_gap_ramp": 0.0}
