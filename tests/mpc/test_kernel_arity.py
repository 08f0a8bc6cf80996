"""Issue 19: the MPC's compiled kernels take a few named tuples, not dozens of arrays.

Every ``njit`` function of ``mpc.askernel``, ``mpc.rows_kernel`` and ``mpc.qrupdate``
has at most 12 parameters, and the kernels the controller calls take their arrays
grouped by lifetime (``askernel.Factor``/``Rows``/``Work``, ``rows_kernel.Slots``/
``Motion``/``Chair``/...).
"""

from __future__ import annotations

import inspect

import pytest
from numba.core.registry import CPUDispatcher

from hawheel_core.mpc import askernel, passing_kernel, qrupdate, rows_kernel

MODULES = (askernel, rows_kernel, qrupdate, passing_kernel)


def _kernels():
    for mod in MODULES:
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == mod.__name__:
                yield f"{mod.__name__.rsplit('.', 1)[-1]}.{name}", obj


@pytest.mark.parametrize(("name", "kernel"), list(_kernels()), ids=lambda v: v
                         if isinstance(v, str) else "")
def test_no_kernel_over_twelve_parameters(name: str, kernel: CPUDispatcher) -> None:
    n = len(inspect.signature(kernel.py_func).parameters)
    assert n <= 12, f"{name} takes {n} parameters"


def test_the_controller_kernels_take_named_tuples() -> None:
    params = {name: list(inspect.signature(k.py_func).parameters) for name, k in _kernels()}
    assert params["askernel.seed"] == ["qp", "fac", "warm_y", "use_warm", "tol", "ws"]
    assert params["askernel.iterate"] == ["qp", "fac", "tol", "max_iter", "stop_at", "ws"]
    assert params["rows_kernel.position_rows"][:2] == ["sl", "mo"]
    assert len(params["rows_kernel.fill_slots"]) == 7
    assert len(list(_kernels())) >= 30
