"""The QP interface every backend implements: status strings, :class:`QpResult` and
:class:`QpWorkspace` (set up once, then only values change; see ``mpc.solver``).

Both backends (``mpc.solver.OsqpWorkspace``, ``mpc.activeset.ActiveSetWorkspace``)
import it, so neither imports the other's module.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

#: Result status strings shared by all backends.
SOLVED = "solved"
INACCURATE = "solved_inaccurate"
INFEASIBLE = "infeasible"
MAX_ITER = "max_iter"
TIME_LIMIT = "time_limit"
ERROR = "error"


@dataclass(frozen=True)
class QpResult:
    """Outcome of one solve."""

    x: np.ndarray
    """Primal solution (n,) (NaN when unavailable)."""
    y: np.ndarray
    """Dual solution (m,) (NaN when unavailable)."""
    status: str
    """One of ``solved``, ``solved_inaccurate``, ``infeasible``, ``max_iter``,
    ``time_limit``, ``error``."""
    iters: int
    """Iterations used."""
    solve_ms: float
    """Wall time of the solve call [ms]."""

    @functools.cached_property
    def usable(self) -> bool:
        """True if ``x`` can be applied (computed once: results are never changed)."""
        return self.status in (SOLVED, INACCURATE) and bool(np.all(np.isfinite(self.x)))


class QpWorkspace:
    """Interface of a warm QP backend."""

    n_setups: int = 0

    def setup(self, P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, l: np.ndarray,
              u: np.ndarray) -> None:
        raise NotImplementedError

    def update(self, q: np.ndarray | None = None, l: np.ndarray | None = None,
               u: np.ndarray | None = None, Ax: np.ndarray | None = None) -> None:
        raise NotImplementedError

    def update_gathered(self, q: np.ndarray, l: np.ndarray, u: np.ndarray,  # noqa: E741
                        values: np.ndarray, perm: np.ndarray) -> None:
        """``update(q=, l=, u=, Ax=values[perm])``: ``A``'s data gathered from ``values``
        by ``perm`` (nnz,) (the same permutation every call of a setup); a backend may
        compose the gather with its own data order."""
        self.update(q=q, l=l, u=u, Ax=values[perm])

    def warm_start(self, x: np.ndarray | None, y: np.ndarray | None) -> None:
        raise NotImplementedError

    def update_diagonal(self, index: np.ndarray, values: np.ndarray) -> None:
        """Set ``P``'s diagonal at the columns ``index`` to ``values``; each such column's
        only entry in ``P`` is its diagonal (a separable variable, e.g. a slack)."""
        raise NotImplementedError

    def update_block(self, block: np.ndarray) -> None:
        """Set ``P``'s leading (k, k) block to ``block`` (dense, symmetric, positive
        definite); ``P`` has no entry joining the first k columns to the others (e.g. the
        inputs' block of the MPC, ``mpc.turn_cost``)."""
        raise NotImplementedError

    def prefix_chains(self, prev: np.ndarray) -> None:
        """Declare columns that are increments of running sums (``t_c = x_c + t_prev[c]``,
        -1: none), a structure a backend may exploit; the default ignores it."""

    def solve(self, max_iter: int | None = None) -> QpResult:
        """Solve; ``max_iter`` caps this solve's iterations below the workspace's cap
        (a step's budget; the backends that support it)."""
        raise NotImplementedError
