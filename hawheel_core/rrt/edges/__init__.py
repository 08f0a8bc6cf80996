"""Edges of the lattice: primitives placed at lattice positions, their collision and crowd cost.

An edge is primitive k started at lattice position p. Its cost is
``c(p, k) = cost_k + w_p * crowd(p, k)`` (infinite when it collides).

Collision: any of the primitive's swept map cells (``SweptCells``, offsets from the
map cell whose lower-left corner is p) is occupied in the binary layer; cells off
the map count as occupied.

Crowd cost, ``exposure`` mode (default): the exposure time [s]
``crowd = integral pbar(t) dt``, pbar(t) the mean probability under the footprint at
time t, computed as ``crowd = sum_c dwell_c p_c / m`` over the swept cells (dwell_c =
time cell c spends under the footprint) with ``m = sum dwell / sum duration`` over the
whole database, the mean number of cells under the footprint (one constant, so a
primitive wholly inside a crowd of probability p costs p times its duration). It is
additive in time: splitting a primitive into two pieces at an intermediate state
leaves the total unchanged (the thesis count below grows with the number of pieces).
``thesis`` mode: ``crowd = sum_{j=1..n_sigma} p(x_j)``, the probability at n_sigma
positions equally spaced in time along the primitive's centre line (thesis 5.5).

Memory: swept cells are kept for the symmetry representatives only (``SweptCells.rep_*``,
SPEC 5) as *runs*: maximal stretches of consecutive cells in one column (the order in
which ``primitives.footprint`` lists them, so no sort is needed). A table primitive is
its representative mapped by ``sym`` (mirror y -> -y - 1, then quarter turns
(x, y) -> (-y - 1, x), exact on the map grid): a column run maps to a column run (even
number of quarter turns) or a row run (odd). Only the base runs are kept, (x, y0, y1)
int16 (``run_base``): symmetry element s puts run q's first cell at
``sym_base[s] + stride_s x + (y0 or -y1)`` (``symtab``: the signed line stride and
whether the run keeps ascending order), one past its end ``y1 - y0 + 1`` cells
further, in a "row space" (prefix sums along rows, stride mw + 1) or a "column space"
(prefix sums along columns of the transposed layers).

Speed: two summed-area tables (occupied cells; cells with p > 0) answer in four
look-ups each whether the primitive's bounding box holds an obstacle / a crowd; only
then, per run, two look-ups in prefix sums count occupied cells (collision) and
crowded cells (crowd, for the collision-free edges only); a run in
one constant-probability stretch adds p * (its dwell); a run crossing changes of
probability is summed as p(first cell) times its dwell plus, per change of probability
inside it (``change_pos``), the step times the run's dwell beyond the change (a partial
sum of the swept cells' own dwell array, no per-cell copy), all runs at once.
The map-independent part (runs, boxes, cumulative dwell: ``run_geometry``) is computed
once per (table, swept cells) and persisted under ``HAWHEEL_CACHE`` (~/.cache/hawheel)
as ``runs-<digest>.npz`` (digest of the swept cells, the table and the mode; atomic
write), so later processes load it (0.7 s instead of 3-5 s for the wheelchair database).
Vectorised over edges; batches of at most ``SCALAR_EDGES`` edges take a scalar path
without per-call array overhead.
Results are kept in a dense lazily filled cache over (position, primitive), float32,
storing ``crowd + 1`` (0 = not computed yet, inf = collision); ``np.zeros`` memory is
only committed for the pages actually touched. When that table would exceed
``cache_limit`` (big databases), a 4-way set-associative hash cache of 2^20 entries
(key int32 + value float32, 8 MB; buckets of 4 slots, a miss in a full bucket overwrites
one, ``edgekernel``) takes its place (6.2a, wheelchair database: ~340k distinct edges in
700k RRT* iterations). A direct-mapped table of 2^21 entries (16 MB) re-evaluated 24%
more edges than 2^23 but ran no slower; the 4-way one of half that size loses fewer
edges to collisions than either.

Index: for each (end heading, end speed) group the primitives ending there (for
NearNodesToCome: a sample's candidate predecessors are those primitives shifted
back from its position), and for each (start heading, start speed) the primitives
starting there (NearNodesToGo, expansion of the exact search); each group is
sorted by primitive cost so that a cost radius is a prefix.

Package: ``index`` (``PrimitiveIndex``, ``build_index``), ``geometry`` (the
map-independent run geometry, ``row_runs``, the on-disk cache) and ``model``
(``EdgeModel``, ``build_edge_model``); everything is importable from here.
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
