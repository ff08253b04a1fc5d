r"""The thesis' closed forms and simulation programs, as printed, read as in docs/physics.md §5.

Source: Y. Xue, *Dexterous sliding manipulation using soft fingers*, M.S. thesis, San Jose
State University, 1994 (see docs/references.md). Two programs are translated here, each with
its parameters exposed as keyword arguments:

* :func:`card_program` — App. C.1, the business card turned by two soft fingers under
  force-direction control (eq. 2.3, 2.9–2.12), in SI units (m, N, N·m, s, rad).
* :func:`hemi_ellipsoid_program` — App. C.2, a hemi-ellipsoid moved up at constant speed by
  three soft fingers under motion control (eq. 3.13–3.15, B.1–B.3), in the thesis' **cm**
  (it reproduces Table 4.1, typed in as :data:`TABLE_4_1`, to within 0.0006 cm: 41 of the
  44 three-decimal entries round to the printed value, three are off by 0.0005–0.0006 cm,
  and the entry printed 2.24 is 2.243; double precision, ``pi = 3.14159`` or single
  precision change this by under 1e-5 cm).

and, as an independent reference for the card, the exact solution of docs/physics.md §4
(:func:`card_exact_rotation`, :func:`card_exact_x`).

Sign convention: the card's rotation is reported **clockwise positive**, the thesis' sign
(eq. 2.9's minus sign says the card turns clockwise; the program drops it). Everything else
is as in the thesis' figures: finger 1 at ``(X, Y)`` with ``Y > 0`` for the card; the
hemi-ellipsoid's contact 1 at ``(x, y, z)`` on ``x²/a² + y²/b² + z²/c² = 1``.

Errata and choices (docs/physics.md §5), fixed or exposed here:

* App. C.1 uses ``r`` before setting it: it is ``y0`` (the finger starts at ``(0, y0)``).
* App. C.1's ``while(y > 0.0001);`` has a stray ``;``: the block that follows is the loop.
* App. C.1's rate is ``w = v cos q / (r + λ cot ψ cos q)`` where eq. 2.9 has ``v cos β`` with
  ``tan β`` from eq. 2.10: both are offered (``rate="program"`` / ``rate="eq2.9"``).
* App. C.1's slip is ``+X`` where eq. 2.11 has ``−``: ``+X`` is the physical sign (the
  fingers slide outward and align) and is the one used.
* With ``dτ = 1 s`` the program's explicit Euler steps are coarse: it stops at 78.52° where
  the exact motion has turned 77.44° at the same stopping height ``Y = 1e-4 m`` (77.651° in
  the limit ``Y → 0``).
* App. C.2 codes ``D = +8(AB + λ² sin α)``; eq. B.2's ``D = −8(...)`` is the one that
  reproduces Table 4.1 and is used. App. C.2 computes ``alphan`` but uses ``alphar``: the same
  angle α. Its hard-coded ``0.5`` (in ``vs`` and ``ds1``) is the object's speed ``vb``, its
  ``9/25`` is ``b²/c²``, and its root is ``β = atan((−D − sqrt(D² − 4CE)) / (2C))``.
* The text says β falls from 43° to 20°; the program, which reproduces Table 4.1, gives
  41.5° to 21.0° over its 15 steps.
* Eq. 3.13–3.14 and B.2 mix dimensions (``B = λ² − r sin²α`` adds cm² to cm, ``M_b = F_b``
  in B.4 sets a length to 1 cm, the speeds 0.5 cm/s are folded into ``vs``): the closed form
  depends on the unit system. In cm it gives Table 4.1; the same inputs in metres give β from
  about −28° to −81° and a different path. It is reproduced here in the thesis' units, as the
  thesis' closed form; a general quasistatic solver is the physics to trust in 3D.
* Re-deriving eq. 3.13 from eq. 3.9, B.4 (``M_b = F_b``), 3.11 and 3.12 gives
  ``f_t = f_n r sin 2α / (2F)`` and ``m_n = f_n λ² (cos β − sin α sin β) / F``: the printed
  ``f_t``, ``m_n`` are twice these, and eq. 3.15 divides by 4 accordingly, so β is unaffected.
  The printed pair satisfies ``f_t² + m_n²/λ² = 4 f_n²``: the halved pair lies on the limit
  surface (3.2) with ``μ = 1``. ``f_t``, ``m_n`` are reported as printed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import integrate

from planner.problems.card import Card
from planner.problems.hemi_ellipsoid import HemiEllipsoid

from ._validation import finite_scalar, nonnegative_scalar, positive_scalar
from .exceptions import ClosedFormDomainError, InputError, UnknownNameError

__all__ = [
    "CARD_DEFAULTS",
    "CARD_RATES",
    "CARD_SLIPS",
    "HEMI_D_SIGNS",
    "HEMI_ELLIPSOID_DEFAULTS",
    "TABLE_4_1",
    "CardProgramResult",
    "HemiEllipsoidContact",
    "HemiEllipsoidProgramResult",
    "card_exact_rotation",
    "card_exact_x",
    "card_program",
    "compare_with_table_4_1",
    "hemi_ellipsoid_coefficients",
    "hemi_ellipsoid_program",
]

#: Valid values of ``card_program(rate=...)``.
CARD_RATES: tuple[str, ...] = ("eq2.9", "program")

#: Valid values of ``card_program(slip=...)``: the program's ``+X`` and eq. 2.11's ``−X``.
CARD_SLIPS: tuple[str, ...] = ("+X", "eq2.11")

#: Valid values of ``hemi_ellipsoid_program(d_sign=...)``: eq. B.2's and App. C.2's.
HEMI_D_SIGNS: tuple[str, ...] = ("B.2", "C.2")

# The physical values are those of the problem definitions (one source): the card's in SI,
# the hemi-ellipsoid's converted from SI to the thesis' cm.
_CARD = Card()
_HEMI = HemiEllipsoid()


def _cm(metres: float) -> float:
    """Metres (or m/s) to cm (cm/s), rounded to 12 significant digits.

    The rounding only removes the binary residue of the conversion (``0.0035 * 100`` is
    ``0.35000000000000003``), so the thesis' values come out exactly as printed (0.35 cm).
    """
    return float(f"{100.0 * metres:.12g}")


_CARD_Y0: float = _CARD.y0
_CARD_MU: float = _CARD.mu
_CARD_FN: float = _CARD.fn
_CARD_MN_MAX: float = _CARD.mn_max
_CARD_V: float = _CARD.v
_HEMI_A: float = _cm(_HEMI.a)
_HEMI_B: float = _cm(_HEMI.b)
_HEMI_C: float = _cm(_HEMI.c)
_HEMI_Z0: float = _cm(_HEMI.z0)
_HEMI_LAM: float = _cm(_HEMI.lam)
_HEMI_FN: float = _HEMI.fn
_HEMI_V: float = _cm(_HEMI.v)
_HEMI_VB: float = _cm(_HEMI.vb)

#: Keyword arguments of :func:`card_program` and their defaults (SI units; App. C.1's values,
#: the physical ones from :class:`planner.problems.card.Card`), read-only;
#: ``dict(CARD_DEFAULTS)`` for a mutable copy.
CARD_DEFAULTS: Mapping[str, float | int | str] = MappingProxyType(
    {
        "y0": _CARD_Y0,
        "mu": _CARD_MU,
        "fn": _CARD_FN,
        "mn_max": _CARD_MN_MAX,
        "v": _CARD_V,
        "dtau": 1.0,
        "stop_y": 1e-4,
        "rate": "program",
        "max_steps": 100_000,
        "slip": "+X",
    }
)

#: Keyword arguments of :func:`hemi_ellipsoid_program` and their defaults (cm, s; App. C.2; the
#: geometry, λ, f_n and speeds from :class:`planner.problems.hemi_ellipsoid.HemiEllipsoid`,
#: converted from SI to cm), read-only.
HEMI_ELLIPSOID_DEFAULTS: Mapping[str, float | int | str] = MappingProxyType(
    {
        "a": _HEMI_A,
        "b": _HEMI_B,
        "c": _HEMI_C,
        "z0": _HEMI_Z0,
        "lam": _HEMI_LAM,
        "fn": _HEMI_FN,
        "v": _HEMI_V,
        "vb": _HEMI_VB,
        "dt": 0.5,
        "t_end": 7.5,
        "z_stop": 1.0,
        "max_steps": 100_000,
        "d_sign": "B.2",
    }
)

# Table 4.1 of the thesis (ch. 4.3), typed from the thesis as printed: rows (t [s], X, Y, Z [cm])
# of the fingertip (contact 1) in the object frame, ordered by t (the thesis prints two blocks
# of 8 rows side by side). Every entry has 3 decimals except t = 0 (0, 1.8, 4) and Y = 2.24 at
# t = 3.5, printed with 2 decimals.
TABLE_4_1: tuple[tuple[float, float, float, float], ...] = (
    (0.0, 0.0, 1.8, 4.0),
    (0.5, 0.172, 1.908, 3.848),
    (1.0, 0.344, 2.000, 3.683),
    (1.5, 0.513, 2.075, 3.508),
    (2.0, 0.679, 2.136, 3.323),
    (2.5, 0.840, 2.184, 3.128),
    (3.0, 0.996, 2.220, 2.925),
    (3.5, 1.147, 2.24, 2.715),
    (4.0, 1.290, 2.256, 2.497),
    (4.5, 1.427, 2.259, 2.274),
    (5.0, 1.556, 2.252, 2.046),
    (5.5, 1.678, 2.236, 1.812),
    (6.0, 1.792, 2.213, 1.575),
    (6.5, 1.897, 2.182, 1.335),
    (7.0, 1.994, 2.144, 1.092),
    (7.5, 2.082, 2.099, 0.846),
)

_FloatArray = NDArray[np.float64]


def _frozen(values: list[float]) -> _FloatArray:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


def _step_count(name: str, value: Any) -> int:
    """Return ``value`` as an int >= 1 (an integral float such as ``1e5`` is accepted)."""
    integral = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if isinstance(value, (float, np.floating)):
        integral = math.isfinite(value) and value == int(value)
    if not integral:
        raise InputError(name, value, "an integer >= 1")
    out = int(value)
    if out < 1:
        raise InputError(name, value, "an integer >= 1")
    return out


# --------------------------------------------------------------------------------------------
# The card (ch. 2, App. C.1)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CardProgramResult:
    """Rows of App. C.1's card simulation (SI units).

    Row ``k`` is the state after ``k`` steps (row 0 the initial state ``(0, y0)``); the
    quantities ``w``, ``ft``, ``mn``, ``vslip`` and ``q_deg`` are evaluated *at* that row's
    state, i.e. they drive the step to row ``k + 1`` (row 0 holds the program's ``w0`` and
    ``vslip_x0``; the last row holds the rate at the final state, which drives no step).
    Every array has ``n_steps + 1`` entries; the arrays are read-only.

    Attributes:
        tau: Simulation parameter τ = k·dτ [s] (the thesis' "time").
        w: Card angular velocity ω [rad/s], clockwise positive (eq. 2.9 without its sign).
        q_deg: Contact angle q = 90° − atan2(Y, X) [deg] (eq. 2.12), clockwise from +Y.
        rotation_deg: Accumulated card rotation Σ ω dτ [deg], clockwise positive (the
            program's ``z``).
        x: Finger 1's X [m] (finger 2 is at ``(−X, −Y)``).
        y: Finger 1's Y [m].
        r: Distance of finger 1 from the card's centre, sqrt(X² + Y²) [m].
        ft: Tangential finger force f_t [N] (eq. 2.3).
        mn: Normal moment m_n [N·m] (eq. 2.3).
        vslip: Finger 1's slip speed along +X, ω λ cot ψ [m/s].
        n_steps: Number of Euler steps taken.
        y0, mu, fn, mn_max, v, dtau, stop_y, rate, max_steps, slip: The parameters used
            (see :func:`card_program`).
    """

    CSV_COLUMNS: ClassVar[tuple[str, ...]] = (
        "tau",
        "w",
        "q_deg",
        "rotation_deg",
        "x",
        "y",
        "r",
        "ft",
        "mn",
    )
    #: The CSV header: :attr:`CSV_COLUMNS` with each unit (the angles clockwise positive).
    CSV_HEADER: ClassVar[tuple[str, ...]] = (
        "tau_s",
        "w_cw_rad_s",
        "q_deg",
        "rotation_cw_deg",
        "x_m",
        "y_m",
        "r_m",
        "ft_N",
        "mn_N_m",
    )

    tau: _FloatArray
    w: _FloatArray
    q_deg: _FloatArray
    rotation_deg: _FloatArray
    x: _FloatArray
    y: _FloatArray
    r: _FloatArray
    ft: _FloatArray
    mn: _FloatArray
    vslip: _FloatArray
    n_steps: int
    y0: float
    mu: float
    fn: float
    mn_max: float
    v: float
    dtau: float
    stop_y: float
    rate: str
    max_steps: int
    slip: str = "+X"

    @property
    def lam(self) -> float:
        """λ = m_n,max / (μ f_n) [m]."""
        return self.mn_max / (self.mu * self.fn)

    def columns(self) -> dict[str, _FloatArray]:
        """The CSV columns ``tau,w,q_deg,rotation_deg,x,y,r,ft,mn``, in that order."""
        return {name: getattr(self, name) for name in self.CSV_COLUMNS}

    def as_table(self) -> _FloatArray:
        """The CSV columns as one array of shape ``(n_steps + 1, 9)`` (see :meth:`columns`)."""
        return np.column_stack(list(self.columns().values()))


def _card_state(
    r: float, q: float, *, lam: float, mu: float, fn: float, v: float, rate: str
) -> tuple[float, float, float, float] | None:
    """(f_t [N], m_n [N·m], ω [rad/s], v_slip [m/s]) at ``(r, q)``, None where undefined."""
    ft = mu * fn * lam / math.sqrt(lam**2 + (r * math.cos(q)) ** 2)
    mn = ft * r * math.cos(q)
    if mn == 0.0:  # the fingers are aligned (Y = 0): cot ψ = λ f_t / m_n is undefined
        return None
    cot_psi = lam * ft / mn
    den = r + lam * cot_psi * math.cos(q)
    if rate == "program":
        w = v * math.cos(q) / den
    else:  # eq. 2.9 with tan β from eq. 2.10 (den = r + λ²/r > 0)
        beta = math.atan2(lam * cot_psi * math.sin(q), den)
        w = v * math.cos(beta) / den
    vslip = w * lam * cot_psi
    if not all(math.isfinite(u) for u in (ft, mn, w, vslip)):
        return None
    return ft, mn, w, vslip


def card_program(
    *,
    y0: float = _CARD_Y0,
    mu: float = _CARD_MU,
    fn: float = _CARD_FN,
    mn_max: float = _CARD_MN_MAX,
    v: float = _CARD_V,
    dtau: float = 1.0,
    stop_y: float = 1e-4,
    rate: str = "program",
    max_steps: int = 100_000,
    slip: str = "+X",
) -> CardProgramResult:
    """Run App. C.1: the card turned by two soft fingers with forces kept along ±X.

    Each step evaluates eq. 2.3 (``f_t = λ μ f_n / sqrt(λ² + r² cos² q)``, ``m_n = f_t r cos q``),
    ``cot ψ = λ f_t / m_n``, the rate ``ω`` and the slip ``v_slip = ω λ cot ψ``, then moves the
    finger by explicit Euler (eq. 2.11 with the slip along +X, the physical sign) and updates
    ``r``, ``q`` by eq. 2.12, while ``Y > stop_y``. The last step may overshoot below
    ``stop_y`` (even below 0), as the program's does; the final row's rate is evaluated there.

    Args:
        y0: Initial finger position ``(0, y0)`` [m], > 0 (the program's ``y = r = 0.015``).
        mu: Friction coefficient μ [-], > 0.
        fn: Normal force f_n [N], > 0.
        mn_max: Largest normal moment m_n,max [N·m], > 0; λ = m_n,max / (μ f_n) [m].
        v: Fingertip speed [m/s], > 0.
        dtau: Euler step dτ [s], > 0.
        stop_y: The loop runs while ``Y > stop_y`` [m]; 0 < stop_y < y0.
        rate: ``"program"``: ``ω = v cos q / (r + λ cot ψ cos q)``, as coded in App. C.1;
            ``"eq2.9"``: ``ω = v cos β / (r + λ cot ψ cos q)`` with ``tan β`` from eq. 2.10.
            Both agree at ``q = 0``.
        max_steps: Most Euler steps allowed, an integer >= 1.
        slip: ``"+X"``: the finger slides along ``+X``, as coded in App. C.1 (the physical
            sign: the fingers slide outward and align); ``"eq2.11"``: along ``−X``, eq.
            2.11 as printed (offered to show the erratum: the fingers slide inward and the
            card spins on past a full turn).

    Returns:
        The rows of the simulation (:class:`CardProgramResult`).

    Raises:
        InputError: If a parameter is outside its range (the error names it).
        UnknownNameError: If ``rate`` is not one of :data:`CARD_RATES` or ``slip`` not one of
            :data:`CARD_SLIPS`.
        ClosedFormDomainError: If ``max_steps`` steps do not reach ``Y <= stop_y``
            (argument ``max_steps``), or the last step lands exactly on ``Y = 0`` where
            ``cot ψ`` is undefined (argument ``dtau``).
    """
    y0 = positive_scalar("y0", y0)
    mu = positive_scalar("mu", mu)
    fn = positive_scalar("fn", fn)
    mn_max = positive_scalar("mn_max", mn_max)
    v = positive_scalar("v", v)
    dtau = positive_scalar("dtau", dtau)
    stop_y = positive_scalar("stop_y", stop_y)
    if stop_y >= y0:
        raise InputError("stop_y", stop_y, f"0 < stop_y < y0 = {y0:g} m")
    if rate not in CARD_RATES:
        raise UnknownNameError("rate", rate, CARD_RATES)
    if slip not in CARD_SLIPS:
        raise UnknownNameError("slip", slip, CARD_SLIPS)
    max_steps = _step_count("max_steps", max_steps)
    slip_sign = 1.0 if slip == "+X" else -1.0

    lam = mn_max / (mu * fn)
    r, q, x, y, rot = y0, 0.0, 0.0, y0, 0.0
    cols: dict[str, list[float]] = {
        name: [] for name in ("tau", "w", "q_deg", "rot", "x", "y", "r", "ft", "mn", "vslip")
    }
    k = 0
    while True:
        state = _card_state(r, q, lam=lam, mu=mu, fn=fn, v=v, rate=rate)
        if state is None:
            raise ClosedFormDomainError(
                "dtau",
                dtau,
                "a step that does not land exactly on the fingers' alignment Y = 0",
                where=f"state after {k} steps: X={x:g} m, Y={y:g} m",
            )
        ft, mn, w, vslip = state
        for name, val in zip(
            cols,
            (k * dtau, w, math.degrees(q), math.degrees(rot), x, y, r, ft, mn, vslip),
            strict=True,
        ):
            cols[name].append(val)
        if not y > stop_y:
            break
        if k >= max_steps:
            raise ClosedFormDomainError(
                "max_steps",
                max_steps,
                "enough steps to reach Y <= stop_y (raise max_steps or dtau)",
                where=f"after {k} steps: Y={y:g} m > stop_y={stop_y:g} m",
            )
        rot += w * dtau
        y = r * math.cos(q + w * dtau)
        x = r * math.sin(q + w * dtau) + slip_sign * vslip * dtau
        q = math.pi / 2.0 - math.atan2(y, x)
        r = math.hypot(x, y)
        k += 1

    return CardProgramResult(
        tau=_frozen(cols["tau"]),
        w=_frozen(cols["w"]),
        q_deg=_frozen(cols["q_deg"]),
        rotation_deg=_frozen(cols["rot"]),
        x=_frozen(cols["x"]),
        y=_frozen(cols["y"]),
        r=_frozen(cols["r"]),
        ft=_frozen(cols["ft"]),
        mn=_frozen(cols["mn"]),
        vslip=_frozen(cols["vslip"]),
        n_steps=k,
        y0=y0,
        mu=mu,
        fn=fn,
        mn_max=mn_max,
        v=v,
        dtau=dtau,
        stop_y=stop_y,
        rate=rate,
        max_steps=max_steps,
        slip=slip,
    )


def _card_exact_check(y0: float, lam: float) -> tuple[float, float]:
    return positive_scalar("y0", y0), nonnegative_scalar("lam", lam)


def _card_exact_theta(y: float, y0: float, lam: float) -> float:
    # θ(Y) = ∫_Y^Y0 dy / X(y). With y = Y0 − u² the 1/sqrt singularity at y = Y0 goes:
    # dy / X = 2 du / sqrt(h(u)),  h(u) = X²/u² = 2Y0 − u² + 2λ² g(u),
    # g(u) = −log1p(−u²/Y0) / u²  (→ 1/Y0 as u → 0), finite on [0, sqrt(Y0 − Y)].
    def integrand(u: float) -> float:
        s = u * u / y0
        if s >= 1.0:  # y = 0: X is infinite there
            return 0.0
        g = 1.0 / y0 if u == 0.0 else -math.log1p(-s) / (u * u)
        return 2.0 / math.sqrt(2.0 * y0 - u * u + 2.0 * lam * lam * g)

    upper = math.sqrt(y0 - y)
    if upper == 0.0:
        return 0.0
    value, _err = integrate.quad(integrand, 0.0, upper, epsabs=1e-14, epsrel=1e-12, limit=200)
    return float(value)


@overload
def card_exact_rotation(y: float, *, y0: float = ..., lam: float = ...) -> float: ...
@overload
def card_exact_rotation(
    y: list[float] | tuple[float, ...] | NDArray[Any], *, y0: float = ..., lam: float = ...
) -> _FloatArray: ...
def card_exact_rotation(
    y: ArrayLike, *, y0: float = _CARD_Y0, lam: float = 0.0065
) -> float | _FloatArray:
    """Exact clockwise card rotation θ(Y) [rad] when finger 1 is at height Y (docs/physics.md §4).

    ``θ(Y) = ∫_Y^Y0 dy / X(y)`` with ``X² = Y0² − y² + 2λ² ln(Y0/y)``, the exact solution of
    ``dX/dθ = Y + λ²/Y``, ``dY/dθ = −X`` from ``(0, Y0)``; the thesis' values (λ =
    0.00247/0.38 m) give 43.750° at Y = 0.010 m, 62.983° at Y = 0.005 m and 77.651° as
    Y → 0 (the fingers align and the card stops). The motion is rate-independent, so no speed
    enters.

    Args:
        y: Finger height(s) Y [m], 0 <= Y <= y0 (Y = 0 gives the limit); scalar or array.
        y0: Initial height Y0 [m], > 0.
        lam: λ = m_n,max / (μ f_n) [m], >= 0 (0: hard finger, θ = acos(Y/Y0)).

    Returns:
        θ [rad], a float for a scalar ``y``, else an array of ``y``'s shape.

    Raises:
        InputError: If ``y`` is outside ``[0, y0]`` or a parameter is out of range.
    """
    y0, lam = _card_exact_check(y0, lam)
    if np.ndim(y) == 0:
        yy = finite_scalar("y", y)
        if not 0.0 <= yy <= y0:
            raise InputError("y", yy, f"0 <= y <= y0 = {y0:g} m")
        return _card_exact_theta(yy, y0, lam)
    arr = _checked_heights(y, y0, allow_zero=True)
    out = np.array([_card_exact_theta(float(u), y0, lam) for u in arr.ravel()], dtype=float)
    return out.reshape(arr.shape)


def _checked_heights(y: ArrayLike, y0: float, *, allow_zero: bool) -> _FloatArray:
    try:
        arr = np.asarray(y, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError("y", y, "real heights [m]") from exc
    low_ok = arr >= 0.0 if allow_zero else arr > 0.0
    if not np.all(np.isfinite(arr) & low_ok & (arr <= y0)):
        allowed = "0 <= y <= y0" if allow_zero else "0 < y <= y0"
        raise InputError("y", f"array with range [{np.min(arr)}, {np.max(arr)}]", allowed)
    return arr


@overload
def card_exact_x(y: float, *, y0: float = ..., lam: float = ...) -> float: ...
@overload
def card_exact_x(
    y: list[float] | tuple[float, ...] | NDArray[Any], *, y0: float = ..., lam: float = ...
) -> _FloatArray: ...
def card_exact_x(y: ArrayLike, *, y0: float = _CARD_Y0, lam: float = 0.0065) -> float | _FloatArray:
    """Exact X [m] of finger 1 when it is at height Y (docs/physics.md §4).

    ``X = sqrt(Y0² − Y² + 2λ² ln(Y0/Y))`` (X = 0.012620 m at Y = 0.010 m for the thesis'
    values).

    Args:
        y: Finger height(s) Y [m], 0 < Y <= y0; scalar or array.
        y0: Initial height Y0 [m], > 0.
        lam: λ [m], >= 0.

    Returns:
        X [m], a float for a scalar ``y``, else an array of ``y``'s shape.

    Raises:
        InputError: If ``y`` is outside ``(0, y0]`` or a parameter is out of range.
    """
    y0, lam = _card_exact_check(y0, lam)
    if np.ndim(y) == 0:
        yy = finite_scalar("y", y)
        if not 0.0 < yy <= y0:
            raise InputError("y", yy, f"0 < y <= y0 = {y0:g} m")
        arr = np.array(yy)
    else:
        arr = _checked_heights(y, y0, allow_zero=False)
    x2 = (y0 - arr) * (y0 + arr) + 2.0 * lam**2 * np.log(y0 / arr)
    out = np.sqrt(np.maximum(x2, 0.0))
    return float(out) if np.ndim(y) == 0 else out


# --------------------------------------------------------------------------------------------
# The hemi-ellipsoid (ch. 3, App. B, App. C.2), in cm
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HemiEllipsoidContact:
    """The closed form's quantities at one contact state (cm, s; f_n's force unit).

    Attributes:
        alpha_deg: α = 90° − θ [deg], θ the angle of the surface normal from the horizontal
            in the contact's vertical plane (B.3).
        beta_deg: Sliding angle β [deg] (B.1's root as coded in App. C.2).
        ft: Friction force f_t as printed in eq. 3.14 [f_n's unit] (twice the re-derived one,
            see the module notes).
        mn: Friction moment m_n as printed in eq. 3.14 [f_n's unit · cm].
        vs: Linear sliding speed v_s = v_b sin α / cos β [cm/s] (eq. 3.12).
        wn: Spin sliding rate ω_n = v_s m_n / (λ² f_t) [rad/s] (eq. 3.11).
    """

    alpha_deg: float
    beta_deg: float
    ft: float
    mn: float
    vs: float
    wn: float


@dataclass(frozen=True, eq=False)
class HemiEllipsoidProgramResult:
    """Rows of App. C.2's hemi-ellipsoid simulation (cm, s).

    Positions have ``n_steps + 1`` rows: row ``k`` is the state at ``t_k = k·dt`` (row 0 the
    start). Step quantities have ``n_steps`` rows: entry ``k`` is evaluated at the state of
    row ``k`` and drives the step to row ``k + 1``. The quantities at the final state, which
    drive no step, are in ``final_contact`` when the closed form is defined there (else it is
    ``None`` and ``final_contact_error`` says why). Arrays are read-only.

    Attributes:
        t: Time t_k [s].
        x, y, z: Contact 1's position in the object frame O(XYZ) [cm] (Table 4.1's X, Y, Z).
        r: Horizontal radius of the contact circle, a·sqrt(1 − z²/c²) [cm].
        psi_deg: Azimuth of contact 1 from +Y towards +X [deg].
        alpha_deg, beta_deg, ft, mn, vs, wn: Per step, see :class:`HemiEllipsoidContact`.
        final_contact: The same quantities at the final state, or ``None``.
        final_contact_error: Why they are undefined at the final state, or ``None``.
        n_steps: Number of Euler steps taken.
        a, b, c, z0, lam, fn, v, vb, dt, t_end, z_stop, max_steps, d_sign: The parameters used (see
            :func:`hemi_ellipsoid_program`).
    """

    CSV_COLUMNS: ClassVar[tuple[str, ...]] = (
        "t",
        "x",
        "y",
        "z",
        "alpha_deg",
        "beta_deg",
        "ft",
        "mn",
        "vs",
        "wn",
    )
    #: The CSV header: :attr:`CSV_COLUMNS` with each unit, the thesis' cm and f_n's unit.
    CSV_HEADER: ClassVar[tuple[str, ...]] = (
        "t_s",
        "x_cm",
        "y_cm",
        "z_cm",
        "alpha_deg",
        "beta_deg",
        "ft_fn",
        "mn_fn_cm",
        "vs_cm_s",
        "wn_rad_s",
    )
    _STEP_COLUMNS: ClassVar[tuple[str, ...]] = ("alpha_deg", "beta_deg", "ft", "mn", "vs", "wn")

    t: _FloatArray
    x: _FloatArray
    y: _FloatArray
    z: _FloatArray
    r: _FloatArray
    psi_deg: _FloatArray
    alpha_deg: _FloatArray
    beta_deg: _FloatArray
    ft: _FloatArray
    mn: _FloatArray
    vs: _FloatArray
    wn: _FloatArray
    final_contact: HemiEllipsoidContact | None
    final_contact_error: str | None
    n_steps: int
    a: float
    b: float
    c: float
    z0: float
    lam: float
    fn: float
    v: float
    vb: float
    dt: float
    t_end: float
    z_stop: float
    max_steps: int
    d_sign: str = "B.2"

    def columns(self) -> dict[str, _FloatArray]:
        """The CSV columns ``t,x,y,z,alpha_deg,beta_deg,ft,mn,vs,wn``, ``n_steps + 1`` rows.

        Row ``k`` holds the position at ``t_k`` and the quantities evaluated there; the last
        row's quantities are ``final_contact``.

        Raises:
            ClosedFormDomainError: If the closed form is undefined at the final state (then
                use the position arrays and the per-step arrays directly).
        """
        if self.final_contact is None:
            names, described = _hemi_domain_parameters(
                a=self.a, c=self.c, z0=self.z0, lam=self.lam, v=self.v, vb=self.vb, dt=self.dt
            )
            raise ClosedFormDomainError(
                names,
                described,
                "parameters for which the closed form is defined at the final state, to fill "
                "the table's last row",
                where=str(self.final_contact_error),
            )
        out: dict[str, _FloatArray] = {}
        for name in self.CSV_COLUMNS:
            values = getattr(self, name)
            if name in self._STEP_COLUMNS:
                values = np.append(values, getattr(self.final_contact, name))
            out[name] = values
        return out

    def as_table(self) -> _FloatArray:
        """The CSV columns as one array of shape ``(n_steps + 1, 10)`` (see :meth:`columns`)."""
        return np.column_stack(list(self.columns().values()))


def hemi_ellipsoid_coefficients(
    r: float, alpha: float, *, lam: float, speed_ratio: float = 1.0
) -> tuple[float, float, float, float, float]:
    """Coefficients A, B (eq. 3.14) and C, D, E (eq. B.2) of ``C tan²β + D tanβ + E = 0``.

    Generalised to a fingertip speed ``v`` different from the object's speed ``v_b``
    (``speed_ratio = v / v_b``). Derivation: eq. 3.12 with 3.11 gives
    ``v cos β = v_b sin α (sin β + (m_n/f_t) r cos α / λ²)``, so
    ``m_n/f_t = 2λ² ((v/v_b) cos β − sin α sin β) / (r sin 2α)``; with eq. 3.9 and B.4 this
    is eq. 3.14 with ``B = λ² (v/v_b) − r sin²α`` and ``m_n`` numerator
    ``2λ² ((v/v_b) cos β − sin α sin β)``, and eq. 3.15 divided by ``cos²β`` gives

    * ``C = r² sin²2α + 4λ² sin²α − 4A²``
    * ``D = −8 (A B + λ² (v/v_b) sin α)``  (eq. B.2's sign; App. C.2's ``+8`` is wrong)
    * ``E = r² sin²2α + 4λ² (v/v_b)² − 4B²``

    with ``A = (r² − λ²) sin α``. At ``v = v_b`` these are exactly the printed B.2 / 3.14.
    The expressions mix dimensions (module notes): pass cm, as the thesis does.

    Args:
        r: Radius of the contact circle [cm], >= 0.
        alpha: α [rad], finite.
        lam: λ [cm], >= 0.
        speed_ratio: v / v_b [-], > 0.

    Returns:
        ``(A, B, C, D, E)``, finite.

    Raises:
        InputError: If an argument is not a real number in its range, or the coefficients
            overflow (argument ``r, lam, speed_ratio``).
    """
    r = nonnegative_scalar("r", r)
    alpha = finite_scalar("alpha", alpha)
    lam = nonnegative_scalar("lam", lam)
    speed_ratio = positive_scalar("speed_ratio", speed_ratio)
    try:
        sa = math.sin(alpha)
        k = (r * math.sin(2.0 * alpha)) ** 2
        a_ = (r * r - lam**2) * sa
        b_ = lam**2 * speed_ratio - r * sa**2
        c_ = k + 4.0 * (lam * sa) ** 2 - 4.0 * a_ * a_
        d_ = -8.0 * (a_ * b_ + sa * lam**2 * speed_ratio)
        e_ = k + 4.0 * lam**2 * speed_ratio**2 - 4.0 * b_ * b_
    except OverflowError:
        ok = False
    else:
        ok = all(math.isfinite(u) for u in (a_, b_, c_, d_, e_))
    if not ok:
        raise InputError(
            "r, lam, speed_ratio",
            f"r={r:g}, lam={lam:g}, speed_ratio={speed_ratio:g}",
            "values for which the coefficients are finite floats",
        )
    return a_, b_, c_, d_, e_


def _hemi_domain_parameters(
    *, a: float, c: float, z0: float, lam: float, v: float, vb: float, dt: float | None
) -> tuple[str, str]:
    """Names and values of the parameters a failure of the closed form at a state depends on.

    The closed form at height ``z`` depends on ``lam``, ``v/vb`` and the geometry ``a, c``; the
    height is ``z0`` at the start and, after a step (``dt`` given), follows the path
    ``z −= vb sin²α dt`` from ``z0``. Values in cm, cm/s and s, without units to keep the
    message short.
    """
    pairs: list[tuple[str, float]] = [
        ("lam", lam),
        ("z0", z0),
        ("v/vb", v / vb),
        ("a", a),
        ("c", c),
    ]
    if dt is not None:
        pairs += [("vb", vb), ("dt", dt)]
    names = ", ".join(name for name, _ in pairs)
    return names, ", ".join(f"{name}={value:g}" for name, value in pairs)


def _hemi_contact(
    r: float,
    z: float,
    *,
    a: float,
    c: float,
    lam: float,
    fn: float,
    rho: float,
    vb: float,
    d_sign: str = "B.2",
) -> tuple[HemiEllipsoidContact, float, float] | str:
    """The closed form at ``(r, z)``: (quantities, α [rad], β [rad]), or why it is undefined."""
    theta = math.atan((a * a / (c * c)) * z / r)
    alpha = math.pi / 2.0 - theta
    a_, b_, c_, d_, e_ = hemi_ellipsoid_coefficients(r, alpha, lam=lam, speed_ratio=rho)
    if d_sign == "C.2":  # App. C.2 as coded: D = +8(AB + λ² sin α)
        d_ = -d_
    disc = d_ * d_ - 4.0 * c_ * e_
    if c_ == 0.0:
        return "C = 0 in B.1 (no quadratic to solve)"
    if not disc >= 0.0:
        return f"negative discriminant D² − 4CE = {disc:.6g} in B.1 (no real β)"
    beta = math.atan((-d_ - math.sqrt(disc)) / (2.0 * c_))
    f_ = a_ * math.sin(beta) + b_ * math.cos(beta)
    if f_ == 0.0:
        return "F = A sin β + B cos β = 0 in eq. 3.14"
    ft = fn * r * math.sin(2.0 * alpha) / f_
    mn = fn * 2.0 * lam**2 * (rho * math.cos(beta) - math.sin(alpha) * math.sin(beta)) / f_
    vs = vb * math.sin(alpha) / math.cos(beta)
    if ft == 0.0:
        return "f_t = 0 (ω_n = v_s m_n / (λ² f_t) undefined)"
    wn = vs * mn / (lam**2 * ft)
    values = (ft, mn, vs, wn)
    if not all(math.isfinite(u) for u in values):
        return "non-finite f_t, m_n, v_s or ω_n"
    contact = HemiEllipsoidContact(
        alpha_deg=math.degrees(alpha), beta_deg=math.degrees(beta), ft=ft, mn=mn, vs=vs, wn=wn
    )
    return contact, alpha, beta


def hemi_ellipsoid_program(
    *,
    a: float = _HEMI_A,
    b: float = _HEMI_B,
    c: float = _HEMI_C,
    z0: float = _HEMI_Z0,
    lam: float = _HEMI_LAM,
    fn: float = _HEMI_FN,
    v: float = _HEMI_V,
    vb: float = _HEMI_VB,
    dt: float = 0.5,
    t_end: float = 7.5,
    z_stop: float = 1.0,
    max_steps: int = 100_000,
    d_sign: str = "B.2",
) -> HemiEllipsoidProgramResult:
    """Run App. C.2: a hemi-ellipsoid moved up at ``vb`` by three symmetric soft fingers.

    At each state: ``α = 90° − atan((b²/c²) z / r)`` (B.3), β from B.1–B.2 (root
    ``atan((−D − sqrt(D² − 4CE)) / (2C))`` as coded, ``D`` with eq. B.2's minus sign), f_t and
    m_n from eq. 3.14 (times ``fn``), ``v_s = v_b sin α / cos β`` (eq. 3.12) and
    ``ω_n = v_s m_n / (λ² f_t)`` (eq. 3.11). Explicit Euler: ``z −= v_b sin²α dt``,
    ``r = a sqrt(1 − z²/c²)``, the azimuth grows by ``v_s sin β dt / r``. The loop runs while
    ``z > z_stop`` (the program's ``while(z > 1)``) and ``t < t_end``; the last step may
    overshoot ``z_stop`` (below ``z = 0`` the formulas go on over the mirrored lower half of
    the ellipsoid, as the program's would) and, when ``dt`` does not divide ``t_end``,
    ``t_end``. The defaults reproduce Table 4.1 (to within 0.0006 cm, see the module notes).

    ``v / vb`` generalises eq. 3.12 (see :func:`hemi_ellipsoid_coefficients`); with
    ``v = vb`` and ``fn = 1`` this is exactly the printed B.2 / 3.13 / program. β does not
    depend on ``fn`` and the equations are homogeneous in it, so ``ft`` and ``mn`` are the
    printed ones (written for ``fn = 1``) times ``fn``.

    Units: the closed form mixes dimensions (docs/physics.md §5), so its result depends on the unit
    system: the thesis' cm give Table 4.1; the same inputs in metres give a different path
    (β from about −28° to −81°). Pass cm and seconds.

    Args:
        a: Semi-axis along X [cm], > 0.
        b: Semi-axis along Y [cm]; must equal ``a`` (the closed form needs a body of
            revolution).
        c: Semi-axis along Z (height) [cm], > 0.
        z0: Initial contact height [cm], 0 < z0 < c.
        lam: λ = m_n,max / (μ f_n) [cm], > 0.
        fn: Normal force f_n [force unit of the result's ``ft``], > 0.
        v: Fingertip speed along the local m axis, the program's ``v1`` [cm/s], > 0.
        vb: The object's upward speed v_b [cm/s], > 0 (the program's 0.5).
        dt: Euler step [s], > 0.
        t_end: Stop once ``t >= t_end`` [s], > 0.
        z_stop: Stop once ``z <= z_stop`` [cm], 0 <= z_stop < z0.
        max_steps: Most Euler steps allowed, an integer >= 1.
        d_sign: ``"B.2"``: ``D = −8(AB + λ² sin α)`` as printed in eq. B.2 (reproduces
            Table 4.1); ``"C.2"``: ``D = +8(...)`` as coded in App. C.2 (offered to show the
            erratum: X and Y then miss the table by more than 0.5 cm).

    Returns:
        The rows of the simulation (:class:`HemiEllipsoidProgramResult`).

    Raises:
        InputError: If a parameter is outside its range (the error names it).
        ClosedFormDomainError: If B.1 has no real root (``D² − 4CE < 0``) or ``C = 0`` (or f_t,
            ``F`` vanish) at a step: the argument names the parameters the closed form there
            depends on, ``"lam, z0, v/vb, a, c"`` at the initial state and
            ``"lam, z0, v/vb, a, c, vb, dt"`` after a step, and ``where`` gives step, t, z; if a
            step takes the contact off the ellipsoid, ``|z| >= c`` (argument ``dt``); or if
            ``max_steps`` is exceeded (argument ``max_steps``).
    """
    a = positive_scalar("a", a)
    b = finite_scalar("b", b)
    if b != a:
        raise InputError("b", b, f"b == a = {a:g} cm (the closed form needs a body of revolution)")
    c = positive_scalar("c", c)
    z0 = finite_scalar("z0", z0)
    if not 0.0 < z0 < c:
        raise InputError("z0", z0, f"0 < z0 < c = {c:g} cm")
    lam = positive_scalar("lam", lam)
    fn = positive_scalar("fn", fn)
    v = positive_scalar("v", v)
    vb = positive_scalar("vb", vb)
    dt = positive_scalar("dt", dt)
    t_end = positive_scalar("t_end", t_end)
    z_stop = finite_scalar("z_stop", z_stop)
    if not 0.0 <= z_stop < z0:
        raise InputError("z_stop", z_stop, f"0 <= z_stop < z0 = {z0:g} cm")
    max_steps = _step_count("max_steps", max_steps)
    if d_sign not in HEMI_D_SIGNS:
        raise UnknownNameError("d_sign", d_sign, HEMI_D_SIGNS)

    rho = v / vb
    kw: dict[str, Any] = {
        "a": a,
        "c": c,
        "lam": lam,
        "fn": fn,
        "rho": rho,
        "vb": vb,
        "d_sign": d_sign,
    }
    z = z0
    r = a * math.sqrt(1.0 - (z / c) ** 2)
    psi = 0.0
    pos: dict[str, list[float]] = {
        "t": [0.0],
        "x": [0.0],
        "y": [r],
        "z": [z],
        "r": [r],
        "psi": [0.0],
    }
    steps: list[HemiEllipsoidContact] = []
    k = 0
    while z > z_stop and k * dt < t_end - 1e-9 * dt:
        if k >= max_steps:
            raise ClosedFormDomainError(
                "max_steps",
                max_steps,
                "enough steps to reach z <= z_stop or t >= t_end",
                where=f"after {k} steps: t={k * dt:g} s, z={z:g} cm",
            )
        got = _hemi_contact(r, z, **kw)
        if isinstance(got, str):
            names, values = _hemi_domain_parameters(
                a=a, c=c, z0=z0, lam=lam, v=v, vb=vb, dt=dt if k > 0 else None
            )
            raise ClosedFormDomainError(
                names,
                values,
                "parameters for which B.1 has a real root (D² − 4CE >= 0, C != 0) at every step",
                where=f"step {k + 1}, at t={k * dt:g} s, z={z:g} cm: {got}",
            )
        contact, alpha, beta = got
        steps.append(contact)
        k += 1
        ds1 = vb * math.sin(alpha) * dt
        z -= ds1 * math.sin(alpha)
        if abs(z) >= c:
            raise ClosedFormDomainError(
                "dt",
                dt,
                "a step that keeps the contact on the ellipsoid (|z| < c)",
                where=f"step {k}, to t={k * dt:g} s: z={z:g} cm, c={c:g} cm",
            )
        r = a * math.sqrt(1.0 - (z / c) ** 2)
        ds2 = contact.vs * math.sin(beta) * dt
        psi += ds2 / r
        for name, val in zip(
            pos,
            (k * dt, r * math.sin(psi), r * math.cos(psi), z, r, math.degrees(psi)),
            strict=True,
        ):
            pos[name].append(val)

    final = _hemi_contact(r, z, **kw)
    final_contact = None if isinstance(final, str) else final[0]
    final_error = (
        f"final state t={k * dt:g} s, z={z:g} cm: {final}" if isinstance(final, str) else None
    )

    def step_array(name: str) -> _FloatArray:
        return _frozen([getattr(s, name) for s in steps])

    return HemiEllipsoidProgramResult(
        t=_frozen(pos["t"]),
        x=_frozen(pos["x"]),
        y=_frozen(pos["y"]),
        z=_frozen(pos["z"]),
        r=_frozen(pos["r"]),
        psi_deg=_frozen(pos["psi"]),
        alpha_deg=step_array("alpha_deg"),
        beta_deg=step_array("beta_deg"),
        ft=step_array("ft"),
        mn=step_array("mn"),
        vs=step_array("vs"),
        wn=step_array("wn"),
        final_contact=final_contact,
        final_contact_error=final_error,
        n_steps=k,
        a=a,
        b=b,
        c=c,
        z0=z0,
        lam=lam,
        fn=fn,
        v=v,
        vb=vb,
        dt=dt,
        t_end=t_end,
        z_stop=z_stop,
        max_steps=max_steps,
        d_sign=d_sign,
    )


def compare_with_table_4_1(result: HemiEllipsoidProgramResult) -> _FloatArray:
    """Differences computed − printed of Table 4.1's X, Y, Z [cm], rows matched by t.

    Args:
        result: A run of :func:`hemi_ellipsoid_program` whose times include every t of
            :data:`TABLE_4_1` (0, 0.5, …, 7.5 s; matched to within 1e-9 s).

    Returns:
        Array of shape ``(16, 3)``: row ``i`` is ``(x − X_i, y − Y_i, z − Z_i)`` at the t of
        Table 4.1's row ``i``.

    Raises:
        InputError: If ``result`` is not a :class:`HemiEllipsoidProgramResult` or lacks one of
            the table's times.
    """
    if not isinstance(result, HemiEllipsoidProgramResult):
        raise InputError("result", type(result).__name__, "a HemiEllipsoidProgramResult")
    table = np.array(TABLE_4_1, dtype=float)
    out = np.empty((table.shape[0], 3))
    for i, (t, x, y, z) in enumerate(table):
        hits = np.flatnonzero(np.abs(result.t - t) <= 1e-9)
        if hits.size == 0:
            raise InputError(
                "result",
                f"run with t in [0, {result.t[-1]:g}] s, dt={result.dt:g} s",
                f"a run whose times include t = {t:g} s (every t of Table 4.1)",
            )
        j = int(hits[0])
        out[i] = (result.x[j] - x, result.y[j] - y, result.z[j] - z)
    return out
