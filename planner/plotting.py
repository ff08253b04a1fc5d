"""Figures of a planar trajectory: the thesis' Fig. 2.5, 4.1 and 4.2 regenerated, the
contacts' wrenches on their limit surfaces, and an animation of the motion; the same for a
plan (:func:`plot_plan`, :func:`animate_plan`).

Every function draws on a given matplotlib ``Axes`` (or makes a figure) and returns the
figure; :func:`save_figure` writes it atomically. Nothing is shown on screen.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from numpy.typing import NDArray

from .exceptions import InputError
from .io import atomic_write_bytes
from .plan import Plan
from .progress import step
from .shapes import PlanarShape
from .spatial import SpatialTrajectory
from .spatial_plan import SpatialPlan
from .trajectory import PlanarTrajectory

__all__ = [
    "FIGURES",
    "WHY_APART",
    "animate_plan",
    "animate_planar",
    "make_figure",
    "plot_fingertip_paths",
    "plot_hemi_ellipsoid",
    "plot_hemi_limit_surface",
    "plot_hemi_path",
    "plot_hemi_rates",
    "plot_hemi_sliding_angle",
    "plot_limit_surfaces",
    "plot_plan",
    "plot_rate",
    "plot_rb_nrb",
    "plot_summary",
    "save_figure",
]

MM = 1e3  # figures in mm


def _check(name: str, value: Any, kinds: type | tuple[type, ...], what: str) -> None:
    """Refuse an argument that is not one of ``kinds`` (``what``: their names for the user)."""
    if not isinstance(value, kinds):
        raise InputError(name, type(value).__name__, what)


def _count(name: str, value: Any, most: int) -> int:
    """A whole number in ``[1, most]`` (a number of outlines, frames, frames per second)."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, np.integer))
        or not 1 <= value <= most
    ):
        raise InputError(name, value, f"an integer from 1 to {most}")
    return int(value)


def _file(path: Any, suffixes: tuple[str, ...]) -> Path:
    """An output path ending in one of ``suffixes`` (``.gif``, ...)."""
    if not isinstance(path, (str, os.PathLike)) or Path(path).suffix.lower() not in suffixes:
        shown = path if isinstance(path, (str, os.PathLike)) else type(path).__name__
        raise InputError("path", str(shown), "a " + " or ".join(suffixes) + " file")
    return Path(path)


def _object_outline(
    tr: PlanarTrajectory | Plan, k: int, shape: PlanarShape | None = None
) -> NDArray[np.float64] | None:
    """The object's outline in the world at sample ``k`` [m], closed (first = last).

    From ``shape`` where given, else the shape the problem records (a grasp's,
    :mod:`planner.shapes`), else the rectangle of the ``width`` and ``height`` its parameters
    record (the card's); ``None`` where nothing says what the object is: no outline rather
    than a wrong one.
    """
    corners = _outline_in_body(tr, shape)
    if corners is None:
        return None
    return _placed(corners, tr.pose[k])


def _outline_in_body(
    tr: PlanarTrajectory | Plan, shape: PlanarShape | None
) -> NDArray[np.float64] | None:
    """The object's outline in its own frame [m] (see :func:`_object_outline`)."""
    if shape is not None:
        return np.asarray(shape.outline(), dtype=float)
    recorded = tr.problem.get("shape")
    if isinstance(recorded, dict):
        from .grasp_file import shape_from_dict

        return np.asarray(shape_from_dict(recorded).outline(), dtype=float)
    params = tr.problem.get("parameters")
    if isinstance(params, dict) and "width" in params and "height" in params:
        hx, hy = float(params["width"]) / 2, float(params["height"]) / 2
        return np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy], [hx, hy]])
    return None


def _placed(points: NDArray[np.float64], pose: Any) -> NDArray[np.float64]:
    """Object-frame ``points`` ``(m, 2)`` [m] in the world at ``pose`` ``(x, y, θ)``."""
    x, y, th = (float(v) for v in pose)
    c, s = np.cos(th), np.sin(th)
    return np.asarray(points @ np.array([[c, s], [-s, c]]) + [x, y])


def _ellipse(ax: Any, force: float, moment: float, **style: Any) -> None:
    """Draw the elliptic limit surface with semi-axes ``force`` and ``moment`` on ``ax``: its
    half with ``|f_t| >= 0``, the only half a wrench plotted as ``(|f_t|, m_n)`` reaches."""
    a = np.linspace(-np.pi / 2, np.pi / 2, 101)
    ax.plot(force * np.cos(a), moment * np.sin(a), **style)


def _same_as(curves: list[NDArray[np.float64]], i: int) -> int | None:
    """The first earlier curve that ``curves[i]`` coincides with (its index), or ``None``.

    Symmetric grasps (the card's two fingers) give contacts the same wrenches and fingers
    the same speeds: the later curve is drawn over the earlier one and must say so.
    """
    for j in range(i):
        if curves[j].shape == curves[i].shape and np.allclose(
            curves[j], curves[i], rtol=1e-6, atol=1e-12
        ):
            return j
    return None


def _layered(i: int, n: int) -> dict[str, Any]:
    """Marker and line style of curve ``i`` of ``n`` drawn over each other: earlier curves
    wider, with larger hollow markers, later ones on top, so that where two coincide both
    show (a ring around a dot, a wide line under a narrow one)."""
    behind = n - 1 - i
    return {
        "marker": "osD^v<>p"[i % 8],
        "ms": 3.5 + 3.0 * behind,
        "mfc": "none" if behind else None,
        "mew": 1.5,
        "lw": 1.2 + 1.5 * behind,
        "zorder": 2 + 0.1 * i,
    }


def _axes(ax: Any) -> tuple[Figure, Any]:
    if ax is not None:
        _check("ax", ax, Axes, "a matplotlib Axes, or None for a new figure")
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 5))
        return fig, ax
    return ax.figure, ax


def plot_fingertip_paths(
    tr: PlanarTrajectory | Plan,
    ax: Any = None,
    n_outlines: int = 5,
    *,
    shape: PlanarShape | None = None,
) -> Figure:
    """Fig. 2.5: fingertip paths in the world [mm] with the object's outline at a few instants
    (of a trajectory, or at a few knots of a plan); a plan's goal dashed in red.

    Args:
        tr: A planar trajectory or plan.
        ax: Axes to draw on (default: a new figure).
        n_outlines: How many outlines, evenly spread in time.
        shape: The object's outline (:mod:`planner.shapes`) where ``tr`` does not record it
            (a grasp's trajectory and the card's do); without either none is drawn.
    """
    _check("tr", tr, (PlanarTrajectory, Plan), "a PlanarTrajectory or a planar Plan")
    n_outlines = _count("n_outlines", n_outlines, 1000)
    if shape is not None:
        _check("shape", shape, PlanarShape, "a planner.shapes outline (Rectangle, Disc, ...)")
    fig, ax = _axes(ax)
    xw = tr.contacts_world() * MM
    body = _outline_in_body(tr, shape)
    if body is not None:
        instants = np.unique(np.linspace(0, len(tr.t) - 1, n_outlines).astype(int))
        for j, k in enumerate(instants):
            outline = Polygon(
                _placed(body, tr.pose[k]) * MM,
                closed=True,
                fill=False,
                ec="0.6",
                lw=0.8,
                gid="object-outline",
                label="object (start to end)" if j == 0 else "_object",
            )
            ax.add_patch(outline)
    for i in range(xw.shape[1]):
        ax.plot(xw[:, i, 0], xw[:, i, 1], lw=2, label=f"fingertip {i + 1}")
        ax.plot(*xw[0, i], "o", color="k", ms=4, label="start" if i == 0 else "_start")
    turned = np.degrees(tr.pose[-1, 2] - tr.pose[0, 2])
    title = f"Fingertip trajectories (turned {turned:+.2f}°, counter-clockwise positive)"
    if isinstance(tr, Plan) and "theta" in tr.goal:
        title = title[:-1] + f", goal {np.degrees(abs(tr.goal['theta'] - tr.pose[0, 2])):.2f}°)"
        _goal(ax, tr, body)
    if body is None:
        ax.text(
            0.02,
            0.02,
            "the object's outline is not recorded: pass shape=",
            transform=ax.transAxes,
            fontsize=7,
            color="0.4",
        )
    ax.set_aspect("equal", adjustable="datalim")  # widen the narrow range, not squash
    ax.set_xlabel("X [mm]")
    ax.set_ylabel("Y [mm]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=7)
    return fig


def _goal(ax: Any, plan: Plan, body: NDArray[np.float64] | None) -> None:
    """A plan's goal on ``ax`` [mm]: the object's outline at the goal's rotation (and
    position, else the plan's last one), dashed red, and the goal's contacts (crosses)."""
    theta = float(plan.goal["theta"])
    position = plan.goal.get("position")
    centre = plan.pose[-1, :2] if position is None else np.asarray(position, dtype=float)
    pose = (centre[0], centre[1], theta)
    label = f"goal: θ = {np.degrees(theta):.1f}°"
    if body is not None:
        ax.add_patch(
            Polygon(
                _placed(body, pose) * MM,
                closed=True,
                fill=False,
                ec="tab:red",
                ls="--",
                lw=1.3,
                gid="goal",
                label=label,
                zorder=3,
            )
        )
        label = "goal contacts"
    contacts = plan.goal.get("contacts")
    if contacts is not None:
        world = _placed(np.asarray(contacts, dtype=float).reshape(-1, 2), pose) * MM
        ax.plot(world[:, 0], world[:, 1], "X", color="tab:red", ms=8, gid="goal", label=label)
    elif body is None:
        ax.plot(*(centre * MM), "X", color="tab:red", ms=8, gid="goal", label=label)


def plot_rate(tr: PlanarTrajectory, ax: Any = None) -> Figure:
    """Fig. 4.1: the object's angular speed ``|ω|`` against time."""
    _check("tr", tr, PlanarTrajectory, "a PlanarTrajectory")
    fig, ax = _axes(ax)
    ax.plot(tr.t, np.abs(tr.object_twist[:, 2]), lw=2)
    ax.set_xlabel("τ [s]")
    ax.set_ylabel("|ω| [rad/s]")
    ax.set_title("Angular speed of the object")
    ax.grid(alpha=0.3)
    return fig


def plot_rb_nrb(tr: PlanarTrajectory, ax: Any = None) -> Figure:
    """Fig. 4.2: each finger's weighted norms of its RB and NRB velocity components, and the
    RB fraction of all the fingers' motion."""
    _check("tr", tr, PlanarTrajectory, "a PlanarTrajectory")
    fig, ax = _axes(ax)
    _rb_nrb_panel(ax, tr.t, tr.decomposition())
    return fig


def _rb_nrb_panel(ax: Any, t: NDArray[np.float64], d: Any) -> None:
    """Each finger's RB (solid) and NRB (dotted) weighted norms [mm/s], and the RB fraction
    of all the fingers' motion (dashed, twin axis) against ``t`` [s], from the
    :class:`~planner.decomposition.Decomposition` ``d`` at those times; one legend for both
    axes (on the twin, which is drawn over the panel)."""
    n = d.rigid.shape[-1] // 3
    rb = d.rigid.reshape(len(t), n, 3)
    nrb = d.nonrigid.reshape(len(t), n, 3)
    w = np.diagonal(d.weights, axis1=-2, axis2=-1).reshape(len(t), n, 3)
    norms = {
        "RB": [np.sqrt(np.sum(w[:, i] * rb[:, i] ** 2, 1)) * MM for i in range(n)],
        "NRB": [np.sqrt(np.sum(w[:, i] * nrb[:, i] ** 2, 1)) * MM for i in range(n)],
    }
    for part, ls in (("RB", "-"), ("NRB", ":")):
        curves = norms[part]
        for i in range(n):
            same = _same_as(curves, i)
            label = f"{part}, finger {i + 1}"
            if same is not None:
                label += f" (same as finger {same + 1})"
            ax.plot(
                t,
                curves[i],
                ls=ls,
                color=f"C{i}",
                lw=_layered(i, n)["lw"] + 0.5,
                zorder=_layered(i, n)["zorder"],
                label=label,
            )
    ax.set_xlabel("τ [s]")
    ax.set_ylabel("weighted norm [mm/s]")
    twin = ax.twinx()
    twin.plot(t, d.rb_fraction(), "k--", lw=1, label="RB fraction, all fingers (right axis)")
    twin.set_ylabel("RB fraction |v_rb|²/|v|² [-]")
    twin.set_ylim(0, 1)
    # "best" places a legend clear of its own axes' lines only: the norms, copied onto the
    # twin's scale (invisible), count too.
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi)
    handles = ax.get_lines() + twin.get_lines()
    for line in ax.get_lines():
        y = (np.asarray(line.get_ydata(), dtype=float) - lo) / (hi - lo)
        twin.plot(line.get_xdata(), y, alpha=0.0, label="_placement")
    twin.legend(handles, [h.get_label() for h in handles], loc="best", fontsize=7)
    ax.set_title("RB and NRB components of the fingertip velocity")


def plot_limit_surfaces(tr: PlanarTrajectory, ax: Any = None) -> Figure:
    """Each contact's wrench along the motion on its (elliptic) limit surface."""
    _check("tr", tr, PlanarTrajectory, "a PlanarTrajectory")
    fig, ax = _axes(ax)
    w = tr.wrenches
    force = np.broadcast_to(tr.mu * tr.fn, w.shape[:2])
    _limit_surface_panel(ax, np.hypot(w[..., 0], w[..., 1]), w[..., 2], force, tr.lam)
    return fig


def _normalised_wrench(
    ft: NDArray[np.float64], mn: NDArray[np.float64], force: NDArray[np.float64], lam: Any
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(|f_t|/F, m_n/(λF))`` [-]: a wrench on its limit surface lies on the unit circle.

    Args:
        ft, mn: Tangential force [N] and moment [N·m], ``(..., n)``.
        force: ``F = μ f_n`` [N], broadcastable to ``ft``.
        lam: ``(n,)`` λ [m] (a hard finger, λ = 0, transmits no moment: 0 there).
    """
    scale = force * np.asarray(lam, dtype=float)
    m = np.divide(mn, scale, out=np.zeros(np.shape(mn)), where=scale > 0)
    # A frictionless contact (F = 0) transmits nothing: 0, not 0/0.
    f = np.broadcast_to(np.asarray(force, dtype=float), np.shape(ft))
    return np.divide(ft, f, out=np.zeros(np.shape(ft)), where=f > 0), m


def _limit_surface_panel(
    ax: Any,
    ft: NDArray[np.float64],
    mn: NDArray[np.float64],
    force: NDArray[np.float64],
    lam: NDArray[np.float64],
) -> None:
    """Contact ``i``'s wrenches ``(ft[:, i]`` [N], ``mn[:, i]`` [N·m]) on its limit surface.

    With ``F = μ f_n`` [N] (``force``, one per sample and contact) constant along the motion,
    in N and N·mm on the ellipse of semi-axes ``(F, λF)``; with planned normal forces that
    change, normalised (:func:`_normalised_wrench`) on the unit circle.
    """
    constant = bool(np.allclose(force, force[:1]))
    x, y = (ft, mn * MM) if constant else _normalised_wrench(ft, mn, force, lam)
    n = ft.shape[1]
    curves = [np.stack([x[:, i], y[:, i]], -1) for i in range(n)]
    for i in range(n):
        same = _same_as(curves, i)
        label = f"contact {i + 1}" + ("" if same is None else f" (same as contact {same + 1})")
        style = _layered(i, n)
        line = ax.plot(x[:, i], y[:, i], "-", color=f"C{i}", label=label, **style)[0]
        F = force[0, i] if constant else 1.0
        M = F * lam[i] * MM if constant else 1.0
        _ellipse(
            ax,
            F,
            M,
            color=line.get_color(),
            lw=0.8 + 0.8 * (n - 1 - i),
            ls=("-", "--", ":", "-.")[i % 4],
            alpha=0.6,
            zorder=style["zorder"] - 1,
        )
    ax.set_xlim(left=0.0, right=1.08 * max(float(np.max(force[0])) if constant else 1.0, 1e-12))
    ax.set_xlabel("|f_t| [N]" if constant else "|f_t| / μf_n [-]")
    ax.set_ylabel("m_n [N·mm]" if constant else "m_n / (λμf_n) [-]")
    ax.set_title("Contact wrenches on their limit surfaces")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)


def plot_summary(tr: PlanarTrajectory, *, shape: PlanarShape | None = None) -> Figure:
    """The four panels above in one figure (``shape``: as :func:`plot_fingertip_paths`)."""
    _check("tr", tr, PlanarTrajectory, "a PlanarTrajectory")
    fig, axes = plt.subplots(2, 2, figsize=(11, 9))
    plot_fingertip_paths(tr, axes[0, 0], shape=shape)
    plot_rate(tr, axes[0, 1])
    plot_rb_nrb(tr, axes[1, 0])
    plot_limit_surfaces(tr, axes[1, 1])
    fig.tight_layout()
    return fig


def save_figure(fig: Figure, path: str | Path, **kwargs: Any) -> Path:
    """Save ``fig`` atomically (format from the suffix: .png, .pdf, .svg) and close it."""
    _check("fig", fig, Figure, "a matplotlib Figure")
    suffix = _file(path, (".png", ".pdf", ".svg")).suffix.lower().lstrip(".")
    buffer = io.BytesIO()
    fig.savefig(buffer, format=suffix, dpi=kwargs.pop("dpi", 120), **kwargs)
    plt.close(fig)
    return atomic_write_bytes(path, buffer.getvalue())


def plot_plan(plan: Plan) -> Figure:
    """A plan in three panels: the card at a few knots with the fingertip paths in the world,
    each finger's wrench on its limit surface over the intervals, and the RB/NRB split of the
    fingertip motion (finger 1's norms and the RB fraction) at each interval's start."""
    _check("plan", plan, Plan, "a planar Plan")
    fig, axes = plt.subplots(1, 3, figsize=(16, 5))
    plot_fingertip_paths(plan, axes[0])
    force = plan.mu * plan.normal_force
    _limit_surface_panel(axes[1], np.linalg.norm(plan.force, axis=-1), plan.moment, force, plan.lam)
    _rb_nrb_panel(axes[2], plan.t[:-1], plan.decomposition())
    fig.tight_layout()
    return fig


def animate_planar(
    tr: PlanarTrajectory,
    path: str | Path,
    *,
    frames: int = 60,
    fps: int = 15,
    shape: PlanarShape | None = None,
) -> Path:
    """GIF of the object turning under the fingers, with each contact's limit-surface state.

    Left: the object and fingertips (paths so far); right: the current wrench of each
    contact on its limit surface. ``shape``: as :func:`plot_fingertip_paths`.
    """
    _check("tr", tr, PlanarTrajectory, "a PlanarTrajectory")
    if shape is not None:
        _check("shape", shape, PlanarShape, "a planner.shapes outline (Rectangle, Disc, ...)")
    w = tr.wrenches
    surface = _normalised_wrench(np.hypot(w[..., 0], w[..., 1]), w[..., 2], tr.mu * tr.fn, tr.lam)
    return _animate(tr, np.stack(surface, -1), path, frames=frames, fps=fps, shape=shape)


def animate_plan(plan: Plan, path: str | Path, *, frames: int = 60, fps: int = 15) -> Path:
    """GIF of a plan, as :func:`animate_planar`: the card at the knots, and each finger's
    wrench on its limit surface over the interval that starts there (the last knot shows the
    last interval's)."""
    _check("plan", plan, Plan, "a planar Plan")
    ft = np.linalg.norm(plan.force, axis=-1)
    surface = _normalised_wrench(ft, plan.moment, plan.mu * plan.normal_force, plan.lam)
    held = np.stack(surface, -1)
    return _animate(plan, np.concatenate([held, held[-1:]]), path, frames=frames, fps=fps)


def _animate(
    tr: PlanarTrajectory | Plan,
    surface: NDArray[np.float64],
    path: str | Path,
    *,
    frames: int,
    fps: int,
    shape: PlanarShape | None = None,
) -> Path:
    """Write the GIF of ``tr``'s samples; ``surface`` ``(K, n, 2)`` is each contact's wrench
    on its limit surface at each sample, normalised (:func:`_normalised_wrench`)."""
    _file(path, (".gif",))
    frames, fps = _count("frames", frames, 10_000), _count("fps", fps, 1000)
    fig, draw, idx = _animation_figure(tr, surface, frames=frames, shape=shape)
    return _write_gif(fig, draw, idx, path, fps)


def _animation_figure(
    tr: PlanarTrajectory | Plan,
    surface: NDArray[np.float64],
    *,
    frames: int,
    shape: PlanarShape | None = None,
) -> tuple[Figure, Callable[[int], list[Any]], NDArray[np.int_]]:
    """The animation's figure at its first frame, the function that draws sample ``k`` on
    it, and the ``frames`` samples the GIF shows."""
    xw = tr.contacts_world() * MM
    n = xw.shape[1]
    idx = np.unique(np.linspace(0, len(tr.t) - 1, frames).astype(int))
    fig, (ax, ls) = plt.subplots(1, 2, figsize=(8.4, 4.4), gridspec_kw={"width_ratios": [1.7, 1]})
    body = _outline_in_body(tr, shape)
    # Limits that hold every frame: the paths and the outline turned to each sample's pose.
    extent = [xw.reshape(-1, 2)]
    if body is not None:
        extent += [_placed(body, tr.pose[k]) * MM for k in idx]
    points = np.concatenate(extent)
    centre = 0.5 * (points.max(0) + points.min(0))
    half = 0.55 * float(np.max(points.max(0) - points.min(0)))
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_aspect("equal")
    ax.set_xlabel("X [mm]")
    ax.set_ylabel("Y [mm]")
    (outline,) = ax.plot([], [], "k-", lw=1.5)
    paths = [ax.plot([], [], lw=1.5, color=f"C{i}")[0] for i in range(n)]
    tips = [ax.plot([], [], "o", color=p.get_color(), ms=8)[0] for p in paths]
    title = ax.set_title("")
    marks = []
    for i in range(n):
        style = _layered(i, n)
        _ellipse(ls, 1.0, 1.0, color=f"C{i}", lw=0.8, alpha=0.5, ls=("-", "--", ":", "-.")[i % 4])
        style["ms"] += 4.0
        style.pop("lw")
        marks.append(
            ls.plot([], [], ls="none", color=f"C{i}", label=f"contact {i + 1}", **style)[0]
        )
    ls.set_xlim(0.0, 1.1)
    ls.set_ylim(-1.1, 1.1)
    ls.set_aspect("equal")
    ls.set_xlabel("|f_t| / μf_n [-]")
    ls.set_ylabel("m_n / (λμf_n) [-]")
    ls.set_title("Limit-surface state")
    ls.legend(fontsize=7, loc="lower left")
    turned = np.degrees(tr.pose[:, 2] - tr.pose[0, 2])
    goal = ""
    if isinstance(tr, Plan) and "theta" in tr.goal:
        _goal(ax, tr, body)
        goal = f" (goal {np.degrees(abs(tr.goal['theta'] - tr.pose[0, 2])):.1f}°, red)"

    def draw(k: int) -> list[Any]:
        if body is not None:
            o = _placed(body, tr.pose[k]) * MM
            outline.set_data(o[:, 0], o[:, 1])
        for i in range(n):
            paths[i].set_data(xw[: k + 1, i, 0], xw[: k + 1, i, 1])
            tips[i].set_data([xw[k, i, 0]], [xw[k, i, 1]])
            marks[i].set_data([surface[k, i, 0]], [surface[k, i, 1]])
        title.set_text(f"t = {tr.t[k]:.2f} s, turned {turned[k]:+.1f}°{goal}")
        return [outline, *paths, *tips, *marks, title]

    draw(int(idx[0]))
    fig.tight_layout()  # the panels' labels clear of each other
    return fig, draw, idx


def _write_gif(fig: Figure, draw: Any, frames: Any, path: str | Path, fps: int) -> Path:
    """Render ``draw`` over ``frames`` to a GIF in scratch space, then write it atomically."""
    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    with tempfile.TemporaryDirectory() as tmp:
        scratch = Path(tmp) / "animation.gif"
        anim.save(
            str(scratch),
            writer=PillowWriter(fps=fps),
            progress_callback=lambda done, total: step("rendering frames", done + 1, total),
        )
        plt.close(fig)
        return atomic_write_bytes(path, scratch.read_bytes())


def animate_spatial_plan(plan: Any, path: str | Path, *, frames: int = 40, fps: int = 10) -> Path:
    """A GIF of a hemi-ellipsoid plan: the object turning under the fingertips, seen from
    above, and the contacts' heights on the surface.

    Raises:
        InputError: If ``path`` is not a ``.gif`` file.
    """
    _check("plan", plan, SpatialPlan, "a SpatialPlan")
    _file(path, (".gif",))
    frames, fps = _count("frames", frames, 10_000), _count("fps", fps, 1000)
    problem, _ = plan.problem_and_setup()
    xw = plan.contacts_world() * MM
    n = xw.shape[1]
    idx = np.unique(np.linspace(0, plan.knots, frames).astype(int))
    fig, (top, side) = plt.subplots(1, 2, figsize=(9, 4.2))
    lim = 1.2 * max(problem.a, problem.b) * MM
    top.set_xlim(-lim, lim)
    top.set_ylim(-lim, lim)
    top.set_aspect("equal")
    top.set_xlabel("X [mm]")
    top.set_ylabel("Y [mm]")
    (outline,) = top.plot([], [], "k-", lw=1.5)
    (marker,) = top.plot([], [], "k--", lw=0.8)  # the object's own +y axis: its turn
    paths = [top.plot([], [], lw=1.5)[0] for _ in range(n)]
    tips = [top.plot([], [], "o", color=p.get_color(), ms=8)[0] for p in paths]
    for i in range(n):
        side.plot(plan.t, plan.heights[:, i] * 100, color=paths[i].get_color(), lw=1.5)
    cursor = side.axvline(0.0, color="k", lw=0.8)
    side.set_xlabel("t [s]")
    side.set_ylabel("contact height z [cm]")
    side.set_title("Contacts on the surface")
    title = top.set_title("")
    angle = np.linspace(0.0, 2 * np.pi, 121)
    ex, ey = problem.a * np.sin(angle) * MM, problem.b * np.cos(angle) * MM

    def draw(k: int) -> list[Any]:
        c, s = np.cos(plan.pose[k, 2]), np.sin(plan.pose[k, 2])
        x0, y0 = plan.pose[k, :2] * MM
        outline.set_data(c * ex - s * ey + x0, s * ex + c * ey + y0)
        marker.set_data([x0, x0 - s * problem.b * MM], [y0, y0 + c * problem.b * MM])
        for i in range(n):
            paths[i].set_data(xw[: k + 1, i, 0], xw[: k + 1, i, 1])
            tips[i].set_data([xw[k, i, 0]], [xw[k, i, 1]])
        cursor.set_xdata([plan.t[k], plan.t[k]])
        title.set_text(f"t = {plan.t[k]:.2f} s, turned {np.degrees(plan.pose[k, 2]):+.1f}°")
        return [outline, marker, *paths, *tips, cursor, title]

    draw(int(idx[0]))
    fig.tight_layout()  # the panels' labels clear of each other
    return _write_gif(fig, draw, idx, path, fps)


def plot_hemi_path(tr: Any, thesis: Any = None, ax: Any = None) -> Figure:
    """Table 4.1 as a figure: finger 1's contact on the object [cm] against time.

    Args:
        tr: A :class:`planner.spatial.SpatialTrajectory`.
        thesis: A :class:`planner.thesis.HemiEllipsoidProgramResult` (cm) to draw beside it.
        ax: Axes to draw on (default: a new figure).
    """
    _check("tr", tr, SpatialTrajectory, "a SpatialTrajectory")
    _thesis(thesis)
    fig, ax = _axes(ax)
    pts = tr.contact_points()[:, 0] * 100  # cm, as the thesis
    for j, name in enumerate("XYZ"):
        line = ax.plot(tr.t, pts[:, j], lw=2, label=f"{name}, general model")[0]
        if thesis is not None:
            ax.plot(
                thesis.t,
                [thesis.x, thesis.y, thesis.z][j],
                "o--",
                ms=3,
                color=line.get_color(),
                label=f"{name}, thesis (Table 4.1)",
            )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("contact 1 on the object [cm]")
    ax.set_title("Fingertip trajectory on the object")
    ax.legend(fontsize=7, ncol=2)
    return fig


WHY_APART = {
    "4.3": "Apart: the thesis' eq. 3.9–3.15 fold the speeds and unit-dependent constants in "
    "(docs/physics.md §5)",
    "4.4": "β is from l, the model's angle from the horizontal; eq. 3.9–3.15 are "
    "unit-dependent (docs/physics.md §5)",
}
"""Why Fig. 4.3 and 4.4 show the general model and the thesis' closed form apart, as
``benchmarks/results/hemi_comparison.md`` documents it: the thesis' eq. 3.9–3.15 are not
the physics of a well-posed problem (they mix dimensions, so the closed form depends on its
units, cm, and fold the speeds and unit-dependent constants in; docs/physics.md §5), and its β is
measured from the contact's ``l`` axis where the model's angle is above the horizontal."""


def _why_apart(ax: Any, caption: str) -> None:
    """``caption`` in one line under ``ax``'s x label."""
    ax.annotate(
        caption,
        xy=(0.5, 0.0),
        xycoords=ax.xaxis.label,  # just below the x label, wherever the layout puts it
        xytext=(0, -3),
        textcoords="offset points",
        ha="center",
        va="top",
        fontsize=7,
        color="0.3",
        gid="why-apart",
    )


def _laid_out(fig: Figure, ax: Any, given: bool) -> Figure:
    """``fig``, laid out where it is this plot's own (not a panel of a caller's figure)."""
    if not given:
        fig.tight_layout()
    return fig


def plot_hemi_rates(tr: Any, thesis: Any = None, ax: Any = None) -> Figure:
    """Fig. 4.3: the object's ω_z and contact 1's spin slip ω_n; the thesis' ω_n beside,
    captioned with why the two differ (:data:`WHY_APART`)."""
    _check("tr", tr, SpatialTrajectory, "a SpatialTrajectory")
    _thesis(thesis)
    given = ax is not None
    fig, ax = _axes(ax)
    ax.plot(tr.t, tr.object_twist[:, 5], lw=2, label="object ω_z, general model")
    ax.plot(tr.t, tr.slips[:, 0, 2], lw=2, label="contact spin slip ω_n, general model")
    if thesis is not None:
        ax.plot(thesis.t[:-1], thesis.wn, "o--", ms=3, label="ω_n, thesis closed form")
        _why_apart(ax, WHY_APART["4.3"])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("rotation rate [rad/s]")
    ax.set_title("Rotation rates (Fig. 4.3)")
    ax.legend(fontsize=7)
    return _laid_out(fig, ax, given)


def plot_hemi_sliding_angle(tr: Any, thesis: Any = None, ax: Any = None) -> Figure:
    """Fig. 4.4: elevation of contact 1's friction force above the horizontal tangent; the
    thesis' β beside, captioned with why the two differ (:data:`WHY_APART`)."""
    _check("tr", tr, SpatialTrajectory, "a SpatialTrajectory")
    _thesis(thesis)
    given = ax is not None
    fig, ax = _axes(ax)
    f = tr.wrenches[:, 0]
    ax.plot(
        tr.t,
        np.degrees(np.arctan2(np.abs(f[:, 1]), np.abs(f[:, 0]))),
        lw=2,
        label="friction force above the horizontal, general model",
    )
    if thesis is not None:
        ax.plot(thesis.t[:-1], thesis.beta_deg, "o--", ms=3, label="β, thesis closed form")
        _why_apart(ax, WHY_APART["4.4"])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("sliding angle [°]")
    ax.set_title("Sliding angle (Fig. 4.4)")
    ax.legend(fontsize=7)
    return _laid_out(fig, ax, given)


def plot_hemi_limit_surface(tr: Any, ax: Any = None) -> Figure:
    """Contact 1's wrench along the motion on its limit surface."""
    _check("tr", tr, SpatialTrajectory, "a SpatialTrajectory")
    fig, ax = _axes(ax)
    f = tr.wrenches[:, 0]
    p = tr.parameters
    F = p["setup"]["mu"] * p["problem"]["fn"]
    lam = p["problem"]["lam"]
    _ellipse(ax, F, F * lam * MM, color="0.6", lw=0.8, label="limit surface")
    ax.plot(np.hypot(f[:, 0], f[:, 1]), f[:, 2] * MM, "o-", ms=3, label="contact 1")
    ax.set_xlim(0.0, 1.08 * F)
    ax.legend(fontsize=8)
    ax.set_xlabel("|f_t| [N]")
    ax.set_ylabel("m_n [N·mm]")
    ax.set_title("Contact wrench on its limit surface")
    ax.grid(alpha=0.3)
    return fig


def plot_hemi_ellipsoid(tr: Any, thesis: Any = None) -> Figure:
    """The four hemi-ellipsoid panels above in one figure (general model beside the thesis)."""
    _check("tr", tr, SpatialTrajectory, "a SpatialTrajectory")
    _thesis(thesis)
    fig, axes = plt.subplots(2, 2, figsize=(11, 9))
    plot_hemi_path(tr, thesis, axes[0, 0])
    plot_hemi_rates(tr, thesis, axes[0, 1])
    plot_hemi_sliding_angle(tr, thesis, axes[1, 0])
    plot_hemi_limit_surface(tr, axes[1, 1])
    fig.tight_layout()
    return fig


FIGURES = {
    "2.5": "fingertip trajectories and the card (converged card)",
    "4.1": "angular speed of the card against time",
    "4.2": "RB and NRB components of the fingertip velocity",
    "4.3": "hemi-ellipsoid rotation rates, general model beside the thesis",
    "4.4": "hemi-ellipsoid sliding angle, general model beside the thesis",
    "table-4.1": "hemi-ellipsoid contact path, general model beside Table 4.1",
    "card-limit-surfaces": "the card's contact wrenches on their limit surfaces",
    "hemi-limit-surface": "the hemi-ellipsoid's contact wrench on its limit surface",
    "card-summary": "Fig. 2.5, 4.1, 4.2 and the limit surfaces in one figure",
    "hemi-summary": "Fig. 4.3, 4.4, Table 4.1 and the limit surface in one figure",
}
"""Figures :func:`make_figure` regenerates, by name."""


def plot_spatial_plan(plan: Any) -> Figure:
    """A hemi-ellipsoid plan (:class:`planner.spatial_plan.SpatialPlan`): the object and the
    fingertip paths seen from above, the contact heights, the wrenches on their limit
    surfaces, and the object's turn with the lifter's load."""
    _check("plan", plan, SpatialPlan, "a SpatialPlan")
    problem, setup = plan.problem_and_setup()
    fig, axes = plt.subplots(2, 2, figsize=(10, 8))
    top, heights, surface, turn = axes.ravel()
    xw = plan.contacts_world() * MM
    angle = np.linspace(0.0, 2 * np.pi, 121)
    for k in np.unique(np.linspace(0, plan.knots, 5).astype(int)):
        c, s = np.cos(plan.pose[k, 2]), np.sin(plan.pose[k, 2])
        # The equator's outline; azimuth 0 of finger 1 marks the object's turn.
        ex, ey = problem.a * np.sin(angle) * MM, problem.b * np.cos(angle) * MM
        top.plot(
            c * ex - s * ey + plan.pose[k, 0] * MM,
            s * ex + c * ey + plan.pose[k, 1] * MM,
            color="0.6",
            lw=0.8,
        )
    for i in range(xw.shape[1]):
        (line,) = top.plot(xw[:, i, 0], xw[:, i, 1], lw=1.5, label=f"finger {i + 1}")
        color = line.get_color()
        heights.plot(plan.t, plan.heights[:, i] * 100, color=color, lw=1.5, label=f"finger {i + 1}")
        F = setup.mu * plan.normal_force[:, i]
        ft = np.hypot(plan.force[:, i, 0], plan.force[:, i, 1]) / F
        surface.plot(ft, plan.moment[:, i] / (problem.lam * F), "o", color=color, ms=4)
    top.set_aspect("equal")
    top.set_xlabel("X [mm]")
    top.set_ylabel("Y [mm]")
    top.set_title("From above: the equator and the fingertip paths")
    top.legend(fontsize=8)
    goal = np.asarray(plan.goal["heights"]) * 100
    heights.plot(np.full(goal.size, plan.t[-1]), goal, "kx", label="goal")
    heights.set_xlabel("t [s]")
    heights.set_ylabel("contact height z [cm]")
    heights.set_title("Contacts on the surface")
    heights.legend(fontsize=8)
    _ellipse(surface, 1.0, 1.0, color="k", lw=1.0)
    surface.set_xlim(0.0, 1.1)
    surface.set_aspect("equal")
    surface.set_xlabel("|f_t| / μf_n [-]")
    surface.set_ylabel("m_n / (λμf_n) [-]")
    surface.set_title("Finger wrenches on their limit surfaces")
    turn.plot(plan.t, np.degrees(plan.pose[:, 2]), "k-", lw=1.5)
    turn.axhline(np.degrees(plan.goal["yaw"]), color="k", ls=":", lw=1.0)
    turn.set_xlabel("t [s]")
    turn.set_ylabel("object turn about z [°]")
    load = turn.twinx()
    load.step(plan.t[:-1], plan.support_force, where="post", color="tab:red", lw=1.0)
    load.set_ylabel("lifter force F_b [N]", color="tab:red")
    turn.set_title("Turn (goal dotted) and the lifter's load")
    fig.tight_layout()
    return fig


def _replay_rotation_panel(ax: Any, plan: Any, replay: Any, ylabel: str) -> None:
    """The plan's rotation about the vertical (line) against MuJoCo's (dots)."""
    ax.plot(plan.t, np.degrees(plan.pose[:, 2]), "k-", lw=1.5, label="plan")
    ax.plot(plan.t, np.degrees(replay.pose[:, 2]), "o", color="tab:red", ms=3, label="MuJoCo")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title("Rotation")
    ax.legend(fontsize=8)


def plot_replay(plan: Plan, replay: Any) -> Figure:
    """A plan against its MuJoCo replay (:class:`planner.mujoco_replay.MujocoPlanReplay`):
    the card's rotation, the contacts in the card's frame, and each contact's wrench
    against its limit surface (1: sliding on it)."""
    _check("plan", plan, Plan, "a planar Plan")
    if not all(hasattr(replay, a) for a in ("pose", "contacts_body", "gauge")):
        raise InputError("replay", type(replay).__name__, "a MujocoPlanReplay of the plan")
    fig, (turn, paths, gauge) = plt.subplots(1, 3, figsize=(13, 4))
    _replay_rotation_panel(turn, plan, replay, "card rotation θ [°]")
    for i in range(plan.contacts_body.shape[1]):
        (line,) = paths.plot(*(plan.contacts_body[:, i].T * MM), lw=1.5, label=f"finger {i + 1}")
        paths.plot(*(replay.contacts_body[:, i].T * MM), "o", color=line.get_color(), ms=3)
        gauge.plot(plan.t, replay.gauge[:, i], "o-", color=line.get_color(), ms=3, lw=0.8)
    paths.set_aspect("equal", adjustable="datalim")  # widen the narrow x range, not squash
    paths.set_xlabel("x [mm] (card frame)")
    paths.set_ylabel("y [mm]")
    paths.set_title("Contacts (lines: plan, dots: MuJoCo)")
    paths.legend(fontsize=8)
    gauge.axhline(1.0, color="k", ls=":", lw=1.0)
    gauge.set_xlabel("t [s]")
    gauge.set_ylabel("|w| / limit surface [-]")
    gauge.set_title("Contact wrenches (1: sliding)")
    fig.tight_layout()
    return fig


def plot_hemi_replay(plan: Any, replay: Any) -> Figure:
    """A hemi-ellipsoid plan against its MuJoCo replay
    (:class:`planner.mujoco_hemi.MujocoHemiReplay`): the object's yaw, the contacts' heights
    on the surface, and each contact's wrench against its limit surface mid-interval
    (fingertips and the lifter; 1: sliding on it)."""
    from .spatial_plan import SpatialPlan

    _check("plan", plan, SpatialPlan, "a hemi-ellipsoid SpatialPlan")
    if not all(hasattr(replay, a) for a in ("pose", "heights", "gauge", "support_gauge")):
        raise InputError("replay", type(replay).__name__, "a MujocoHemiReplay of the plan")
    fig, (turn, heights, gauge) = plt.subplots(1, 3, figsize=(13, 4))
    _replay_rotation_panel(turn, plan, replay, "object yaw [°]")
    middle = 0.5 * (plan.t[1:] + plan.t[:-1])
    for i in range(plan.heights.shape[1]):
        (line,) = heights.plot(plan.t, plan.heights[:, i] * MM, lw=1.5, label=f"finger {i + 1}")
        heights.plot(plan.t, replay.heights[:, i] * MM, "o", color=line.get_color(), ms=3)
        gauge.plot(middle, replay.gauge[:, i], "o-", color=line.get_color(), ms=3, lw=0.8)
    gauge.plot(middle, replay.support_gauge, "s--", color="k", ms=3, lw=0.8, label="lifter")
    heights.set_xlabel("t [s]")
    heights.set_ylabel("contact height z [mm]")
    heights.set_title("Contacts (lines: plan, dots: MuJoCo)")
    heights.legend(fontsize=8)
    gauge.axhline(1.0, color="k", ls=":", lw=1.0)
    gauge.set_xlabel("t [s]")
    gauge.set_ylabel("|w| / limit surface [-]")
    gauge.set_title("Contact wrenches (1: sliding)")
    gauge.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _thesis(thesis: Any) -> None:
    """Refuse a ``thesis`` argument that is neither ``None`` nor the thesis program's result."""
    from .thesis import HemiEllipsoidProgramResult

    if thesis is not None:
        _check("thesis", thesis, HemiEllipsoidProgramResult, "a HemiEllipsoidProgramResult or None")


def make_figure(name: str) -> Figure:
    """Regenerate a named figure (:data:`FIGURES`) from the built-in problems."""
    from .exceptions import UnknownNameError

    if name not in FIGURES:
        raise UnknownNameError("figure", name, list(FIGURES))
    if name in ("2.5", "4.1", "4.2", "card-limit-surfaces", "card-summary"):
        from .simulate import simulate_card

        card = simulate_card()
        plots: dict[str, Callable[[PlanarTrajectory], Figure]] = {
            "2.5": plot_fingertip_paths,
            "4.1": plot_rate,
            "4.2": plot_rb_nrb,
            "card-limit-surfaces": plot_limit_surfaces,
            "card-summary": plot_summary,
        }
        return plots[name](card)
    from .spatial import simulate_hemi_ellipsoid
    from .thesis import hemi_ellipsoid_program

    hemi, thesis = simulate_hemi_ellipsoid(), hemi_ellipsoid_program()
    if name == "hemi-limit-surface":
        return plot_hemi_limit_surface(hemi)
    if name == "hemi-summary":
        return plot_hemi_ellipsoid(hemi, thesis)
    return {"4.3": plot_hemi_rates, "4.4": plot_hemi_sliding_angle, "table-4.1": plot_hemi_path}[
        name
    ](hemi, thesis)
