"""Global planner: RRT* Motion Primitives and the exact lattice search (SPEC section 6).

``lattice`` (state indexing), ``edges`` (collision + crowd cost from swept cells),
``rrt_star`` (Algorithms 4-11), ``exact`` (A*), ``problem`` (what both search),
``planner`` (``plan(world, params, db, rng) -> trace.Plan``).
"""

from hawheel_core.rrt.planner import plan

__all__ = ["plan"]
