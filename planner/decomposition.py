r"""The rigid-body / non-rigid-body (RB/NRB) split of fingertip motion (Kao & Cutkosky).

Given stacked contact twists ``v`` (each in its contact frame), a grasp Jacobian ``J`` and
symmetric positive-definite weights ``W``, the RB part is the ``W``-orthogonal projection of
``v`` onto ``range(J)``:

.. math::

    v_h^* = \arg\min_{v_h}\ \tfrac12 (v - J v_h)^T W (v - J v_h)
    \quad\text{s.t. optional } A v_h = b,\ G v_h \le h,\ l_b \le v_h \le u_b,

    v_{rb} = J v_h^*, \qquad v_{nrb} = v - v_{rb},

a QP with ``P = JᵀWJ``, ``q = −JᵀWv``. Three ways to solve it are offered and agree:

- :func:`build_decomposition_qp` + :func:`solve_decomposition`: the QP, through any
  qpsolvers backend (OSQP by default); the only way that takes inequality constraints;
- :func:`project`: the closed form (weighted least squares, or its KKT system with equality
  constraints), robust to a rank-deficient ``J``;
- :func:`project_batch`: the closed form over a stack of instances at once (every step of a
  motion), vectorised; with box bounds on ``v_h`` it solves each instance's QP exactly by a
  batched primal-dual active-set method, checks the KKT conditions of every instance, and
  hands any instance that does not pass to :func:`solve_decomposition`.

Applied to slip twists instead of fingertip twists, the same projection is the thesis'
eq. 2.7 (see :func:`card_slip_decomposition`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import batch_kernel
from ._validation import finite_array, finite_scalar, positive_scalar
from .exceptions import InputError
from .qp import DEFAULT_QP_SOLVER, solve_qp_problem

if TYPE_CHECKING:
    import qpsolvers

__all__ = [
    "Decomposition",
    "build_decomposition_qp",
    "card_decomposition",
    "card_slip_decomposition",
    "pinned_point_constraint",
    "project",
    "project_batch",
    "solve_decomposition",
]


@dataclass(frozen=True)
class Decomposition:
    """Result of an RB/NRB split; checks itself.

    Arrays may carry leading batch axes (from :func:`project_batch`).

    Attributes:
        object_twist: ``v_h`` (``(..., k)``) [m/s, rad/s], the object twist whose contact
            twists are the RB part (not unique if ``J`` is rank-deficient; the RB part always
            is).
        contact_twists: The decomposed twists ``v = v_rb + v_nrb`` (``(..., 3n)``)
            [m/s, m/s, rad/s per contact], a copy of those given.
        jacobian: ``J`` (``(..., 3n, k)``), the array given (not copied: the RB/NRB parts,
            formed from it on first read, assume it is left unchanged until then).
        weights_given: ``W`` as the split used it: its diagonal (``(..., 3n)``, the usual
            case: :func:`project_batch` keeps it so that it builds no ``3n × 3n`` matrix per
            instance) or the matrix (``(..., 3n, 3n)``). :attr:`weights` is always the matrix.
        method: How it was computed: ``"closed-form"``, ``"batch"`` or ``"qp:<solver>"``.
    """

    object_twist: NDArray[np.float64]
    contact_twists: NDArray[np.float64]
    jacobian: NDArray[np.float64]
    weights_given: NDArray[np.float64]
    method: str

    # The two parts are built on first use: a caller that needs only v_h (a simulator step,
    # a planner's guess) does not pay for a batched J v_h.
    @cached_property
    def rigid(self) -> NDArray[np.float64]:
        """The RB part ``v_rb = J v_h`` (``(..., 3n)``)."""
        return (self.jacobian @ self.object_twist[..., None])[..., 0]

    @cached_property
    def nonrigid(self) -> NDArray[np.float64]:
        """The NRB part ``v_nrb = v − v_rb`` (``(..., 3n)``)."""
        return self.contact_twists - self.rigid

    @cached_property
    def weights(self) -> NDArray[np.float64]:
        """``W`` as a matrix (``(..., 3n, 3n)``), built from a stored diagonal on first use."""
        w = self.weights_given
        if not self._diagonal:
            return w
        return _diagonal_matrix(w)

    @property
    def _diagonal(self) -> bool:
        """Whether :attr:`weights_given` is a diagonal (one axis fewer than a matrix)."""
        return self.weights_given.ndim == self.contact_twists.ndim

    def _wdot(self, x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        """``xᵀ W y`` per instance."""
        if self._diagonal:
            return np.asarray(np.sum(self.weights_given * x * y, axis=-1))
        return _wdot(self.weights_given, x, y)

    def nrb_cost(self) -> NDArray[np.float64]:
        """The thesis' objective ``g = ½ v_nrbᵀ W v_nrb`` (eq. 2.6) [m²/s²]."""
        return 0.5 * self._wdot(self.nonrigid, self.nonrigid)

    def rb_norm(self) -> NDArray[np.float64]:
        """Weighted norm ``√(v_rbᵀ W v_rb)`` [m/s]."""
        return np.sqrt(np.maximum(self._wdot(self.rigid, self.rigid), 0.0))

    def nrb_norm(self) -> NDArray[np.float64]:
        """Weighted norm ``√(v_nrbᵀ W v_nrb)`` [m/s]."""
        return np.sqrt(np.maximum(self._wdot(self.nonrigid, self.nonrigid), 0.0))

    def rb_fraction(self) -> NDArray[np.float64]:
        """Share of the motion that moves the object, ``|v_rb|²_W / |v|²_W`` in [0, 1].

        The thesis' RB/NRB index (§4.2): 1 for fingertips that move rigidly with the object,
        0 when they only slide. For an unconstrained split the two parts are ``W``-orthogonal,
        so the squares add up to ``|v|²_W``. Zero motion gives 0.
        """
        rb = self._wdot(self.rigid, self.rigid)
        total = self._wdot(self.contact_twists, self.contact_twists)
        return np.divide(rb, total, out=np.zeros_like(rb), where=total > 0.0)

    def orthogonality_residual(self) -> NDArray[np.float64]:
        """``max |Jᵀ W v_nrb|``: zero (to rounding) for an unconstrained projection."""
        if self._diagonal:
            g = np.einsum("...ji,...j->...i", self.jacobian, self.weights_given * self.nonrigid)
        else:
            g = np.einsum(
                "...ji,...jk,...k->...i", self.jacobian, self.weights_given, self.nonrigid
            )
        return np.asarray(np.max(np.abs(g), axis=-1))

    def range_residual(self) -> NDArray[np.float64]:
        """``max |v_rb − J v_h|``: zero when ``v_rb`` lies in ``range(J)`` (to rounding, by
        construction, since :attr:`rigid` is formed as ``J v_h``; kept for callers that check
        a decomposition built elsewhere)."""
        return np.asarray(
            np.max(
                np.abs(
                    self.rigid - np.einsum("...ij,...j->...i", self.jacobian, self.object_twist)
                ),
                axis=-1,
            )
        )


def build_decomposition_qp(
    jacobian: ArrayLike,
    contact_twists: ArrayLike,
    weights: ArrayLike,
    *,
    A: ArrayLike | None = None,
    b: ArrayLike | None = None,
    G: ArrayLike | None = None,
    h: ArrayLike | None = None,
    lb: ArrayLike | None = None,
    ub: ArrayLike | None = None,
) -> qpsolvers.Problem:
    """Build the RB/NRB QP for one instance (pure: nothing is solved).

    Args:
        jacobian: ``(3n, k)`` grasp Jacobian (see :mod:`planner.kinematics`).
        contact_twists: ``(3n,)`` stacked fingertip (or slip) twists in the contact frames
            [m/s, m/s, rad/s per contact].
        weights: ``(3n,)`` diagonal or ``(3n, 3n)`` symmetric positive-definite ``W``
            (see :func:`planner.kinematics.contact_weights`).
        A, b: Optional equalities ``A v_h = b`` (e.g. :func:`pinned_point_constraint`).
        G, h: Optional inequalities ``G v_h <= h``.
        lb, ub: Optional bounds on the object twist ``v_h``.

    Returns:
        A checked :class:`qpsolvers.Problem` over ``v_h``; its constant term ``½vᵀWv`` is
        dropped.
    """
    J, v, W = _checked(jacobian, contact_twists, weights)
    k = J.shape[1]
    P = J.T @ W @ J
    P = 0.5 * (P + P.T)
    q = -J.T @ W @ v
    Am, bv = _pair("A", A, "b", b, k)
    Gm, hv = _pair("G", G, "h", h, k)
    lbv = None if lb is None else _bound("lb", lb, k)
    ubv = None if ub is None else _bound("ub", ub, k)
    if lbv is not None and ubv is not None and np.any(lbv > ubv):
        raise InputError("lb", lbv.tolist(), f"lb <= ub (ub={ubv.tolist()})")
    null = _null_space(J, W)
    if null.shape[1]:
        constrained = any(x is not None for x in (Am, Gm, lbv, ubv))
        if constrained:
            raise InputError(
                "jacobian",
                f"rank {k - null.shape[1]} < {k} columns",
                "full column rank when constraints are given (the contacts leave part of the "
                "object twist undetermined: fix it with equalities in project(), or drop it)",
            )
        # The objective is flat along null(J); a proximal term there makes P positive definite
        # and picks the minimum-norm v_h without changing the RB part J v_h.
        P = P + float(np.max(np.abs(np.diag(P)), initial=1.0)) * (null @ null.T)
    import qpsolvers  # on first use: it loads slowly

    return qpsolvers.Problem(P, q, Gm, hv, Am, bv, lbv, ubv)


def solve_decomposition(
    jacobian: ArrayLike,
    contact_twists: ArrayLike,
    weights: ArrayLike,
    *,
    solver: str = DEFAULT_QP_SOLVER,
    settings: dict[str, Any] | None = None,
    **constraints: ArrayLike | None,
) -> Decomposition:
    """Solve the RB/NRB QP with a qpsolvers backend.

    Args:
        jacobian, contact_twists, weights: As in :func:`build_decomposition_qp`.
        solver: Backend name (:func:`planner.qp.available_qp_solvers`); OSQP by default, run
            with tolerances tight enough to match the closed form to 1e-8.
        settings: Backend options overriding :data:`planner.qp.TIGHT_QP_SETTINGS`.
        **constraints: ``A, b, G, h, lb, ub`` as in :func:`build_decomposition_qp`.

    Raises:
        UnknownNameError: Unknown backend (the message lists the installed ones).
        SolverError: The backend failed (infeasible constraints, iteration limit, ...).
    """
    unknown = set(constraints) - {"A", "b", "G", "h", "lb", "ub"}
    if unknown:
        raise InputError("constraints", sorted(unknown), "keywords among A, b, G, h, lb, ub")
    problem = build_decomposition_qp(jacobian, contact_twists, weights, **constraints)
    x = solve_qp_problem(problem, solver=solver, settings=settings)
    J, v, W = _checked(jacobian, contact_twists, weights)
    return Decomposition(x, v.copy(), J, W, f"qp:{solver}")


def project(
    jacobian: ArrayLike,
    contact_twists: ArrayLike,
    weights: ArrayLike,
    *,
    A: ArrayLike | None = None,
    b: ArrayLike | None = None,
) -> Decomposition:
    """Closed-form RB/NRB split of one instance (no inequality constraints).

    Without equalities it is weighted least squares, solved through the Cholesky factor of
    ``W`` (rank-deficient ``J`` gives the minimum-norm ``v_h`` and the unique RB part). With
    ``A v_h = b`` it solves the KKT system.

    Args:
        jacobian, contact_twists, weights, A, b: As in :func:`build_decomposition_qp`.

    The RB part is unique even where ``v_h`` is not (rank-deficient ``J``); ``v_h`` is then
    the minimum-norm one.

    Raises:
        InputError: On bad shapes, or inconsistent equalities.
    """
    J, v, W = _checked(jacobian, contact_twists, weights)
    k = J.shape[1]
    Am, bv = _pair("A", A, "b", b, k)
    if Am is None or bv is None:
        L = np.linalg.cholesky(W)  # W = L Lᵀ, so |v − J v_h|_W = |Lᵀ(v − J v_h)|
        x = np.linalg.lstsq(L.T @ J, L.T @ v, rcond=None)[0]
    else:
        P = J.T @ W @ J
        kkt = np.block([[P, Am.T], [Am, np.zeros((Am.shape[0], Am.shape[0]))]])
        rhs = np.concatenate([J.T @ W @ v, bv])
        sol, *_ = np.linalg.lstsq(kkt, rhs, rcond=None)
        x = sol[:k]
        if np.max(np.abs(Am @ x - bv), initial=0.0) > 1e-9 * (
            1.0 + np.max(np.abs(bv), initial=0.0)
        ):
            raise InputError(
                "A, b", f"shapes {Am.shape}, {bv.shape}", "consistent equality constraints"
            )
    twist: NDArray[np.float64] = np.asarray(x, dtype=np.float64)
    return Decomposition(twist, v.copy(), J, W, "closed-form")


def project_batch(
    jacobian: ArrayLike,
    contact_twists: ArrayLike,
    weights: ArrayLike,
    *,
    lb: ArrayLike | None = None,
    ub: ArrayLike | None = None,
) -> Decomposition:
    """RB/NRB split of a stack of instances at once, optionally with bounds on ``v_h``.

    Without bounds it solves the normal equations ``JᵀWJ v_h = JᵀWv`` for every instance in
    one call: the per-step cost of a whole motion's decompositions (with a diagonal ``W``
    and up to 6 object-twist components a compiled C loop, :mod:`planner.batch_kernel`,
    where a C compiler is found; else vectorised numpy, the same values to rounding). With bounds
    ``lb <= v_h <= ub`` each instance is the QP of :func:`build_decomposition_qp`, solved
    exactly by a primal-dual active-set iteration run on the whole stack (each iteration one
    batched solve with the active components fixed at their bounds). Every instance's answer
    is then checked against its KKT conditions (bounds, stationarity, multiplier signs, to
    1e-9 relative); one that fails, or whose active set has not settled, is solved by
    :func:`solve_decomposition` (OSQP, tight, itself checked). ``method`` says which ran:
    ``"batch"``, or ``"batch+qp:osqp"`` when some instances needed the QP.

    Args:
        jacobian: ``(B, 3n, k)`` Jacobians (or ``(3n, k)``, shared by all instances).
        contact_twists: ``(B, 3n)`` twists [m/s, m/s, rad/s per contact].
        weights: ``(3n,)`` diagonal, ``(3n, 3n)`` matrix, or ``(B, 3n)`` / ``(B, 3n, 3n)``.
        lb, ub: Bounds on the object twist: ``(k,)`` shared or ``(B, k)``; ±inf allowed.
            With bounds every ``J`` must have full column rank.

    Raises:
        InputError: On bad shapes, NaN bounds, ``lb > ub``, or a rank-deficient ``J`` with
            bounds.
        SolverError: An instance the active-set iteration left to the QP, and the QP failed.
    """
    # An LDLᵀ factorisation solves the normal equations of well-posed instances fast, and its
    # pivots judge the conditioning; if any instance is (nearly) rank-deficient, the whole
    # batch goes through the SVD-based pseudo-inverse of W^½ J, which gives the unique RB part
    # and the minimum-norm v_h. Unbounded, the usual call is solved by native code where it
    # is compiled (planner.batch_kernel), else by numpy.
    unbounded = lb is None and ub is None
    native = _native_solve(jacobian, contact_twists, weights) if unbounded else None
    if native is not None:
        J, v, weights_given, x, well_posed = native
    else:
        J, v, weights_given, P, rhs = _batch_normal_equations(jacobian, contact_twists, weights)
        x, pivots = _spd_solve(P, rhs)
        well_posed = _well_posed(x, pivots)
    batch, _, k = J.shape
    if not well_posed:
        W = _batch_weight_matrix(weights_given)
        root = np.linalg.cholesky(W)  # W = L Lᵀ per instance
        A = np.swapaxes(root, 1, 2) @ J
        x = np.einsum(
            "bij,bj->bi", np.linalg.pinv(A, rcond=1e-12), np.einsum("bji,bj->bi", root, v)
        )
    method = "batch"
    if lb is not None or ub is not None:
        if not well_posed:
            raise InputError(
                "jacobian",
                "a stack with a (nearly) rank-deficient instance",
                "full column rank in every instance when bounds are given",
            )
        lo, hi = _batch_bounds("lb", lb, batch, k), _batch_bounds("ub", ub, batch, k)
        if lo is None:
            lo = np.full_like(x, -np.inf)
        if hi is None:
            hi = np.full_like(x, np.inf)
        if np.any(lo > hi):
            bad = int(np.argwhere(np.any(lo > hi, axis=-1))[0, 0])
            raise InputError("lb", lo[bad].tolist(), f"lb <= ub (ub={hi[bad].tolist()})")
        x, settled = _box_active_set(P, rhs, x, lo, hi)
        if not np.all(settled):
            method = f"batch+qp:{DEFAULT_QP_SOLVER}"
            for i in np.flatnonzero(~settled):
                x[i] = solve_decomposition(
                    J[i], v[i], weights_given[i], lb=lo[i], ub=hi[i]
                ).object_twist
    return Decomposition(x, v.copy(), J, weights_given, method)


# The Cholesky pivots L_jj of a well-posed instance lie within this ratio of each other; a
# smaller ratio marks a (nearly) rank-deficient instance, and the stack takes the pinv path.
_PIVOT_RATIO = 1e-7


def _batch_normal_equations(
    jacobian: ArrayLike, contact_twists: ArrayLike, weights: ArrayLike
) -> tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
]:
    """Checked inputs of :func:`project_batch` and the normal equations of every instance.

    Returns ``J`` (``(B, 3n, k)``), ``v`` (``(B, 3n)``), ``W`` as given (its diagonals
    ``(B, 3n)`` or the matrices ``(B, 3n, 3n)``, shared ones broadcast), ``P = JᵀWJ``
    (``(B, k, k)``) and ``JᵀWv`` (``(B, k)``).

    The usual call (a ``(B, 3n, k)`` stack, twists ``(B, 3n)``, a positive diagonal ``W``)
    takes a fast path whose checks cost three reductions; anything else, and any input that
    fails them, goes through :func:`_batch_inputs`, which raises the :class:`InputError` of
    the first bad argument (in argument order: twists, Jacobian, weights).
    """
    scaled = None
    usual = _usual_arrays(jacobian, contact_twists, weights)
    # A positive finite diagonal (False for NaN too): the fast path's checks.
    if usual is not None and usual[2].min() > 0.0 and usual[2].max() < math.inf:
        J, v, w = usual
        scaled = _scaled_rows(J, v, w)
        # With w finite and > 0, a NaN or ±inf in J or v reaches the scaled rows, and
        # makes their sum NaN or ±inf: one reduction checks both (a sum that overflows
        # on finite entries only sends them to the full checks, which pass them).
        if not math.isfinite(float(scaled.sum())):
            scaled = None
    if scaled is None:
        J, v, w = _batch_inputs(jacobian, contact_twists, weights)
        if w.ndim == 3:
            JtW = np.swapaxes(J, 1, 2) @ w
            return J, v, w, JtW @ J, (JtW @ v[:, :, None])[:, :, 0]
        scaled = _scaled_rows(J, v, w)
    # The per-instance (k + 1, 3n) blocks of the scaled rows are strided views that BLAS
    # takes as they are: G = [JᵀW; vᵀW] J is P = JᵀWJ over (JᵀWv)ᵀ, in one product.
    G = scaled.transpose(1, 0, 2) @ J
    k = J.shape[2]
    # A shared diagonal is kept as one per instance (a view), as Decomposition expects.
    given = w if w.ndim == 2 else np.broadcast_to(w, v.shape)
    return J, v, given, G[:, :k], G[:, k]


def _usual_arrays(
    jacobian: ArrayLike, contact_twists: ArrayLike, weights: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None:
    """``(J, v, w)`` as float arrays if the call has the usual shapes (a ``(B, 3n, k)``
    stack or a shared ``(3n, k)`` Jacobian, broadcast; twists ``(B, 3n)``; a diagonal ``w``,
    ``(B, 3n)`` or ``(3n,)``), else ``None`` (the full checks then run). The values are not
    checked here."""
    try:
        v = np.asarray(contact_twists, dtype=float)
        J = np.asarray(jacobian, dtype=float)
        w = np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        return None
    if J.ndim == 2 and v.ndim == 2 and J.shape[0] == v.shape[1]:
        J = np.broadcast_to(J, (v.shape[0], *J.shape))
    if (
        v.ndim == 2
        and v.size > 0
        and J.ndim == 3
        and J.shape[:2] == v.shape
        and J.shape[2] > 0
        and w.shape in (v.shape, v.shape[1:])
    ):
        return J, v, w
    return None


def _native_solve(
    jacobian: ArrayLike, contact_twists: ArrayLike, weights: ArrayLike
) -> (
    tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], bool]
    | None
):
    """``(J, v, W as given, x, well posed)`` of the usual unbounded call (``(B, 3n, k)``,
    ``(B, 3n)``, a diagonal ``W``) solved by :mod:`planner.batch_kernel`, with the checks of
    numpy's fast path and :func:`_well_posed`'s test; ``None`` where the call is not the
    usual one, an input fails the checks (the full checks then name it), or the kernel is
    not available."""
    if batch_kernel.available() is None:
        return None
    usual = _usual_arrays(jacobian, contact_twists, weights)
    if usual is None:
        return None
    J, v, w = usual
    solved = batch_kernel.solve_normal_equations(J, v, w, _PIVOT_RATIO)
    if solved is None or solved.bad_weights or solved.not_finite:
        return None
    given = w if w.ndim == 2 else np.broadcast_to(w, v.shape)
    return J, v, given, solved.x, solved.ill_posed == 0


def _scaled_rows(
    J: NDArray[np.float64], v: NDArray[np.float64], w: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``[JᵀW; vᵀW]`` for a diagonal ``W`` (``w``: ``(B, 3n)``, or ``(3n,)`` shared), as
    ``(k + 1, B, 3n)``.

    The weights scale J's rows. Written as ``J * w[..., None]`` numpy would run its inner
    loop over the k (3 or 6) numbers of a row, B·3n times; writing ``Jᵀ`` as ``(k, B, 3n)``
    into a C-ordered array runs it over the 3n numbers of a column instead, several times
    faster for these shapes.
    """
    batch, m, k = J.shape
    scaled = np.empty((k + 1, batch, m))
    np.multiply(J.transpose(2, 0, 1), w, out=scaled[:k])
    np.multiply(v, w, out=scaled[k])
    return scaled


def _batch_inputs(
    jacobian: ArrayLike, contact_twists: ArrayLike, weights: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Full checks of :func:`project_batch`'s arguments, in order; ``J`` (``(B, 3n, k)``),
    ``v`` and ``W``: a positive diagonal (``(3n,)`` or ``(B, 3n)``) or SPD matrices
    (``(B, 3n, 3n)``)."""
    v = finite_array("contact_twists", contact_twists)
    if v.ndim != 2:
        raise InputError("contact_twists", f"array of shape {v.shape}", "shape (B, 3n)")
    batch, m = v.shape
    J = finite_array("jacobian", jacobian)
    if J.ndim == 2:
        J = np.broadcast_to(J, (batch, *J.shape))
    if J.ndim != 3 or J.shape[:2] != (batch, m):
        raise InputError(
            "jacobian", f"array of shape {J.shape}", f"shape ({batch}, {m}, k) or ({m}, k)"
        )
    if J.shape[2] == 0:
        raise InputError("jacobian", f"array of shape {J.shape}", "at least one column")
    W = finite_array("weights", weights)
    if W.shape in ((m,), (batch, m)) and np.all(W > 0.0):
        # A diagonal W (the usual case) scales J's rows: no m × m products per instance.
        # ((B, m) is read as B diagonals even when B = m.)
        return J, v, W
    W = _weights_matrix(W, m, batched=True)
    if W.ndim == 2:
        W = np.broadcast_to(W, (batch, m, m))
    if W.shape != (batch, m, m):
        raise InputError(
            "weights", f"array of shape {W.shape}", f"shape ({m},), ({m}, {m}) or batched"
        )
    return J, v, W


def _batch_weight_matrix(weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """``W`` as matrices ``(B, 3n, 3n)`` from the diagonals ``(B, 3n)`` or the matrices."""
    if weights.ndim == 2:
        return _diagonal_matrix(weights)
    return weights


def _batch_bounds(
    name: str, value: ArrayLike | None, batch: int, k: int
) -> NDArray[np.float64] | None:
    """A bound for every instance, ``(B, k)``: numbers or ±inf."""
    if value is None:
        return None
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, value, f"({k},) or ({batch}, {k}) numbers (±inf allowed)") from None
    if arr.shape == (k,):
        arr = np.broadcast_to(arr, (batch, k))
    if arr.shape != (batch, k):
        raise InputError(name, f"array of shape {arr.shape}", f"shape ({k},) or ({batch}, {k})")
    if np.any(np.isnan(arr)):
        raise InputError(name, "array with NaN entries", "numbers or ±inf")
    return np.array(arr)


def _box_active_set(
    P: NDArray[np.float64],
    g: NDArray[np.float64],
    x: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    max_iter: int | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """``min ½xᵀPx − gᵀx`` s.t. ``lo <= x <= hi`` for a stack, from the unconstrained ``x``.

    Primal-dual active set (Hintermüller, Ito & Kunisch 2002), batched: with the multiplier
    ``μ = g − Px`` (μ > 0 pushes up against ``hi``, μ < 0 down against ``lo``), a component
    is active at ``hi`` where ``x + cμ > hi``, at ``lo`` where ``x + cμ < lo`` (``c = 1/P_ii``
    makes both terms the same unit), and the free components solve their rows of
    ``Px = g`` with the active ones fixed. The iteration stops when no active set changes;
    it is a semismooth Newton method, which converges in a few steps here. Returns ``x`` and,
    per instance, whether it passed its KKT check.
    """
    k = x.shape[-1]
    c = 1.0 / np.maximum(np.diagonal(P, axis1=1, axis2=2), 1e-300)
    up = x > hi
    down = x < lo
    steps = 4 * k + 10 if max_iter is None else max_iter
    for _ in range(steps if np.any(up) or np.any(down) else 0):
        free = ~(up | down)
        fixed = np.where(up, hi, np.where(down, lo, 0.0))
        m = free.astype(float)
        # Free rows of P x = g with the fixed components moved to the right; the fixed rows
        # become x_i = bound (a 1 on the diagonal), so the matrix stays symmetric positive
        # definite.
        Pt = P * (m[:, :, None] * m[:, None, :])
        Pt.reshape(-1, k * k)[:, :: k + 1] += 1.0 - m
        rt = np.where(free, g - _matvec(P, fixed), fixed)
        x, _ = _spd_solve(Pt, rt)
        mu = np.where(free, 0.0, g - _matvec(P, x))
        trial = x + c * mu
        new_up, new_down = trial > hi, trial < lo
        if np.array_equal(new_up, up) and np.array_equal(new_down, down):
            break
        up, down = new_up, new_down
    return x, _box_kkt(P, g, x, lo, hi)


def _box_kkt(
    P: NDArray[np.float64],
    g: NDArray[np.float64],
    x: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    rtol: float = 1e-9,
) -> NDArray[np.bool_]:
    """Per instance: ``x`` feasible, and ``μ = g − Px`` zero off the bounds, ≥ 0 at ``hi``,
    ≤ 0 at ``lo`` (all to ``rtol`` relative to the data's scale)."""
    mu = g - _matvec(P, x)
    scale_x = 1.0 + np.abs(x)
    scale_mu = np.abs(g) + _matvec(np.abs(P), np.abs(x)) + 1e-300
    at_hi = np.abs(x - hi) <= rtol * scale_x
    at_lo = np.abs(x - lo) <= rtol * scale_x
    with np.errstate(invalid="ignore"):
        feasible = (x >= lo - rtol * scale_x) & (x <= hi + rtol * scale_x)
        tol = rtol * scale_mu
        stationary = np.where(
            at_hi & at_lo,
            True,
            np.where(at_hi, mu >= -tol, np.where(at_lo, mu <= tol, np.abs(mu) <= tol)),
        )
    return np.asarray(np.all(np.isfinite(x) & feasible & stationary, axis=-1))


def pinned_point_constraint(
    point: ArrayLike, reference_point: ArrayLike = (0.0, 0.0)
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Equality ``A v_h = b`` that pins a point of a planar object (its velocity is zero).

    With it the RB part is a pure rotation about ``point``, the centre of rotation.

    Args:
        point: ``(2,)`` the pinned point in the world frame [m].
        reference_point: ``(2,)`` the reference point of the object twist [m].

    Returns:
        ``A`` of shape ``(2, 3)`` and ``b = 0`` of shape ``(2,)``.
    """
    c = finite_array("point", point, last_dim=2, ndim=1)
    p = finite_array("reference_point", reference_point, last_dim=2, ndim=1)
    r = c - p
    return np.array([[1.0, 0.0, -r[1]], [0.0, 1.0, r[0]]]), np.zeros(2)


def card_decomposition(
    v: float, beta: float, r: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """RB and NRB parts of finger 1's twist on the thesis' card (eq. A.4–A.5), any ``q``.

    Finger 1 sits at distance ``r`` from the card's centre along the card's local ``y`` axis,
    moving at speed ``v`` along the angle ``beta`` from the local ``x`` axis (finger 2 mirrors
    it through the centre); both fingertips do not spin.

    Args:
        v: Fingertip speed [m/s].
        beta: Angle of the fingertip velocity from the local ``x`` axis [rad].
        r: Distance of the contact from the centre, also the weights' characteristic length [m].

    Returns:
        ``(v_rb, v_nrb)`` of finger 1 in its contact frame: ``(½v cosβ, 0, −v cosβ/(2r))`` and
        ``(½v cosβ, v sinβ, v cosβ/(2r))``.
    """
    speed = finite_scalar("v", v)
    b = finite_scalar("beta", beta)
    rr = positive_scalar("r", r)
    a = speed * np.cos(b)
    return np.array([0.5 * a, 0.0, -a / (2 * rr)]), np.array(
        [0.5 * a, speed * np.sin(b), a / (2 * rr)]
    )


def card_slip_decomposition(
    v: float, beta: float, r: float, omega: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    r"""RB and NRB parts of finger 1's slip on the card: thesis A.6–A.7, re-derived.

    The slip here is the finger's twist relative to the object, ``s = v − J V`` (the thesis'
    eq. 2.5 writes the opposite sign, ``v_slip = J v_b − v``; negate both parts to compare).
    ``J V`` lies in ``range(J)``, so projecting the slip (eq. 2.7) gives

    .. math::

        s_{nrb} = v_{nrb}, \qquad s_{rb} = v_{rb} - J V = J (v_h - V),

    for finger 1 with the card spinning at ``ω`` about its centre:
    ``s_rb = (½v cosβ + ω r, 0, −v cosβ/(2r) − ω)`` and
    ``s_nrb = (½v cosβ, v sinβ, v cosβ/(2r))``. Every component is dimensionally
    consistent, unlike the printed A.6 (which also divides by ``sin q``).

    Args:
        v, beta, r: As in :func:`card_decomposition`.
        omega: The card's angular velocity, counter-clockwise positive [rad/s].

    Returns:
        ``(s_rb, s_nrb)`` in finger 1's contact frame [m/s, m/s, rad/s].
    """
    w = finite_scalar("omega", omega)
    v_rb, v_nrb = card_decomposition(v, beta, r)
    return v_rb - np.array([-w * r, 0.0, w]), v_nrb


# --- helpers ---------------------------------------------------------------------------------


def _checked(
    jacobian: ArrayLike, contact_twists: ArrayLike, weights: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    J = finite_array("jacobian", jacobian, ndim=2)
    v = finite_array("contact_twists", contact_twists, ndim=1)
    if J.shape[0] != v.shape[0]:
        raise InputError(
            "contact_twists",
            f"array of shape {v.shape}",
            f"shape ({J.shape[0]},) to match jacobian",
        )
    if J.shape[1] == 0:
        raise InputError("jacobian", f"array of shape {J.shape}", "at least one column")
    return J, v, _weights_matrix(weights, J.shape[0], batched=False)


def _diagonal_matrix(diagonal: NDArray[np.float64]) -> NDArray[np.float64]:
    """Diagonal matrices ``(..., m, m)`` from their diagonals ``(..., m)``."""
    return np.asarray(diagonal[..., :, None] * np.eye(diagonal.shape[-1]))


def _weights_matrix(weights: ArrayLike, m: int, *, batched: bool) -> NDArray[np.float64]:
    W = finite_array("weights", weights)
    if (
        W.ndim >= 1
        and W.shape[-1] == m
        and (W.ndim == 1 or (batched and W.ndim == 2 and W.shape[0] != m))
    ):
        if np.any(W <= 0.0):
            raise InputError(
                "weights", f"diagonal with minimum {W.min():g}", "positive diagonal entries"
            )
        return _diagonal_matrix(W)
    if W.ndim < 2 or W.shape[-2:] != (m, m):
        raise InputError(
            "weights", f"array of shape {W.shape}", f"a ({m},) diagonal or a ({m}, {m}) matrix"
        )
    if not np.allclose(W, np.swapaxes(W, -1, -2), rtol=1e-12, atol=0.0):
        raise InputError(
            "weights", "a non-symmetric matrix", "a symmetric positive-definite matrix"
        )
    try:
        np.linalg.cholesky(W)
    except np.linalg.LinAlgError:
        raise InputError(
            "weights",
            "a matrix that is not positive definite",
            "a symmetric positive-definite matrix",
        ) from None
    return W


def _pair(
    na: str, a: ArrayLike | None, nb: str, b: ArrayLike | None, k: int
) -> tuple[NDArray[np.float64] | None, NDArray[np.float64] | None]:
    if a is None and b is None:
        return None, None
    if a is None or b is None:
        raise InputError(
            na if a is None else nb, None, f"given together with {nb if a is None else na}"
        )
    M = finite_array(na, a)
    if M.ndim == 1:
        M = M[None, :]
    vec = finite_array(nb, b)
    vec = np.atleast_1d(vec)
    if M.ndim != 2 or M.shape[1] != k:
        raise InputError(na, f"array of shape {M.shape}", f"shape (rows, {k})")
    if vec.shape != (M.shape[0],):
        raise InputError(nb, f"array of shape {vec.shape}", f"shape ({M.shape[0]},)")
    return M, vec


def _bound(name: str, value: ArrayLike, k: int) -> NDArray[np.float64]:
    """A bound vector: numbers or ±inf, shape ``(k,)``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(name, value, f"{k} numbers (±inf allowed)") from None
    if arr.shape != (k,):
        raise InputError(name, f"array of shape {arr.shape}", f"shape ({k},)")
    if np.any(np.isnan(arr)):
        raise InputError(name, "array with NaN entries", "numbers or ±inf")
    return arr


def _null_space(J: NDArray[np.float64], W: NDArray[np.float64]) -> NDArray[np.float64]:
    """Orthonormal basis of ``null(W^½ J) = null(J)``, by SVD with a relative threshold."""
    _, sv, vt = np.linalg.svd(np.linalg.cholesky(W).T @ J)
    rank = int(np.sum(sv > 1e-10 * max(float(sv[0]) if sv.size else 0.0, 1e-300)))
    return np.asarray(vt[rank:].T)


def _spd_solve(
    P: NDArray[np.float64], rhs: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Solve ``P x = rhs`` for a batch of small SPD matrices ``(B, k, k)`` by ``LDLᵀ``.

    For a batch of tiny matrices numpy's per-matrix LAPACK calls, reductions over axes of
    length k, and any operation that broadcasts, cost more than the arithmetic; the solves
    therefore work on the ``(B,)`` vectors of single entries, or on whole rows of entries.
    No pivoting: ``P`` is symmetric positive definite when the instance is well posed, and
    one that is not shows in the pivots.

    Returns ``x`` (``(B, k)``) and the pivots ``D`` (``(k, B)``; ``D_j = L_jj²`` of the
    Cholesky factor ``L``, ``<= 0`` or NaN where ``P`` is not positive definite), which judge
    the conditioning (:func:`_well_posed`).
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if P.shape[-1] == 3:
            return _ldl_solve_3(P, rhs)
        return _ldl_solve(P, rhs)


def _ldl_solve_3(
    P: NDArray[np.float64], rhs: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_spd_solve` for k = 3, written out on the ``(B,)`` vectors of the entries:
    26 vector operations, fewer than the cofactor (Cramer) solution's ~40."""
    x = np.empty(rhs.shape)
    d = np.empty((3, rhs.shape[0]))
    p00, p10, p20 = P[:, 0, 0], P[:, 1, 0], P[:, 2, 0]
    p11, p21, p22 = P[:, 1, 1], P[:, 2, 1], P[:, 2, 2]
    r0, r1, r2 = rhs[:, 0], rhs[:, 1], rhs[:, 2]
    # P = L D Lᵀ with unit lower-triangular L; a21 = (L D)_21.
    d0 = d[0]
    d0[:] = p00
    l10 = p10 / d0
    l20 = p20 / d0
    d1 = np.subtract(p11, l10 * p10, out=d[1])
    a21 = p21 - l20 * p10
    l21 = a21 / d1
    d2 = np.subtract(p22, l20 * p20 + l21 * a21, out=d[2])
    # L z = rhs, then D Lᵀ x = z.
    z1 = r1 - l10 * r0
    z2 = r2 - l20 * r0 - l21 * z1
    x2 = np.divide(z2, d2, out=x[:, 2])
    x1 = np.subtract(z1 / d1, l21 * x2, out=x[:, 1])
    np.subtract(r0 / d0, l10 * x1 + l20 * x2, out=x[:, 0])
    return x, d


def _ldl_solve(
    P: NDArray[np.float64], rhs: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`_spd_solve` for any k: Gaussian elimination on ``[P | rhs]`` held as
    ``(k, k + 1, B)``, one row of entries per operation (for k = 6 about 30 operations, where
    entry by entry would take ~150)."""
    batch, k = rhs.shape
    M = np.empty((k, k + 1, batch))
    M[:, :k] = P.transpose(1, 2, 0)
    M[:, k] = rhs.T
    for j in range(k):
        row = M[j, j + 1 :]
        np.divide(row, M[j, j], out=row)  # row j of Lᵀ, and z_j / D_j
        if j + 1 < k:
            M[j + 1 :, j + 1 :] -= M[j + 1 :, j, None] * row
    x = M[:, k].copy()  # contiguous rows: the updates below run a little faster
    for j in range(k - 1, 0, -1):  # Lᵀ x = D⁻¹ z, column by column
        x[:j] -= M[:j, j] * x[j]
    return np.ascontiguousarray(x.T), np.diagonal(M, axis1=0, axis2=1).T


def _well_posed(x: NDArray[np.float64], pivots: NDArray[np.float64]) -> bool:
    """Whether every instance's Cholesky pivots lie within :data:`_PIVOT_RATIO` of each other
    (``min_j D_j > ratio² · max_j D_j``, false for NaN) and every ``x`` is finite."""
    bound = _PIVOT_RATIO**2
    # If the stack's smallest pivot passes against its largest, every instance passes: two
    # reductions instead of two per-instance ones along a short axis.
    if pivots.size and not float(pivots.min()) > bound * float(pivots.max()):
        with np.errstate(invalid="ignore"):
            if not np.all(pivots.min(axis=0) > bound * pivots.max(axis=0)):
                return False
    return math.isfinite(float(x.sum()))


def _matvec(A: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``A x`` per instance (``(B, r, c)`` by ``(B, c)``)."""
    return (A @ x[:, :, None])[:, :, 0]


def _wdot(
    W: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64]
) -> NDArray[np.float64]:
    return np.asarray(np.einsum("...i,...ij,...j->...", x, W, y))
