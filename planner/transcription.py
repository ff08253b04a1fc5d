"""What every plan NLP shares: named decision variables, named constraints, one solve call.

A plan NLP (:mod:`planner.nlp`, :mod:`planner.spatial_nlp`) lays its decision variables out as
named matrices, its constraints as named blocks, and calls a CasADi ``nlpsol``; a failure
names the worst-violated block, so an error can say *which* constraint did not hold.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .exceptions import InputError, SolverError, UnknownNameError

__all__ = [
    "FATROP_STATUS",
    "NLP_SOLVERS",
    "WARM_START_OPTIONS",
    "Constraints",
    "Variables",
    "goal_sensitivity",
    "nlp_solver_options",
    "run_nlp_solver",
    "worst_violation",
]

#: CasADi NLP solvers a plan NLP accepts by name.
NLP_SOLVERS = ("ipopt", "sqpmethod", "fatrop", "blocksqp")


#: Options of a solver started at (primal and dual) a neighbouring problem's solution.
WARM_START_OPTIONS: dict[str, dict[str, Any]] = {
    "ipopt": {
        "ipopt.warm_start_init_point": "yes",
        "ipopt.mu_init": 1e-6,
        "ipopt.warm_start_bound_push": 1e-9,
        "ipopt.warm_start_bound_frac": 1e-9,
        "ipopt.warm_start_slack_bound_push": 1e-9,
        "ipopt.warm_start_slack_bound_frac": 1e-9,
        "ipopt.warm_start_mult_bound_push": 1e-9,
    },
}


def nlp_solver_options(solver: str, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Quiet, tight default options for ``solver``, updated with ``extra``.

    Raises:
        UnknownNameError: If ``solver`` is not one of :data:`NLP_SOLVERS`.
    """
    if not isinstance(solver, str) or solver not in NLP_SOLVERS:
        raise UnknownNameError("solver", str(solver), NLP_SOLVERS)
    if extra is not None and (
        not isinstance(extra, dict) or not all(isinstance(k, str) for k in extra)
    ):
        raise InputError("solver_options", extra, "None or a dict of option names to values")
    options: dict[str, Any] = {"print_time": 0}
    if solver == "ipopt":
        options.update(
            {
                # A trial point of IPOPT's line search outside the physics' domain (a NaN in
                # g) is an ordinary event that IPOPT backtracks from; CasADi would print a
                # warning for each. A failed solve still reports its status.
                "show_eval_warnings": False,
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "ipopt.tol": 1e-8,
                "ipopt.max_iter": 1000,
                "ipopt.mu_strategy": "adaptive",
            }
        )
    elif solver in ("sqpmethod", "blocksqp"):
        options.update({"print_header": False, "print_iteration": False})
        if solver == "sqpmethod":
            # The plan NLP's exact Hessian is indefinite and qrqp needs a convex QP: without
            # regularisation qrqp raised on the first iteration (and dumped every input to
            # stdout). error_on_fail=False lets sqpmethod report a failed subproblem as a
            # non-converged solve instead of raising; print_status silences its messages.
            options.update(
                {
                    "print_status": False,
                    "convexify_strategy": "regularize",
                    "max_iter": 100,
                    "qpsol": "qrqp",
                    "qpsol_options": {
                        "print_iter": False,
                        "print_header": False,
                        "print_info": False,
                        "error_on_fail": False,
                    },
                }
            )
    elif solver == "fatrop":
        # Unstructured (a general interior point) unless the NLP passes its stage structure:
        # the card's plan NLP does (planner.stage_order).
        options.update({"fatrop.print_level": 0, "structure_detection": "none"})
    options.update(extra or {})
    return options


@dataclass
class Variables:
    """Decision variables as named matrices, with their bounds (scaled units).

    ``symbolic`` is the CasADi symbol type (``ca.MX``, the default, or ``ca.SX``: an NLP
    written in SX is quicker to build and to evaluate than an MX one expanded later).
    """

    symbolic: Any = ca.MX
    layout: dict[str, tuple[int, tuple[int, ...]]] = field(default_factory=dict)
    symbols: list[Any] = field(default_factory=list)
    size: int = 0
    lower: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    upper: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def add(self, name: str, rows: int, cols: int) -> Any:
        """A new ``rows × cols`` matrix of variables (of :attr:`symbolic`), unbounded."""
        symbol = self.symbolic.sym(name, rows, cols)
        self.layout[name] = (self.size, (rows, cols))
        self.symbols.append(symbol)
        self.size += rows * cols
        self.lower = np.r_[self.lower, np.full(rows * cols, -np.inf)]
        self.upper = np.r_[self.upper, np.full(rows * cols, np.inf)]
        return symbol

    def bound(self, name: str, rows: slice, low: float, high: float) -> None:
        """Bound rows ``rows`` of matrix ``name`` (all columns) to ``[low, high]``."""
        start, shape = self.layout[name]
        mask = np.zeros(shape, dtype=bool)
        mask[rows, :] = True
        flat = np.flatnonzero(mask.reshape(-1, order="F")) + start
        self.lower[flat], self.upper[flat] = low, high

    def vector(self) -> Any:
        """All variables as one column."""
        return ca.vertcat(*[ca.vec(s) for s in self.symbols])

    def unpack(self, x: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
        """Split a decision vector into the named matrices."""
        out = {}
        for name, (start, shape) in self.layout.items():
            size = int(np.prod(shape))
            out[name] = np.asarray(x[start : start + size]).reshape(shape, order="F")
        return out

    def pack(self, arrays: dict[str, NDArray[np.float64]]) -> NDArray[np.float64]:
        """The inverse of :meth:`unpack`."""
        x = np.zeros(self.size)
        for name, (start, shape) in self.layout.items():
            size = int(np.prod(shape))
            x[start : start + size] = np.asarray(arrays[name], dtype=float).reshape(-1, order="F")
        return x

    def midpoint(self) -> NDArray[np.float64]:
        """A default starting point: the middle of the (clipped) bounds."""
        return 0.5 * (np.clip(self.lower, -1e3, 1e3) + np.clip(self.upper, -1e3, 1e3))


@dataclass
class Constraints:
    """Constraints as named blocks ``low <= expr <= high``."""

    blocks: list[tuple[str, int, int]] = field(default_factory=list)
    exprs: list[Any] = field(default_factory=list)
    lower: list[NDArray[np.float64]] = field(default_factory=list)
    upper: list[NDArray[np.float64]] = field(default_factory=list)
    size: int = 0

    def add(self, name: str, expr: Any, low: Any, high: Any) -> None:
        """Add the block ``low <= expr <= high`` (bounds broadcast)."""
        n = int(expr.numel())
        self.exprs.append(ca.vec(expr))
        self.lower.append(np.broadcast_to(np.asarray(low, dtype=float), (n,)))
        self.upper.append(np.broadcast_to(np.asarray(high, dtype=float), (n,)))
        self.blocks.append((name, self.size, self.size + n))
        self.size += n

    def add_columns(self, expr: Any, blocks: list[tuple[str, int, Any, Any]]) -> None:
        """Add a matrix ``expr`` whose columns are alike, one set of named blocks per column.

        ``blocks`` split each column's rows: ``(name, rows, low, high)``, with ``{k}`` in the
        name replaced by the column's index. The rows go in column by column, as if each
        column's blocks were added in turn, but as one expression (a small graph).
        """
        rows, cols = int(expr.size1()), int(expr.size2())
        if sum(b[1] for b in blocks) != rows:
            raise ValueError("the blocks do not add up to the expression's rows")
        self.exprs.append(ca.vec(expr))
        low = np.concatenate(
            [np.broadcast_to(np.asarray(lo, float), (r,)) for _, r, lo, _ in blocks]
        )
        high = np.concatenate(
            [np.broadcast_to(np.asarray(hi, float), (r,)) for _, r, _, hi in blocks]
        )
        self.lower.append(np.tile(low, cols))
        self.upper.append(np.tile(high, cols))
        for k in range(cols):
            for name, r, _, _ in blocks:
                self.blocks.append((name.format(k=k), self.size, self.size + r))
                self.size += r

    def vector(self) -> Any:
        """All constraint expressions as one column."""
        return ca.vertcat(*self.exprs)

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(lbg, ubg)``."""
        return np.concatenate(self.lower), np.concatenate(self.upper)

    def multipliers(self, lam_g: NDArray[np.float64], name: str) -> NDArray[np.float64] | None:
        """The multipliers of the block ``name`` (``None`` if there is no such block)."""
        for block, start, stop in self.blocks:
            if block == name:
                return np.asarray(lam_g[start:stop], dtype=float)
        return None

    def name(self, index: int) -> str:
        """The block and row of constraint ``index``, e.g. ``"goal_contacts[1]"``."""
        for name, start, stop in self.blocks:
            if start <= index < stop:
                return f"{name}[{index - start}]"
        return f"g[{index}]"


#: fatrop's return flags (its ``IpSolverReturnFlag``, in order) by IPOPT's names for the same
#: outcomes, so that a caller reads one vocabulary (CasADi reports only "1" for every failure).
FATROP_STATUS = (
    "Solve_Succeeded",
    "Maximum_Iterations_Exceeded",
    "Search_Direction_Becomes_Too_Small",
    "Solved_To_Acceptable_Level",
    "Infeasible_Problem_Detected",
    "Feasible_Point_Found",
    "Diverging_Iterates",
    "Error_In_Step_Computation",
    "Invalid_Option",
    "Internal_Error",
    "Unknown",
)


def _status(stats: dict[str, Any]) -> tuple[str, bool]:
    """The solver's status and whether it solved (IPOPT's acceptable point counts, as in
    CasADi's IPOPT interface; fatrop's too, which CasADi counts as a failure)."""
    fatrop = stats.get("fatrop")
    flag = fatrop.get("return_flag") if isinstance(fatrop, dict) else None
    if isinstance(flag, int) and 0 <= flag < len(FATROP_STATUS):
        status = FATROP_STATUS[flag]
        return status, status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    return str(stats.get("return_status", stats.get("success"))), bool(stats.get("success", False))


def goal_sensitivity(
    lam_g: NDArray[np.float64],
    constraints: Constraints,
    *,
    length_scale: float,
    objective_scale: float = 1.0,
) -> dict[str, Any]:
    """How the optimal objective changes with the goal, from the multipliers of its rows.

    A goal row ``g(x) − b = 0`` with multiplier ``λ`` (Lagrangian ``f + λᵀg``) has
    ``∂f*/∂b = −λ``. Returns ``theta`` [objective per rad] (row ``goal_rotation``),
    ``contacts`` ``(n, 2)`` [objective per m] (``goal_contacts``) and ``position`` ``(2,)``
    [objective per m] (``goal_translation``), each ``None`` where the NLP has no such row, as
    JSON-ready numbers. ``length_scale``: the NLP's lengths per metre (1e3 for mm);
    ``objective_scale``: the plan's objective units per NLP objective unit.
    """
    out: dict[str, Any] = {}
    for key, name, scale in (
        ("theta", "goal_rotation", 1.0),
        ("contacts", "goal_contacts", length_scale),
        ("position", "goal_translation", length_scale),
    ):
        lam = constraints.multipliers(lam_g, name)
        if lam is None or lam.size == 0:
            out[key] = None
            continue
        value = -lam * scale * objective_scale
        out[key] = float(value[0]) if key == "theta" else value.reshape(-1, 2).tolist()
    if out["position"] is not None:
        out["position"] = out["position"][0]
    return out


def worst_violation(
    x: NDArray[np.float64], g: NDArray[np.float64], variables: Variables, constraints: Constraints
) -> tuple[float, str]:
    """The largest violation of the constraints' and the variables' bounds at ``x`` (with
    constraint values ``g``), and the name of the constraint (or ``"variable bounds"``)."""
    lbg, ubg = constraints.bounds()
    violation = np.maximum(lbg - g, 0.0) + np.maximum(g - ubg, 0.0)
    bound_violation = np.maximum(variables.lower - x, 0.0) + np.maximum(x - variables.upper, 0.0)
    worst = int(np.argmax(violation)) if violation.size else 0
    worst_value = float(violation.max(initial=0.0))
    worst_name = constraints.name(worst)
    if bound_violation.max(initial=0.0) > worst_value:
        worst_value, worst_name = float(bound_violation.max()), "variable bounds"
    return worst_value, worst_name


def run_nlp_solver(
    solver: Any,
    name: str,
    args: dict[str, Any],
    variables: Variables,
    constraints: Constraints,
) -> dict[str, Any]:
    """Call a built ``nlpsol`` and report its solution, status and worst violation.

    Returns:
        ``x``, ``arrays`` (unpacked), ``lam_x``, ``lam_g``, ``f``, ``status``, ``success``,
        ``iterations``, ``solve_time_s``, ``worst_violation``, ``worst_constraint``.

    Raises:
        SolverError: If the solver raises (a crash, not a failure to converge: that is
            reported in ``success``/``status``).
    """
    lbg, ubg = constraints.bounds()
    t0 = time.perf_counter()
    try:
        sol = solver(**args, lbx=variables.lower, ubx=variables.upper, lbg=lbg, ubg=ubg)
    except RuntimeError as exc:
        raise SolverError(name, "exception", str(exc)) from exc
    elapsed = time.perf_counter() - t0
    stats = solver.stats()
    x = np.asarray(sol["x"], dtype=float).reshape(-1)
    g = np.asarray(sol["g"], dtype=float).reshape(-1)
    worst_value, worst_name = worst_violation(x, g, variables, constraints)
    status, solved = _status(stats)
    ok = solved and np.all(np.isfinite(x))
    return {
        "x": x,
        "arrays": variables.unpack(x),
        "lam_x": np.asarray(sol["lam_x"]).reshape(-1),
        "lam_g": np.asarray(sol["lam_g"]).reshape(-1),
        "f": float(sol["f"]),
        "status": status,
        "success": bool(ok),
        "iterations": int(stats.get("iter_count", -1)),
        "solve_time_s": elapsed,
        "worst_violation": worst_value,
        "worst_constraint": worst_name,
    }
