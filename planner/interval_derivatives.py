"""IPOPT's derivatives of a plan NLP, assembled from one interval's.

A plan NLP (:mod:`planner.nlp`, :mod:`planner.spatial_nlp`) is one SX function of an
interval's local variables (its state, controls, stage twists, helper and next state),
mapped over the ``N`` intervals, plus a few linear rows (the initial state, the goals). The
objective's gradient, the constraints' Jacobian and the Lagrangian's Hessian are then the
interval's own derivatives (symbolic, once, evaluated by CasADi's SX virtual machine per
interval) scattered into the NLP's sparse matrices by constant index maps, and the linear
rows' constant Jacobian. Building is linear in ``N`` and quick; CasADi's MX derivatives of
the whole graph were several times slower to evaluate.

The interval is a function of its step ``h = T / N`` [s], not of the duration ``T``, so that
its derivative functions do not depend on ``N`` and are compiled to C once for every ``N``
(:func:`planner.compiled.compiled`). Where ``T`` is a variable (the minimum-time objective)
its column is ``h``'s over ``N`` (and over ``N²`` in the Hessian's ``(T, T)`` entry).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from .compiled import compiled
from .transcription import Variables

__all__ = ["COMPILED_VALUE_OPTIONS", "compiled_values", "interval_columns", "interval_derivatives"]

#: ``nlpsol``'s options for an NLP whose values call compiled C (:func:`compiled_values`),
#: which CasADi cannot differentiate: its derivatives are :func:`interval_derivatives`', and
#: nlpsol neither builds the gradient of the whole NLP (``nlp_grad``) nor computes ``lam_p``
#: from it (the parametric sensitivity, which nothing in the library reads).
COMPILED_VALUE_OPTIONS: dict[str, Any] = {"no_nlp_grad": True, "calc_lam_p": False}


def interval_columns(var: Variables, N: int, nx: int, nu: int, timed: bool) -> NDArray[np.int64]:
    """``(N, nw[+1])``: the NLP's variable index of each interval's local variable."""

    def index(name: str) -> NDArray[np.int64]:
        start, shape = var.layout[name]
        return start + np.arange(int(np.prod(shape))).reshape(shape, order="F")

    X, U, V, H = index("X"), index("U"), index("V"), index("H")
    blocks = [X[:, :N], U, V.reshape(-1, N, order="F"), H, X[:, 1:]]  # V: 4 stages a column
    if timed:
        blocks.append(index("T").reshape(1, 1).repeat(N, axis=1))
    return np.vstack(blocks).T


def compiled_values(
    interval: ca.Function,
    args: list[Any],
    mapped: list[Any],
    expressions: list[Any],
    *,
    expand: bool = False,
) -> tuple[list[Any], dict[str, Any]]:
    """``expressions`` (the NLP's objective and constraints, built on ``mapped``, the outputs
    of ``interval.map(N)(*args)``) with the intervals evaluated by compiled C, and the
    ``nlpsol`` options they need (:data:`COMPILED_VALUE_OPTIONS`).

    Compiled, the intervals evaluate in a fraction of the virtual machine's time, which
    counts: IPOPT evaluates the values at every iteration, the Newton re-solve the Jacobian
    at every step. The expressions
    come back as they are, with no options, where the interval is not compiled
    (:func:`planner.compiled.compiled`), or with ``expand`` (the solver is to expand the
    graph to SX, which a call of compiled C has no form in).
    """
    if expand:
        return list(expressions), {}
    evaluated = compiled(interval)
    if evaluated is interval:
        return list(expressions), {}
    N = int(mapped[0].size2())
    fast = evaluated.map(N)(*args)
    substituted = ca.graph_substitute(list(expressions), list(mapped), list(fast))
    return list(substituted), dict(COMPILED_VALUE_OPTIONS)


def _scatter(
    local: ca.Sparsity,
    rows: NDArray[np.int64],
    cols: NDArray[np.int64],
    shape: tuple[int, int],
    upper: bool = False,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Where the nonzeros of N local matrices (sparsity ``local``) go in one global matrix.

    ``rows``/``cols`` ``(N, ·)`` give each local row's/column's global index. Returns the
    global (row, column) of each kept nonzero (only the upper triangle with ``upper``) and
    its index among the local nonzeros, interval by interval.
    """
    lr, lc = (np.asarray(a, dtype=np.int64) for a in local.get_triplet())
    N, nnz = rows.shape[0], lr.size
    R, C = rows[:, lr].reshape(-1), cols[:, lc].reshape(-1)
    source = np.arange(N * nnz)
    if upper:
        keep = R <= C
        R, C, source = R[keep], C[keep], source[keep]
    return R, C, source


def _pattern(
    R: NDArray[np.int64],
    C: NDArray[np.int64],
    shape: tuple[int, int],
    source: NDArray[np.int64],
    n_source: int,
    weight: NDArray[np.float64] | None = None,
) -> tuple[ca.Sparsity, ca.DM]:
    """The sparsity of a matrix with entries at (``R``, ``C``), and ``A`` with ``nonzeros =
    A @ values`` where entry ``t`` is ``weight[t] * values[source[t]]`` (default weight 1;
    entries that meet add up)."""
    key = C * shape[0] + R  # column-major: CasADi's nonzero order
    unique, where = np.unique(key, return_inverse=True)
    ur, uc = unique % shape[0], unique // shape[0]
    colind = np.searchsorted(uc, np.arange(shape[1] + 1))
    sp = ca.Sparsity(shape[0], shape[1], colind.tolist(), ur.tolist())
    values = np.ones(len(where)) if weight is None else np.asarray(weight, dtype=float)
    A = ca.DM.triplet(where.tolist(), source.tolist(), ca.DM(values), unique.size, n_source)
    return sp, A


def interval_derivatives(
    interval: ca.Function,
    wt: Any,
    w: Any,
    h: Any,
    eps: Any,
    cols: NDArray[np.int64],
    x_all: Any,
    P: Any,
    cost: Any,
    g_all: Any,
    step: Any,
    eps_param: Any,
    W: Any,
    *,
    first_row: int,
    rows: int,
    values: tuple[Any, Any] | None = None,
) -> dict[str, Any]:
    """``grad_f``, ``jac_g`` and ``hess_lag`` for ``nlpsol``: the intervals' blocks, mapped
    and scattered, plus the constant Jacobian of the linear constraints (initial state,
    goals).

    ``interval(w, h, eps)`` is one interval's ``(g, f)``; ``wt`` its variables (``w``, then
    ``h`` when the duration is a variable); ``step`` the NLP's expression of ``h`` (its
    duration over ``N``). The interval's derivative functions are compiled where a C
    compiler is available (:func:`planner.compiled.compiled`). ``values``: the objective and
    constraints the functions return with their derivatives, if not ``cost`` and ``g_all``
    (the same, evaluated by compiled C: :func:`compiled_values`).
    """
    N = cols.shape[0]
    nv, ng = int(x_all.numel()), int(g_all.numel())
    local_g, local_f = interval(w, h, eps)
    jac = ca.jacobian(local_g, wt)
    sigma = ca.SX.sym("sigma")
    lam = ca.SX.sym("lam", rows)
    hess = ca.hessian(sigma * local_f + ca.dot(lam, local_g), wt)[0]
    name = interval.name()
    local_jac = compiled(ca.Function(f"{name}_jac", [w, h, eps], [jac]))
    local_hess = compiled(ca.Function(f"{name}_hess", [w, h, eps, sigma, lam], [hess]))
    # d/dT = d/dh / N: the chain-rule factor of each local nonzero (T is wt's last entry).
    timed = int(wt.numel()) > int(w.numel())
    t_col = int(wt.numel()) - 1 if timed else -1

    def chain(local: ca.Sparsity, n_copies: int, hessian: bool) -> NDArray[np.float64]:
        lr, lc = (np.asarray(a, dtype=np.int64) for a in local.get_triplet())
        powers = (lc == t_col).astype(int) + ((lr == t_col).astype(int) if hessian else 0)
        return np.tile(float(N) ** -powers, n_copies)

    def nonzeros(M: Any) -> Any:
        return ca.sparsity_cast(M, ca.Sparsity.dense(M.nnz(), 1))

    # Jacobian: the intervals' blocks, then the linear rows (their constant Jacobian).
    row_index = first_row + rows * np.arange(N)[:, None] + np.arange(rows)[None, :]
    R_i, C_i, src_i = _scatter(jac.sparsity(), row_index, cols, (ng, nv))
    is_interval = np.zeros(ng, dtype=bool)
    is_interval[first_row : first_row + rows * N] = True
    linear_rows = np.flatnonzero(~is_interval)
    # Linear in x; their coefficients may be parameters (a goal's tangents).
    J_lin = ca.Function("jl", [x_all, P], [ca.jacobian(g_all[linear_rows.tolist()], x_all)])
    lr, lc = (np.asarray(a, dtype=np.int64) for a in J_lin.sparsity_out(0).get_triplet())
    R = np.r_[R_i, linear_rows[lr]]
    C = np.r_[C_i, lc]
    n_int = N * jac.nnz()
    source = np.r_[src_i, n_int + np.arange(lr.size)]
    weight = np.r_[chain(jac.sparsity(), N, False)[src_i], np.ones(lr.size)]
    sp_J, A_J = _pattern(R, C, (ng, nv), source, n_int + lr.size, weight)
    jac_nz = nonzeros(local_jac.map(N)(W, step, eps_param))
    lin_nz = nonzeros(J_lin(np.zeros(nv), P))
    J = ca.sparsity_cast(ca.mtimes(A_J, ca.vertcat(jac_nz, lin_nz)), sp_J)

    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", ng)
    lam_int = ca.reshape(lam_g[first_row : first_row + rows * N], rows, N)
    R_h, C_h, src_h = _scatter(hess.sparsity(), cols, cols, (nv, nv), upper=True)
    weight_h = chain(hess.sparsity(), N, True)[src_h]
    sp_H, A_H = _pattern(R_h, C_h, (nv, nv), src_h, N * hess.nnz(), weight_h)
    hess_nz = nonzeros(local_hess.map(N)(W, step, eps_param, lam_f, lam_int))
    H = ca.sparsity_cast(ca.mtimes(A_H, hess_nz), sp_H)
    # Gradient of the objective: the intervals' (scattered), or constant (minimum time: T).
    if timed:
        grad_value = ca.Function("gf", [x_all, P], [ca.gradient(cost, x_all)])
        grad: Any = ca.MX(grad_value(np.zeros(nv), np.zeros(int(P.numel()))))
    else:
        local_grad = ca.gradient(local_f, wt)
        gr, _, g_src = _scatter(
            local_grad.sparsity(), cols, np.zeros((N, 1), dtype=np.int64), (nv, 1)
        )
        sp_g, A_g = _pattern(gr, np.zeros_like(gr), (nv, 1), g_src, N * local_grad.nnz())
        grad_fn = compiled(ca.Function(f"{name}_grad", [w, h, eps], [local_grad]))
        grad_nz = nonzeros(grad_fn.map(N)(W, step, eps_param))
        grad = ca.sparsity_cast(ca.mtimes(A_g, grad_nz), sp_g)
    if values is not None:
        cost, g_all = values
    return {
        "grad_f": ca.Function("nlp_grad_f", [x_all, P], [cost, grad]),
        "jac_g": ca.Function("nlp_jac_g", [x_all, P], [g_all, J]),
        "hess_lag": ca.Function("nlp_hess_l", [x_all, P, lam_f, lam_g], [H]),
    }
