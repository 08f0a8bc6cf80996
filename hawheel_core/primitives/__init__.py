"""primitives subpackage."""
