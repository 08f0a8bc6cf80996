"""The local planner: linear MPC among pedestrians (thesis ch. 4, SPEC 3).

Modules: ``problem`` (prediction matrices, condensed cost, fixed-sparsity QP
assembly), ``constraints`` (half-planes from obstacle polygons, speed rows),
``solver`` (the QP workspace interface, the OSQP backend, the only osqp import),
``activeset`` (the default dense dual active-set backend), ``pose`` (final pose control and
waypoints), ``controller`` (the step the simulator calls: ``make_controller``,
``controller_step``, ``notify_applied``, ``Obstacles``, ``ControlOutput``,
``STATUS_NAMES``).
"""
