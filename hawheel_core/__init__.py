"""hawheel core: models, maps, MPC, motion primitives, RRT* and the closed loop."""

__version__ = "0.1.0"
