"""Edges of the lattice: primitive k placed at lattice position p, its collision and crowd cost.

``c(p, k) = cost_k + w_p crowd(p, k)`` (thesis 5.4.2, UpdateConnection), infinite when
any swept cell of the primitive is occupied in the binary layer (off the map counts as
occupied). Crowd cost: ``exposure`` (default) is the time-integral of the mean
occupancy probability under the footprint (additive in time); ``thesis`` sums the
probability at n_sigma points along the primitive (thesis 5.5).

Swept cells are kept for the symmetry representatives only, as column runs mapped by
the lattice symmetries; summed-area tables and prefix sums answer the collision and
crowd sums per run; results are cached per (position, primitive). The index groups
primitives by end (NearNodesToCome) and start (NearNodesToGo) state, sorted by cost.
Modules: ``index``, ``geometry`` (map-independent run geometry, on-disk cache) and
``model`` (``EdgeModel``); details in ``docs/internals.md`` (Lattice edges).
"""

from hawheel_core.rrt.edges.geometry import (
    _GEOMETRY,
    GEOMETRY_VERSION,
    RUN_CHUNK,
    RunGeometry,
    SweptLike,
    row_runs,
    run_geometry,
    sym_runs,
    transform_cells,
)
from hawheel_core.rrt.edges.index import PrimitiveIndex, build_index
from hawheel_core.rrt.edges.model import (
    CACHE_LIMIT_BYTES,
    EVAL_CHUNK,
    HASH_BITS,
    SCALAR_EDGES,
    EdgeModel,
    build_edge_model,
    warm_kernels,
)

__all__ = ["CACHE_LIMIT_BYTES", "EVAL_CHUNK", "GEOMETRY_VERSION", "HASH_BITS", "RUN_CHUNK",
           "SCALAR_EDGES", "EdgeModel", "PrimitiveIndex", "RunGeometry", "SweptLike",
           "_GEOMETRY", "build_edge_model", "build_index", "row_runs", "run_geometry",
           "sym_runs", "transform_cells", "warm_kernels"]
