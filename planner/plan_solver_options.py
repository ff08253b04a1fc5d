"""The plan NLPs' solver options (IPOPT and fatrop), by the kind of solve: loose homotopy
stages, warm starts next to a solution, cold starts, large problems, the last resort."""

from __future__ import annotations

from typing import Any

from .transcription import WARM_START_OPTIONS

__all__ = [
    "AMD_FROM_KNOTS",
    "FATROP_LOOSE_OPTIONS",
    "FATROP_WARM_OPTIONS",
    "IPOPT_CARD_OPTIONS",
    "IPOPT_COLD_OPTIONS",
    "IPOPT_LARGE_OPTIONS",
    "IPOPT_LOOSE_OPTIONS",
    "IPOPT_MONOTONE_OPTIONS",
    "IPOPT_WARM_OPTIONS",
]

#: IPOPT's options for a loose solve (``loose=True``: a homotopy stage that only guides the
#: next one, or a final one whose plan the caller verifies), over
#: :func:`~planner.transcription.nlp_solver_options`: feasibility held tight, optimality to
#: 1e-5, or accepted at 1e-2 once two iterates in a row are that close and feasible to 1e-7.
#: The smoothed stick/slip makes the optimum flat: at 1e-8 IPOPT creeps along it for hundreds
#: of iterations for changes in the fifth digit. At most 300 iterations: a stage that needs
#: more has started badly (the planner then tries another start).
IPOPT_LOOSE_OPTIONS: dict[str, Any] = {
    "ipopt.max_iter": 300,
    "ipopt.tol": 1e-5,
    "ipopt.acceptable_tol": 1e-2,
    "ipopt.acceptable_iter": 2,
    "ipopt.acceptable_constr_viol_tol": 1e-7,
}

#: IPOPT's options for every solve of the card NLP, over
#: :func:`~planner.transcription.nlp_solver_options`: a small regularisation of the
#: constraints' block in every KKT factorisation. Without it, on contact goals, IPOPT's
#: inertia correction shifts the Hessian hard and factorises several times per iteration:
#: slower, and stopping at worse points (CHANGELOG). Rotation goals are unchanged.
IPOPT_CARD_OPTIONS: dict[str, Any] = {"ipopt.perturb_always_cd": "yes"}

#: IPOPT's monotone (Fiacco-McCormick) barrier rule: the planners' last start, where every
#: start failed under the adaptive rule (:data:`planner.transcription` default). Which goals
#: fail that way turns on the machine's rounding; the monotone rule planned them (CHANGELOG).
IPOPT_MONOTONE_OPTIONS: dict[str, Any] = {"ipopt.mu_strategy": "monotone"}

#: IPOPT's options for the card NLP's cold solves from :data:`AMD_FROM_KNOTS` intervals on:
#: MUMPS orders the KKT matrix by approximate minimum degree rather than by its own choice:
#: quicker for large cold rotation goals, slower below (CHANGELOG). Not for warm starts: their
#: small barrier makes the KKT matrix nearly singular, and that order is then far slower.
IPOPT_LARGE_OPTIONS: dict[str, Any] = {"ipopt.mumps_pivot_order": 0}
AMD_FROM_KNOTS = 100

#: IPOPT's options for the card NLP's cold solves: its constraints' multipliers start at zero
#: rather than at their least-squares estimate: one factorisation of the KKT matrix fewer,
#: and the same optima.
IPOPT_COLD_OPTIONS: dict[str, Any] = {"ipopt.constr_mult_init_max": 0.0}

#: IPOPT's options for a solve started at (primal and dual) a solution nearby: its warm-start
#: options, and an early stop (60 iterations; the caller then starts again another way).
IPOPT_WARM_OPTIONS: dict[str, Any] = {**WARM_START_OPTIONS["ipopt"], "ipopt.max_iter": 60}


#: fatrop's options for a loose solve (see :data:`IPOPT_LOOSE_OPTIONS`). fatrop's own
#: acceptable stop (``tol_acceptable``) did not help the card: on contact goals it stopped at
#: tiny steps instead of its iteration limit, with no more plans found.
FATROP_LOOSE_OPTIONS: dict[str, Any] = {"fatrop.max_iter": 300, "fatrop.tol": 1e-5}

#: fatrop's options for a solve started at a solution nearby. fatrop takes no dual start (as
#: CasADi 3.8 drives it), so the start is only primal: a small barrier parameter and a small
#: push of the start into the bounds' interior: fewer iterations than fatrop's defaults (a
#: smaller barrier took slower ones).
FATROP_WARM_OPTIONS: dict[str, Any] = {
    "fatrop.mu_init": 1e-4,
    "fatrop.bound_push": 1e-6,
    "fatrop.bound_frac": 1e-6,
    "fatrop.max_iter": 60,
}
