"""A user's planar grasp: an object outline, any number of soft fingers, an optional support.

A :class:`PlanarGrasp` is data: the thesis' card is one instance, a 60 × 40 mm rectangle
under three fingers another. Fingers press on the object's face (the contact normal is out
of the plane), each with its own friction coefficient, normal force and limit surface
(elliptic with λ, the hard finger λ = 0, or λ from a pressure model), and a prescribed
fingertip motion. :func:`planner.simulate_grasp.simulate_grasp` simulates it; grasp files
(:mod:`planner.grasp_file`) describe it in TOML or JSON.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import finite_array, finite_scalar, nonnegative_scalar, positive_scalar
from .exceptions import InputError
from .friction import EllipticLimitSurface, PowerLawPressure, moment_ratio
from .shapes import PlanarShape

__all__ = [
    "GRAVITY",
    "Finger",
    "FingerLaw",
    "FingerSet",
    "FingertipMotion",
    "PlanarGrasp",
    "Support",
]

#: Standard gravity [m/s²], for an object's weight on its support.
GRAVITY = 9.80665


@dataclass(frozen=True, eq=False)
class FingertipMotion:
    """A fingertip's prescribed planar motion: world velocity and spin over time.

    Use the constructors: :meth:`constant`, :meth:`piecewise` or :meth:`of_time`.

    Attributes:
        starts: ``(m,)`` times at which each piece starts [s], the first 0, increasing
            (empty for a function of time).
        twists: ``(m, 3)`` per piece ``(v_x [m/s], v_y [m/s], ω [rad/s])``, world frame
            velocity and spin about the contact normal; the last piece holds to the end.
        function: A function of time ``t`` [s] returning ``(v_x, v_y, ω)``, or ``None``.
    """

    starts: NDArray[np.float64]
    twists: NDArray[np.float64]
    function: Callable[[float], ArrayLike] | None = None

    @classmethod
    def constant(cls, velocity: ArrayLike, spin: float = 0.0) -> FingertipMotion:
        """A constant world velocity ``(v_x, v_y)`` [m/s] and spin ``ω`` [rad/s]."""
        v = finite_array("velocity", velocity)
        if v.shape != (2,):
            raise InputError("velocity", f"array of shape {v.shape}", "(v_x, v_y) in m/s")
        return cls(np.zeros(1), np.r_[v, finite_scalar("spin", spin)][None, :])

    @classmethod
    def piecewise(cls, starts: ArrayLike, twists: ArrayLike) -> FingertipMotion:
        """Piecewise-constant twists: piece ``j`` from ``starts[j]`` until the next start.

        Args:
            starts: ``(m,)`` start times [s]: 0 first, strictly increasing.
            twists: ``(m, 3)`` ``(v_x [m/s], v_y [m/s], ω [rad/s])`` per piece.
        """
        t = finite_array("starts", starts, ndim=1)
        w = finite_array("twists", twists, ndim=2, last_dim=3)
        if t.size == 0 or t[0] != 0.0 or np.any(np.diff(t) <= 0):
            raise InputError("starts", t.tolist(), "increasing start times [s], the first 0")
        if w.shape[0] != t.size:
            raise InputError("twists", f"{w.shape[0]} pieces", f"one per start time ({t.size})")
        return cls(t, w)

    @classmethod
    def of_time(cls, function: Callable[[float], ArrayLike]) -> FingertipMotion:
        """Any function of time ``t`` [s] returning ``(v_x [m/s], v_y [m/s], ω [rad/s])``.

        It is checked at every call; a grasp with one cannot be written to a file.
        """
        if not callable(function):
            raise InputError("function", type(function).__name__, "a function of time")
        return cls(np.zeros(0), np.zeros((0, 3)), function)

    def __call__(self, t: float, span_start: float | None = None) -> NDArray[np.float64]:
        """The twist ``(v_x [m/s], v_y [m/s], ω [rad/s])`` at time ``t`` [s].

        ``span_start`` [s]: ``t`` lies in an integration span from there that crosses no
        start of this motion; a piecewise motion then gives the piece holding at
        ``span_start`` even at the span's end, where the next piece starts (an integrator's
        last stage must not see the next piece's twist).
        """
        if self.function is None and span_start is not None:
            t = span_start
        if self.function is not None:
            try:
                out = np.asarray(self.function(t), dtype=float)
            except (TypeError, ValueError) as exc:
                raise InputError("motion", f"non-numeric at t = {t:.6g} s", "reals") from exc
            if out.shape != (3,) or not np.all(np.isfinite(out)):
                raise InputError(
                    "motion", f"{out.shape} or NaN at t = {t:.6g} s", "finite (v_x, v_y, ω)"
                )
            return out
        return np.asarray(self.twists[np.searchsorted(self.starts, t, side="right") - 1])

    @property
    def is_constant(self) -> bool:
        """Whether the twist never changes."""
        return self.function is None and self.starts.size == 1

    def to_dict(self) -> dict[str, Any]:
        """SI numbers as a grasp file holds them.

        Raises:
            InputError: A function of time, which no file can hold.
        """
        if self.function is not None:
            raise InputError("motion", "a function of time", "a constant or piecewise motion")
        if self.is_constant:
            vx, vy, w = self.twists[0]
            return {"velocity": [float(vx), float(vy)], "spin": float(w)}
        return {"starts": self.starts.tolist(), "twists": self.twists.tolist()}


class FingerLaw:
    """What every soft finger, planar or spatial, has besides its contact point: μ, its
    normal force, its limit surface (λ, or a pressure model whose λ follows ``f_n``) and its
    fingertip motion; checked by :meth:`_check_law`."""

    mu: float
    fn: float
    motion: FingertipMotion
    lam: float | None
    pressure: PowerLawPressure | None

    def _check_law(self) -> None:
        object.__setattr__(self, "mu", nonnegative_scalar("mu", self.mu))
        object.__setattr__(self, "fn", positive_scalar("fn", self.fn))
        if not isinstance(self.motion, FingertipMotion):
            raise InputError("motion", type(self.motion).__name__, "a FingertipMotion")
        if (self.lam is None) == (self.pressure is None):
            raise InputError("lam", self.lam, "either lam [m] or a pressure model, not both")
        if self.lam is not None:
            object.__setattr__(self, "lam", nonnegative_scalar("lam", self.lam))
        elif not isinstance(self.pressure, PowerLawPressure):
            raise InputError("pressure", type(self.pressure).__name__, "a PowerLawPressure")
        elif not math.isclose(self.pressure.mu, self.mu, rel_tol=1e-12):
            raise InputError(
                "pressure", f"mu = {self.pressure.mu:g}", f"the finger's own mu = {self.mu:g}"
            )

    def lam_at(self, fn: float | None = None) -> float:
        """λ [m] at normal force ``fn`` [N] (default: the finger's own)."""
        force = self.fn if fn is None else positive_scalar("fn", fn)
        if self.pressure is not None:
            return float(self.pressure.lam(force))
        assert self.lam is not None  # one of the two, checked at construction
        return self.lam


class FingerSet:
    """Per-finger arrays of a grasp (planar or spatial) with ``fingers``."""

    fingers: tuple[Any, ...]

    @property
    def n_fingers(self) -> int:
        """Number of fingers."""
        return len(self.fingers)

    @property
    def contacts(self) -> NDArray[np.float64]:
        """``(n, 2)`` or ``(n, 3)`` initial contact points, object frame [m]."""
        return np.stack([f.contact for f in self.fingers])

    @property
    def mu(self) -> NDArray[np.float64]:
        """``(n,)`` friction coefficients [-]."""
        return np.array([f.mu for f in self.fingers])

    @property
    def fn(self) -> NDArray[np.float64]:
        """``(n,)`` normal forces [N]."""
        return np.array([f.fn for f in self.fingers])

    @property
    def lam(self) -> NDArray[np.float64]:
        """``(n,)`` λ at each finger's normal force [m]."""
        return np.array([f.lam_at() for f in self.fingers])

    def fingertip_twists(self, t: float, span_start: float | None = None) -> NDArray[np.float64]:
        """``(n, 3)`` fingertip twists at ``t`` [s]: planar ``(v_x, v_y [m/s], ω [rad/s])``,
        world frame; spatial ``(u_l, u_m [m/s], ω_n [rad/s])``, contact frames.
        ``span_start``: as in :meth:`FingertipMotion.__call__`."""
        return np.stack([f.motion(t, span_start) for f in self.fingers])

    @property
    def motion_breaks(self) -> NDArray[np.float64]:
        """The times after 0 at which some fingertip's piecewise motion jumps [s], sorted."""
        starts = [t for f in self.fingers for t in f.motion.starts if t > 0.0]
        return np.unique(np.asarray(starts, dtype=float))


@dataclass(frozen=True, eq=False)
class Finger(FingerLaw):
    """One soft finger pressing on the object's face.

    Args:
        contact: ``(x, y)`` the contact point in the object frame [m].
        mu: Friction coefficient [-], >= 0 (0: a frictionless contact, which transmits
            nothing and slides freely).
        fn: Normal force [N], > 0.
        motion: The fingertip's prescribed motion (default: still; a planner ignores it).
        lam: λ = m_max / (μ f_n) of the elliptic limit surface [m], >= 0 (0: a hard finger).
            Not with ``pressure``.
        pressure: A pressure model (:class:`~planner.friction.PowerLawPressure`, with this
            finger's μ) from which λ follows ``f_n``: ``λ = c_k δ f_n^γ``. Not with ``lam``.
    """

    contact: NDArray[np.float64]
    mu: float
    fn: float
    motion: FingertipMotion = field(default_factory=lambda: FingertipMotion.constant([0.0, 0.0]))
    lam: float | None = None
    pressure: PowerLawPressure | None = None

    def __post_init__(self) -> None:
        c = finite_array("contact", self.contact)
        if c.shape != (2,):
            raise InputError("contact", f"array of shape {c.shape}", "(x, y) in m, object frame")
        c.flags.writeable = False
        object.__setattr__(self, "contact", c)
        self._check_law()


@dataclass(frozen=True, eq=False)
class Support:
    """A table or palm under the object: one more soft contact that does not move.

    Its pressure is axisymmetric over a disc of ``radius`` about ``center``, uniform
    (``k = inf``) or the power law ``(1 − ρ^k)^(1/k)`` of
    :class:`~planner.friction.PowerLawPressure`; so ``λ = c_k R``
    (:func:`~planner.friction.moment_ratio`; ``2R/3`` for the uniform disc, eq. B.4). Its load
    is the object's weight plus the fingers' normal forces, which press the object onto it.

    Args:
        mu: Friction coefficient between object and support [-], > 0.
        radius: Radius of the pressure patch [m], > 0.
        center: ``(x, y)`` the patch's centre in the object frame [m].
        k: Pressure exponent (``math.inf``: uniform; 2: Hertz), >= 0.2.
    """

    mu: float
    radius: float
    center: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    k: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", positive_scalar("support.mu", self.mu))
        object.__setattr__(self, "radius", positive_scalar("support.radius", self.radius))
        c = finite_array("support.center", self.center)
        if c.shape != (2,):
            raise InputError("support.center", f"shape {c.shape}", "(x, y) in m, object frame")
        c.flags.writeable = False
        object.__setattr__(self, "center", c)
        k = self.k
        if not (isinstance(k, (int, float)) and (k == math.inf or (math.isfinite(k) and k >= 0.2))):
            raise InputError("support.k", k, "a pressure exponent >= 0.2, or math.inf (uniform)")
        object.__setattr__(self, "k", float(k))

    @property
    def lam(self) -> float:
        """``λ = c_k R`` [m]."""
        return float(moment_ratio(self.k) * self.radius)


@dataclass(frozen=True, eq=False)
class PlanarGrasp(FingerSet):
    """A planar object, the fingers on it and what it rests on.

    Args:
        shape: The object's outline (:mod:`planner.shapes`).
        fingers: One or more :class:`Finger`; contacts must lie inside the outline.
        pose: Initial world pose ``(x [m], y [m], θ [rad])`` of the object frame.
        support: What the object rests on, or ``None`` (a frictionless table, as the card's).
        mass: The object's mass [kg], >= 0: its weight loads the support.
        external_wrench: ``(f_x [N], f_y [N], m [N·m])`` a constant load on the object's
            origin, world frame.
        name: A label for outputs.

    Raises:
        InputError: A field out of range (named), a contact or the support's centre outside
            the outline, or nothing that can hold the object (every finger frictionless and
            no support).
    """

    shape: PlanarShape
    fingers: tuple[Finger, ...]
    pose: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    support: Support | None = None
    mass: float = 0.0
    external_wrench: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.shape, PlanarShape):
            raise InputError("shape", type(self.shape).__name__, "a planner.shapes outline")
        fingers = tuple(self.fingers)
        if not fingers or not all(isinstance(f, Finger) for f in fingers):
            raise InputError("fingers", f"{len(fingers)} entries", "one or more Finger")
        object.__setattr__(self, "fingers", fingers)
        pose = finite_array("pose", self.pose)
        if pose.shape != (3,):
            raise InputError("pose", f"array of shape {pose.shape}", "(x [m], y [m], θ [rad])")
        object.__setattr__(self, "pose", pose)
        wext = finite_array("external_wrench", self.external_wrench)
        if wext.shape != (3,):
            raise InputError(
                "external_wrench", f"shape {wext.shape}", "(f_x [N], f_y [N], m [N·m])"
            )
        object.__setattr__(self, "external_wrench", wext)
        object.__setattr__(self, "mass", nonnegative_scalar("mass", self.mass))
        margins = self.shape.margin(self.contacts)
        for i in np.flatnonzero(margins < 0):
            raise InputError(
                f"fingers[{i}].contact",
                self.contacts[i].tolist(),
                f"a point inside the {self.shape.kind} (it is {-margins[i] * 1e3:.3g} mm outside)",
            )
        if self.support is not None:
            if not isinstance(self.support, Support):
                raise InputError("support", type(self.support).__name__, "a Support or None")
            if self.shape.margin(self.support.center) < 0:
                raise InputError(
                    "support.center", self.support.center.tolist(), "a point under the object"
                )
        elif not np.any(self.mu * self.fn > 0):
            raise InputError(
                "fingers",
                "every finger frictionless (mu = 0) and no support",
                "a finger with mu > 0 or a support: nothing else can hold the object",
            )

    @property
    def support_load(self) -> float:
        """The support's normal force: weight plus the fingers' normal forces [N]."""
        return float(self.mass * GRAVITY + self.fn.sum())

    def limit_surfaces(self) -> EllipticLimitSurface:
        """The fingers' limit surfaces, stacked (the support's is not among them)."""
        return EllipticLimitSurface(self.mu, self.fn, self.lam)

    def with_fingers(self, **changes: Any) -> PlanarGrasp:
        """The same grasp with every finger's fields changed (e.g. ``fn=2.0``)."""
        import dataclasses

        fingers = tuple(dataclasses.replace(f, **changes) for f in self.fingers)
        return dataclasses.replace(self, fingers=fingers)
