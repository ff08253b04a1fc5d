"""What a planar plan is made for: the object, its fingers and support, and their limits (SI).

:class:`PlanarPlanProblem` is the input of :func:`planner.nlp.build_plan_nlp`. The card's
planner fills it from the card, :class:`planner.grasp_planner.Planner` from any
:class:`~planner.grasp.PlanarGrasp` (:meth:`PlanarPlanProblem.from_grasp`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import finite_array, finite_scalar, nonnegative_scalar, positive_scalar
from .exceptions import InputError
from .grasp import GRAVITY, PlanarGrasp, Support
from .shapes import PlanarShape, Rectangle

__all__ = ["PlanarPlanProblem"]


@dataclass(frozen=True)
class PlanarPlanProblem:
    """A planar object, its fingers and their limits, for planning (SI).

    Attributes:
        contacts_body: ``(n, 2)`` initial contact points in the object frame [m].
        mu, fn, lam: ``(n,)`` friction coefficient [-], normal force [N], λ [m].
        half_extent: Half the object's size along its own x and y axes [m].
        pose: Initial world pose ``(x [m], y [m], θ [rad])``.
        margin: Contacts stay this far inside the object's edge [m].
        max_speed: Largest fingertip speed [m/s].
        allow_spin: Whether fingertips may spin (then their spin rate is a control).
        max_spin: Largest fingertip spin rate [rad/s] when allowed.
        fn_bounds: ``(lo, hi)`` [N], ``0 < lo <= hi``: the normal forces become controls
            within these bounds, one per finger and interval (``λ`` stays fixed, so
            ``m_max = λ μ f_n`` scales with the force); ``None`` (default): ``fn`` is fixed.
            Without an external load only the forces' ratios change the motion (equilibrium
            is homogeneous in ``F``), so their common scale is the solver's choice.
        name: Problem name recorded in plans.
        parameters: Problem parameters recorded in plans.
        shape: The object's outline (:mod:`planner.shapes`), or ``None``: the rectangle of
            ``half_extent``. Contacts stay ``margin`` inside it; ``half_extent`` is then the
            outline's bounding box (a bound that the outline's own rows tighten).
        support: What the object rests on (a table or palm that does not move), or ``None``.
        weight: The object's weight on the support [N], >= 0 (its load is this plus the
            fingers' normal forces).
        external_wrench: ``(f_x [N], f_y [N], m [N·m])`` a constant load on the object's
            origin, world frame.
    """

    contacts_body: NDArray[np.float64]
    mu: NDArray[np.float64]
    fn: NDArray[np.float64]
    lam: NDArray[np.float64]
    half_extent: tuple[float, float]
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    margin: float = 0.5e-3
    max_speed: float = 0.01
    allow_spin: bool = False
    max_spin: float = 1.0
    fn_bounds: tuple[float, float] | None = None
    name: str = "planar"
    parameters: dict[str, Any] = field(default_factory=dict)
    shape: PlanarShape | None = None
    support: Support | None = None
    weight: float = 0.0
    external_wrench: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        # Every field checked here, once: the NLP would otherwise carry a NaN or a wrong
        # shape into CasADi, which fails far from the cause.
        pts = finite_array("contacts_body", self.contacts_body)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 1:
            raise InputError("contacts_body", f"array of shape {pts.shape}", "shape (n, 2), n >= 1")
        n = pts.shape[0]
        set_ = object.__setattr__
        set_(self, "contacts_body", pts)
        for name, allow_zero in (("mu", True), ("fn", False), ("lam", True)):
            arr = finite_array(name, getattr(self, name))
            if arr.shape != (n,):
                raise InputError(name, f"array of shape {arr.shape}", f"shape ({n},)")
            if np.any(arr < 0.0) or (not allow_zero and np.any(arr == 0.0)):
                raise InputError(name, arr.tolist(), "values >= 0" if allow_zero else "values > 0")
            set_(self, name, arr)
        half = finite_array("half_extent", self.half_extent)
        if half.shape != (2,) or np.any(half <= 0.0):
            raise InputError("half_extent", self.half_extent, "two lengths > 0 [m]")
        set_(self, "half_extent", (float(half[0]), float(half[1])))
        pose = finite_array("pose", self.pose)
        if pose.shape != (3,):
            raise InputError("pose", self.pose, "(x [m], y [m], θ [rad])")
        set_(self, "pose", (float(pose[0]), float(pose[1]), float(pose[2])))
        margin = finite_scalar("margin", self.margin)
        if not 0.0 <= margin < float(half.min()):
            raise InputError("margin", margin, f"0 <= margin < {half.min():g} m (half the size)")
        set_(self, "margin", margin)
        if np.any(np.abs(pts) > half - margin):
            raise InputError(
                "contacts_body",
                pts.tolist(),
                f"points on the object, |x| <= {half[0] - margin:g} m, |y| <= "
                f"{half[1] - margin:g} m (its half size less the margin)",
            )
        if self.shape is not None:
            if not isinstance(self.shape, PlanarShape):
                raise InputError("shape", type(self.shape).__name__, "a planner.shapes outline")
            inside = self.shape.margin(pts)
            for i in np.flatnonzero(inside < margin):
                raise InputError(
                    f"contacts_body[{i}]",
                    pts[i].tolist(),
                    f"a point at least the margin ({margin * 1e3:g} mm) inside the "
                    f"{self.shape.kind} (it is {inside[i] * 1e3:.3g} mm inside)",
                )
        if self.support is not None and not isinstance(self.support, Support):
            raise InputError("support", type(self.support).__name__, "a Support or None")
        set_(self, "weight", nonnegative_scalar("weight", self.weight))
        wext = finite_array("external_wrench", self.external_wrench)
        if wext.shape != (3,):
            raise InputError("external_wrench", self.external_wrench, "(f_x [N], f_y [N], m [N·m])")
        set_(self, "external_wrench", (float(wext[0]), float(wext[1]), float(wext[2])))
        for name in ("max_speed", "max_spin"):
            value = positive_scalar(name, getattr(self, name))
            if value > _MAX_RATE:
                raise InputError(name, value, f"a rate <= {_MAX_RATE:g} (SI)")
            set_(self, name, value)
        if not isinstance(self.allow_spin, (bool, np.bool_)):
            raise InputError("allow_spin", self.allow_spin, "True or False")
        set_(self, "allow_spin", bool(self.allow_spin))
        if self.fn_bounds is not None:
            set_(self, "fn_bounds", _fn_bounds(self.fn_bounds))
        if not isinstance(self.name, str):
            raise InputError("name", self.name, "a string")
        if not isinstance(self.parameters, dict):
            raise InputError("parameters", self.parameters, "a dict")

    @classmethod
    def from_grasp(
        cls,
        grasp: PlanarGrasp,
        *,
        max_speed: float,
        allow_spin: bool = False,
        max_spin: float = 1.0,
        margin: float = 0.5e-3,
    ) -> PlanarPlanProblem:
        """The planning problem of a grasp at its start (its fingers' motions are not used).

        Args:
            grasp: The object, fingers, support and load.
            max_speed: Largest fingertip speed [m/s].
            allow_spin: Whether fingertips may spin.
            max_spin: Largest fingertip spin rate [rad/s] when allowed.
            margin: Contacts stay this far inside the outline [m].
        """
        if not isinstance(grasp, PlanarGrasp):
            raise InputError("grasp", type(grasp).__name__, "a PlanarGrasp")
        box = np.max(np.abs(grasp.shape.outline()), axis=0)
        # A rectangle is its box bounds; other outlines add their own rows.
        shape = None if isinstance(grasp.shape, Rectangle) else grasp.shape
        return cls(
            contacts_body=grasp.contacts,
            mu=grasp.mu,
            fn=grasp.fn,
            lam=grasp.lam,
            half_extent=(float(box[0]), float(box[1])),
            pose=tuple(float(v) for v in grasp.pose),  # type: ignore[arg-type]
            margin=margin,
            max_speed=max_speed,
            allow_spin=allow_spin,
            max_spin=max_spin,
            name=grasp.name or grasp.shape.kind,
            shape=shape,
            support=grasp.support,
            weight=grasp.mass * GRAVITY,
            external_wrench=tuple(float(v) for v in grasp.external_wrench),  # type: ignore[arg-type]
        )

    @property
    def n_contacts(self) -> int:
        """Number of fingers."""
        return int(np.asarray(self.contacts_body).shape[0])

    @property
    def n_spin(self) -> int:
        """Number of spin controls per interval (``n`` if fingertips may spin, else 0)."""
        return self.n_contacts if self.allow_spin else 0

    @property
    def n_fn(self) -> int:
        """Number of normal-force controls per interval (``n`` with ``fn_bounds``, else 0)."""
        return self.n_contacts if self.fn_bounds is not None else 0


#: Largest speed [m/s] or spin rate [rad/s] a plan may allow: far above any fingertip's, and
#: small enough that the NLP's scaled rows stay finite.
_MAX_RATE = 1e6


def _fn_bounds(bounds: Any) -> tuple[float, float]:
    """``(lo, hi)`` [N] as floats with ``0 < lo <= hi``, both finite, or :class:`InputError`."""
    try:
        lo, hi = (float(b) for b in bounds)
    except (TypeError, ValueError):
        raise InputError("fn_bounds", bounds, "(lo, hi) normal forces [N]") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo <= hi):
        raise InputError("fn_bounds", bounds, "finite (lo, hi) [N] with 0 < lo <= hi")
    return lo, hi
