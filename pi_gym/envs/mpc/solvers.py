"""Dense QP back-ends for the force QP, one call each: ``solve(H, g, C, lower, upper, start)``.

Each minimises ``0.5 x' H x + g' x`` subject to ``lower <= C x <= upper`` and returns ``x``, or None when the
solver reports a failure. ``daqp`` (a dual active-set solver for small dense QPs) is the default: it was the
fastest at the controller's size in ``benchmarks/mpc.py`` (docs/performance.md); the others go through
qpsolvers and stay available for comparison.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ...extras import require

Solve = Callable[..., NDArray[np.float64] | None]


def _daqp(H, g, C, lower, upper, start=None, iteration_limit: int = 1000):
    import daqp

    x, _, flag, _ = daqp.solve(
        H, g, C, upper, lower, np.zeros(len(upper), np.int32), iter_limit=iteration_limit,
        primal_start=start,
    )  # fmt: skip
    return x if flag >= 1 else None


def _qpsolvers(name: str, warm_start: bool = True) -> Solve:
    """A qpsolvers back-end; ``warm_start=False`` ignores ``start`` (for a solver that misreads it)."""

    def solve(H, g, C, lower, upper, start=None, iteration_limit: int = 1000):
        qpsolvers = require("qpsolvers", "qp", f"the QP solver {name!r}")
        from qpsolvers.warnings import SparseConversionWarning

        finite_upper, finite_lower = np.isfinite(upper), np.isfinite(lower)
        G = np.vstack([C[finite_upper], -C[finite_lower]])
        h = np.concatenate([upper[finite_upper], -lower[finite_lower]])
        with warnings.catch_warnings():  # the sparse solvers' note that they convert dense matrices
            warnings.simplefilter("ignore", SparseConversionWarning)
            return qpsolvers.solve_qp(H, g, G, h, solver=name, initvals=start if warm_start else None)

    return solve


SOLVERS: dict[str, Solve] = {
    "daqp": _daqp,
    "quadprog": _qpsolvers("quadprog"),
    # proxsuite 0.8 takes a start that breaks the constraints (the shifted plan holds no force for a leg that
    # lands) as a sign of infeasibility and stops after one iteration: proxqp starts cold
    "proxqp": _qpsolvers("proxqp", warm_start=False),
    **{name: _qpsolvers(name) for name in ("osqp", "clarabel", "piqp")},
}
"""QP back-ends by name."""


def get_solver(name: str) -> Solve:
    """The back-end of that name; an unknown name lists the valid ones."""
    if name not in SOLVERS:
        raise ValueError(f"unknown QP solver {name!r}; choose from {list(SOLVERS)}")
    return SOLVERS[name]
