"""Motion-primitive databases (SPEC 5, thesis 5.4).

Modules: ``tpbvp`` (one optimal primitive), ``grid`` (profiles, pair keys, the D4
lattice symmetry), ``verify`` (exact sampling, RK4 re-integration, bound checks),
``database`` (file format, ``PrimitiveDatabase``, ``open_database``), ``build``
(parallel / dask / resumable build; ``load_database`` builds a missing profile once),
``footprint`` and ``sweep`` (conservative swept map cells with dwell), ``types`` (the
planner contract). Typical use::

    from hawheel_core.primitives.build import load_database
    from hawheel_core.primitives.footprint import swept_cells
    db = load_database("wheelchair")          # assets/primitives/wheelchair.npz
    rows = db.by_start(hs, vs)                 # table rows leaving (heading hs, speed vs)
    sc = swept_cells(db, 0.1, vehicle)         # cached under ~/.cache/hawheel/
"""
