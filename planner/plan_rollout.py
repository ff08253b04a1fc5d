"""The plan NLP's own forward simulation: controls in, a point that satisfies the NLP's
dynamics and equilibrium exactly out.

Each interval is the NLP's RK4 step; each stage's twist is the stationary point of the
stage's convex potential (the contacts' smoothed dissipation less the load's power,
:attr:`planner.nlp.PlanNLP.stage_physics`), found by Newton's method with a backtracking line
search, which converges on a strictly convex function from any start; a spatial grasp's
support force, where it is a stage unknown, by Newton's steps on vertical equilibrium
along those minima. A rollout is a guess
that is feasible but for the goal: its end is a goal the NLP meets at once, and a
continuation from there to the wanted goal keeps every solve next to a solution.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import SolverError

__all__ = ["rollout"]

#: Newton's stop: the potential's gradient (the equilibrium residual, scaled units: N and
#: N·mm) below this.
RESIDUAL_TOL = 1e-10
MAX_NEWTON = 60


def stage_twist(
    stage: Any, x: NDArray[np.float64], u: NDArray[np.float64], z: NDArray[np.float64], eps: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The stage's unknowns in equilibrium at state ``x`` under control ``u`` (scaled units),
    Newton from ``z``; returns ``(unknowns, state rate, ∂G/∂z there)``.

    The first three unknowns are the twist, the minimum of a convex potential; a fourth,
    where there is one (a support's normal force), is the root of the last row of ``G``
    along the potential's minima: Newton's steps on it by the total derivative.

    Raises:
        SolverError: The potential has no minimum (the contacts cannot hold the load), the
            support force has no root above zero, or Newton did not converge.
    """
    z = np.array(z, dtype=float)
    if z.size == 3:
        return _minimise(stage, x, u, z, eps)[:3]
    for _ in range(MAX_NEWTON):
        z, rate, dG, G = _minimise(stage, x, u, z, eps)
        r = float(G[3])
        if abs(r) < RESIDUAL_TOL:
            return z, rate, dG
        A, b = dG[:3, :3], dG[:3, 3]
        slope = float(dG[3, 3] - dG[3, :3] @ np.linalg.solve(A, b))
        new = z[3] - r / slope if slope != 0 else -1.0
        if not np.isfinite(new):
            break
        if new <= 0.0:  # the root lies below: halve towards it, or there is none
            if z[3] < 1e-12:
                raise SolverError("rollout", "no equilibrium", "the support would pull")
            new = 0.5 * z[3]
        z[3] = new
    raise SolverError("rollout", "no equilibrium", "the support force did not converge")


def _minimise(
    stage: Any, x: NDArray[np.float64], u: NDArray[np.float64], z: NDArray[np.float64], eps: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Newton with a backtracking line search on the stage's potential over the twist
    ``z[:3]`` (the rest of ``z`` held): ``(z, rate, ∂G/∂z, G)`` at its minimum."""
    z = np.array(z, dtype=float)
    rate, phi, grad, hess = (np.asarray(a, dtype=float) for a in stage(x, u, z, eps))
    phi_f = float(phi.item())
    for _ in range(MAX_NEWTON):
        G = grad.reshape(-1)
        g = G[:3]
        if np.max(np.abs(g)) < RESIDUAL_TOL:
            return z, rate.reshape(-1), hess, G
        H = hess[:3, :3] + 1e-12 * np.trace(hess[:3, :3]) * np.eye(3)
        try:
            step = -np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            step = -g
        slope = float(g @ step)
        t = 1.0
        while True:
            trial = z.copy()
            trial[:3] = z[:3] + t * step
            out = [np.asarray(a, dtype=float) for a in stage(x, u, trial, eps)]
            phi_t = float(out[1].item())
            # Armijo's decrease, or (where the decrease is below the potential's rounding) a
            # smaller residual.
            if phi_t <= phi_f + 1e-4 * t * slope or t < 1e-12:
                break
            flat = phi_t <= phi_f + 1e-13 * max(1.0, abs(phi_f))
            if flat and np.max(np.abs(out[2].reshape(-1)[:3])) < np.max(np.abs(g)):
                break
            t *= 0.5
        if t < 1e-12:
            break
        z, (rate, phi, grad, hess) = trial, out
        phi_f = float(phi.item())
        if not np.isfinite(phi_f):
            break
    raise SolverError("rollout", "no equilibrium", "the stage twist did not converge")


def rollout(
    nlp: Any,
    U: NDArray[np.float64],
    duration: float,
    smoothing: float,
    stage_twists: NDArray[np.float64] | None = None,
    control_derivative: NDArray[np.float64] | None = None,
) -> dict[str, NDArray[np.float64]]:
    """The NLP's variables (scaled, as :meth:`planner.nlp.PlanNLP.unpack`) of the motion
    under controls ``U`` ``(nu, N)`` (scaled) over ``duration`` [s] at ``smoothing`` [m/s],
    from the problem's start.

    Args:
        stage_twists: ``(nv, 4N)`` (scaled, as the NLP's ``V``): where each stage's Newton
            starts (default: the stage before's twist).
        control_derivative: ``(N, nu, nz)`` the derivative of each interval's controls with
            respect to ``nz`` parameters; then the result's ``"dX"`` ``(nx, nz)`` is the final
            state's (the stage twists differentiated through their equilibrium).

    Raises:
        SolverError: Some stage has no equilibrium (the grasp lets go of the object).
    """
    from .nlp import MM

    N = nlp.knots
    h = duration / N
    eps = smoothing * MM
    x = nlp.initial_state()
    X = np.empty((x.size, N + 1))
    V = np.empty((nlp.twist_size, 4 * N))
    X[:, 0] = x
    guess = None if stage_twists is None else np.asarray(stage_twists, dtype=float)
    dU = None if control_derivative is None else np.asarray(control_derivative, dtype=float)
    dx = None if dU is None else np.zeros((x.size, dU.shape[2]))
    v = nlp.twist_start()
    for k in range(N):
        u = U[:, k]
        twists: list[NDArray[np.float64]] = []
        rates: list[NDArray[np.float64]] = []
        dks: list[NDArray[np.float64]] = []
        dk = None
        for j, c in enumerate((0.0, 0.5, 0.5, 1.0)):
            state = x if j == 0 else x + c * h * rates[-1]
            start = (twists[-1] if j else v) if guess is None else guess[:, 4 * k + j]
            vj, kj, hess = stage_twist(nlp.stage_physics, state, u, start, eps)
            if dx is not None and dU is not None:
                ds = dx if dk is None else dx + c * h * dk
                gx, gu, rx, ru, rv = (
                    np.asarray(a, dtype=float) for a in nlp.stage_jacobians(state, u, vj, eps)
                )
                dv = -np.linalg.solve(hess, gx @ ds + gu @ dU[k])
                dk = rx @ ds + ru @ dU[k] + rv @ dv
                dks.append(dk)
            twists.append(vj)
            rates.append(kj)
        x = x + h / 6 * (rates[0] + 2 * rates[1] + 2 * rates[2] + rates[3])
        if dx is not None:
            dx = dx + h / 6 * (dks[0] + 2 * dks[1] + 2 * dks[2] + dks[3])
        X[:, k + 1] = x
        V[:, 4 * k : 4 * k + 4] = np.column_stack(twists)
        v = twists[-1]
    out = {
        "X": X,
        "U": np.array(U, dtype=float),
        "V": V,
        "H": nlp.helper_from_twists(V),
        "T": np.array([[duration if nlp.objective == "time" else 0.0]]),
    }
    if dx is not None:
        out["dX"] = dx
    return out
