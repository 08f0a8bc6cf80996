"""The hawheel workbench: a thin viser app over ``hawheel_core.api``."""
