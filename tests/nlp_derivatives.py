"""The check that a plan NLP's assembled IPOPT derivatives equal CasADi's of the whole graph."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import casadi as ca
import numpy as np


def recording_nlpsol(monkeypatch: Any, module: Any) -> list[tuple[dict, dict]]:
    """Record every ``(nlp, options)`` that ``module`` hands ``casadi.nlpsol``."""
    captured: list[tuple[dict, dict]] = []
    original = ca.nlpsol

    def recording(name, solver, nlp, opts):
        captured.append((nlp, opts))
        return original(name, solver, nlp, opts)

    monkeypatch.setattr(module.ca, "nlpsol", recording)
    return captured


def assert_assembled_derivatives_match(
    nlp: dict, opts: dict, points: Iterable[tuple[Any, Any]], rng: np.random.Generator
) -> None:
    """At each ``(x, p)``: IPOPT's ``grad_f``, ``jac_g`` and ``hess_lag`` (upper triangle)
    against CasADi's automatic derivatives of the NLP's ``f`` and ``g``, to 1e-10 relative."""
    x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    sigma, lam = ca.MX.sym("sigma"), ca.MX.sym("lam", g.numel())
    reference = ca.Function(
        "ref",
        [x, p, sigma, lam],
        [
            f,
            ca.gradient(f, x),
            ca.jacobian(g, x),
            ca.triu(ca.hessian(sigma * f + ca.dot(lam, g), x)[0]),
        ],
    )
    for xv, pv in points:
        sv, lv = rng.uniform(0.5, 2.0), rng.normal(size=g.numel())
        f_ref, gf_ref, J_ref, H_ref = (
            np.asarray(ca.DM(a).full()) for a in reference(xv, pv, sv, lv)
        )
        assert np.all(np.isfinite(H_ref))  # a point inside every function's domain
        f_own, gf_own = (np.asarray(ca.DM(a).full()) for a in opts["grad_f"](xv, pv))
        _, J_own = (np.asarray(ca.DM(a).full()) for a in opts["jac_g"](xv, pv))
        H_own = np.asarray(ca.DM(opts["hess_lag"](xv, pv, sv, lv)).full())
        np.testing.assert_allclose(f_own, f_ref, rtol=1e-12, atol=1e-12)
        for own, ref in ((gf_own, gf_ref), (J_own, J_ref), (np.triu(H_own), np.triu(H_ref))):
            scale = max(1.0, float(np.max(np.abs(ref))))
            np.testing.assert_allclose(own, ref, rtol=0, atol=1e-10 * scale)
