"""rrt subpackage."""
