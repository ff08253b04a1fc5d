"""Solving quadratic programs through qpsolvers, with tolerances that make answers exact.

One place knows the backends: which are installed, which settings each needs to reach the
accuracy this package promises (1e-8 against closed forms, where OSQP's default 1e-3 is far
off), and how each reports failure. Every backend failure becomes a
:class:`~planner.exceptions.SolverError` carrying the backend's status.
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ._validation import positive_scalar
from .exceptions import InputError, SolverError, UnknownNameError

if TYPE_CHECKING:
    import qpsolvers

__all__ = [
    "DEFAULT_QP_SOLVER",
    "TIGHT_QP_SETTINGS",
    "available_qp_solvers",
    "solve_qp_problem",
    "sparse_backends",
]

DEFAULT_QP_SOLVER = "osqp"
"""Backend used when none is named."""

# Settings per backend for answers accurate to ~1e-10 on the small, well-scaled QPs of this
# package. OSQP needs polishing and tight tolerances: at its defaults (eps 1e-3) it is off by
# up to 10% of the velocity scale on box-constrained instances.
TIGHT_QP_SETTINGS: dict[str, dict[str, Any]] = {
    "osqp": {
        "eps_abs": 1e-12,
        "eps_rel": 1e-12,
        "polish": True,
        "max_iter": 200_000,
        "scaling": 10,
    },
    "clarabel": {"tol_gap_abs": 1e-12, "tol_gap_rel": 1e-12, "tol_feas": 1e-12},
    "proxqp": {"eps_abs": 1e-12, "eps_rel": 0.0},
    "piqp": {"eps_abs": 1e-12, "eps_rel": 1e-12},
    "highs": {"dual_feasibility_tolerance": 1e-12, "primal_feasibility_tolerance": 1e-12},
    # At its default primal tolerance (1e-6) daqp let bounds be broken by up to 8e-7.
    "daqp": {"primal_tol": 1e-12},
}


def available_qp_solvers() -> list[str]:
    """Names of the qpsolvers backends installed here, sorted."""
    import qpsolvers  # on first use: qpsolvers and SciPy's sparse matrices load slowly

    return sorted(qpsolvers.available_solvers)


def sparse_backends() -> frozenset[str]:
    """The qpsolvers backends that take only sparse (CSC) matrices."""
    import qpsolvers

    return frozenset(qpsolvers.sparse_solvers) - frozenset(qpsolvers.dense_solvers)


def solve_qp_problem(
    problem: qpsolvers.Problem,
    solver: str = DEFAULT_QP_SOLVER,
    settings: dict[str, Any] | None = None,
    *,
    accuracy: float = 1e-9,
) -> NDArray[np.float64]:
    """Solve a :class:`qpsolvers.Problem` and return its primal solution.

    Args:
        problem: The QP (``½xᵀPx + qᵀx`` subject to ``Gx <= h``, ``Ax = b``, ``lb <= x <= ub``).
        solver: Backend name, one of :func:`available_qp_solvers`.
        settings: Backend options; default :data:`TIGHT_QP_SETTINGS` for that backend.
            Given options replace the defaults key by key.
        accuracy: Largest KKT residual (primal, dual, duality gap) accepted from a backend
            that reports success, relative to the problem's size (``max|q|``, ``max|P|``,
            ``max|h|, max|b|``, or 1 if all vanish).

    Raises:
        UnknownNameError: If ``solver`` is not installed (the message lists those that are).
        SolverError: If the backend fails, with its status, or returns a non-finite point.
    """
    import qpsolvers

    installed = available_qp_solvers()
    if not isinstance(solver, str) or solver not in installed:
        raise UnknownNameError("solver", str(solver), installed)
    if not isinstance(problem, qpsolvers.Problem):
        raise InputError("problem", type(problem).__name__, "a qpsolvers.Problem")
    if settings is not None and not isinstance(settings, dict):
        raise InputError("settings", settings, "a dict of backend options or None")
    accuracy = positive_scalar("accuracy", accuracy)
    options = dict(TIGHT_QP_SETTINGS.get(solver, {}))
    if solver == "osqp" and problem.G is None and problem.lb is None and problem.ub is None:
        # Nothing to polish against without inequalities (and OSQP 1.x then prints a notice
        # on stdout even when not verbose, osqp/osqp#785).
        options["polish"] = False
    options.update(settings or {})
    if solver == "clarabel" and all(
        m is None for m in (problem.G, problem.A, problem.lb, problem.ub)
    ):
        # qpsolvers hands unconstrained problems to SciPy's LSQR instead of Clarabel and then
        # may call a positive-definite problem unbounded; one vacuous row (0·x <= 1) keeps
        # the solve in Clarabel.
        problem = qpsolvers.Problem(problem.P, problem.q, np.zeros((1, problem.q.size)), np.ones(1))
    if solver in sparse_backends():
        problem = _as_sparse(problem)
    with warnings.catch_warnings(record=True) as caught, _quiet_stdout():
        warnings.simplefilter("always")
        try:
            solution = qpsolvers.solve_problem(problem, solver=solver, **options)
        except Exception as exc:  # any backend internals: wrap, never leak
            raise SolverError(solver, type(exc).__name__, str(exc)) from exc
    if not solution.found or solution.x is None:
        raise SolverError(solver, _status(solution, caught), "no solution found")
    x = np.asarray(solution.x, dtype=float)
    if x.shape != problem.q.shape or not np.all(np.isfinite(x)):
        raise SolverError(solver, _status(solution, caught), "returned a non-finite point")
    # A status of "solved" is not proof (OSQP's polish can accept a point far from optimal,
    # osqp/osqp#790): check the KKT conditions ourselves where the backend returned duals.
    residual = _kkt_residual(solution)
    if residual > accuracy * _scale(problem):
        raise SolverError(
            solver,
            _status(solution, caught),
            f"reported success but its KKT residual is {residual:.3g}",
        )
    return x


def _scale(problem: qpsolvers.Problem) -> float:
    """Size of the problem's data, to make the KKT acceptance test relative."""
    sizes = [
        np.max(np.abs(np.asarray(m.todense() if hasattr(m, "todense") else m)), initial=0.0)
        for m in (problem.q, problem.P, problem.h, problem.b)
        if m is not None
    ]
    scale = float(max(sizes, default=0.0))
    return scale if scale > 0 else 1.0


def _as_sparse(problem: qpsolvers.Problem) -> qpsolvers.Problem:
    import qpsolvers
    import scipy.sparse as sp

    def csc(m: Any) -> Any:
        return None if m is None else sp.csc_matrix(m)

    return qpsolvers.Problem(
        csc(problem.P),
        problem.q,
        csc(problem.G),
        problem.h,
        csc(problem.A),
        problem.b,
        problem.lb,
        problem.ub,
    )


def _status(solution: qpsolvers.Solution, caught: list[warnings.WarningMessage]) -> str:
    extras = solution.extras or {}
    info = extras.get("info")
    if info is not None and hasattr(info, "status"):
        return str(info.status)
    if "status" in extras:
        return str(extras["status"])
    if caught:
        return "; ".join(str(w.message) for w in caught)
    return "not reported by the backend"


def _kkt_residual(solution: qpsolvers.Solution) -> float:
    """Largest of the primal, dual and duality-gap residuals; 0 where duals are missing."""
    worst = 0.0
    for check in (solution.primal_residual, solution.dual_residual, solution.duality_gap):
        try:
            value = float(check())
        except Exception:  # a backend without duals: only the checks it supports count
            continue
        if np.isfinite(value):
            worst = max(worst, abs(value))
    return worst


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level writes to stdout (backends that print regardless of ``verbose``)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real file descriptor: nothing to do
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), fd)
            yield
    finally:
        with contextlib.suppress(OSError, ValueError):
            sys.stdout.flush()
        os.dup2(saved, fd)
        os.close(saved)
