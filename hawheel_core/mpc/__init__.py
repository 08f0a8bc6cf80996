"""mpc subpackage."""
