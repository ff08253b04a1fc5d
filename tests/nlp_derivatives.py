"""The check that a plan NLP's assembled IPOPT derivatives equal CasADi's of the whole graph."""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

import casadi as ca
import numpy as np
import pytest

from planner.compiled import compiler


def recording_nlpsol(monkeypatch: Any, module: Any) -> list[tuple[dict, dict]]:
    """Record every ``(nlp, options)`` that ``module`` hands ``casadi.nlpsol``."""
    captured: list[tuple[dict, dict]] = []
    original = ca.nlpsol

    def recording(name, solver, nlp, opts):
        captured.append((nlp, opts))
        return original(name, solver, nlp, opts)

    monkeypatch.setattr(module.ca, "nlpsol", recording)
    return captured


def build_twice(monkeypatch: Any, module: Any, build: Any) -> tuple[dict, list[tuple[dict, dict]]]:
    """``build()`` with native code off, then on: the interpreted NLP (CasADi can
    differentiate its whole graph), and every ``(nlp, options)`` the default build hands
    ``casadi.nlpsol`` (its values and derivatives compiled where a C compiler is found)."""
    captured = recording_nlpsol(monkeypatch, module)
    given = os.environ.get("PLANNER_COMPILE")  # the run's own setting, for the default build
    monkeypatch.setenv("PLANNER_COMPILE", "0")
    build()
    reference = captured[0][0]
    if given is None:
        monkeypatch.delenv("PLANNER_COMPILE")
    else:
        monkeypatch.setenv("PLANNER_COMPILE", given)
    first = len(captured)
    build()
    defaults = captured[first:]
    if compiler() is not None and given != "0":
        # The default build's values call the compiled interval: CasADi cannot
        # differentiate them, and nlpsol is told not to try.
        nlp, opts = defaults[0]
        assert opts.get("no_nlp_grad") is True
        with pytest.raises(RuntimeError, match="Derivatives cannot be calculated"):
            ca.jacobian(nlp["g"], nlp["x"])
    return reference, defaults


def assert_assembled_derivatives_match(
    nlp: dict,
    opts: dict,
    points: Iterable[tuple[Any, Any]],
    rng: np.random.Generator,
    reference_nlp: dict | None = None,
) -> None:
    """At each ``(x, p)``: the NLP's ``f`` and ``g`` and IPOPT's ``grad_f``, ``jac_g`` and
    ``hess_lag`` (upper triangle) against the values and CasADi's automatic derivatives of
    ``reference_nlp``'s ``f`` and ``g`` (default: ``nlp``'s own), to 1e-10 relative."""
    ref_nlp = nlp if reference_nlp is None else reference_nlp
    x, p, f, g = ref_nlp["x"], ref_nlp["p"], ref_nlp["f"], ref_nlp["g"]
    sigma, lam = ca.MX.sym("sigma"), ca.MX.sym("lam", g.numel())
    reference = ca.Function(
        "ref",
        [x, p, sigma, lam],
        [
            f,
            g,
            ca.gradient(f, x),
            ca.jacobian(g, x),
            ca.triu(ca.hessian(sigma * f + ca.dot(lam, g), x)[0]),
        ],
    )
    values = ca.Function("values", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    for xv, pv in points:
        sv, lv = rng.uniform(0.5, 2.0), rng.normal(size=g.numel())
        f_ref, g_ref, gf_ref, J_ref, H_ref = (
            np.asarray(ca.DM(a).full()) for a in reference(xv, pv, sv, lv)
        )
        assert np.all(np.isfinite(H_ref))  # a point inside every function's domain
        f_own, gf_own = (np.asarray(ca.DM(a).full()) for a in opts["grad_f"](xv, pv))
        g_own, J_own = (np.asarray(ca.DM(a).full()) for a in opts["jac_g"](xv, pv))
        H_own = np.asarray(ca.DM(opts["hess_lag"](xv, pv, sv, lv)).full())
        f_nlp, g_nlp = (np.asarray(ca.DM(a).full()) for a in values(xv, pv))
        np.testing.assert_allclose(f_own, f_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f_nlp, f_ref, rtol=1e-12, atol=1e-12)
        for own in (g_own, g_nlp):
            scale = max(1.0, float(np.max(np.abs(g_ref))))
            np.testing.assert_allclose(own, g_ref, rtol=0, atol=1e-12 * scale)
        for own, ref in ((gf_own, gf_ref), (J_own, J_ref), (np.triu(H_own), np.triu(H_ref))):
            scale = max(1.0, float(np.max(np.abs(ref))))
            np.testing.assert_allclose(own, ref, rtol=0, atol=1e-10 * scale)
