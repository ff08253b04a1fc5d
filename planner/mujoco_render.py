"""Offscreen views of a MuJoCo replay: ``mujoco.Renderer`` frames at the plan's knots, to GIF.

**What rendering needs.** An OpenGL context without a window: EGL (``MUJOCO_GL=egl``; Mesa's
``libEGL`` works without a GPU) or OSMesa (``MUJOCO_GL=osmesa``, ``libOSMesa``). MuJoCo picks its
context when it is first imported, so :func:`choose_gl` sets ``MUJOCO_GL`` before that: the
first of ``egl``, ``osmesa`` whose library loads, unless ``MUJOCO_GL`` is set already. If no
context can be made, :func:`render_replay` raises :class:`RenderingUnavailableError` saying so (the
command line exits 2 with that line).
"""

from __future__ import annotations

import ctypes.util
import io
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .exceptions import InputError, PlannerError
from .io import atomic_write_bytes

__all__ = ["RenderingUnavailableError", "choose_gl", "render_frames", "render_replay", "write_gif"]

NEEDS = (
    "rendering needs an OpenGL context without a window: MUJOCO_GL=egl (libEGL, e.g. Mesa's) "
    "or MUJOCO_GL=osmesa (libOSMesa)"
)


class RenderingUnavailableError(PlannerError):
    """No offscreen OpenGL context could be made on this machine."""


def choose_gl() -> str:
    """Set ``MUJOCO_GL`` for offscreen rendering if MuJoCo is not imported yet and it is unset:
    ``egl`` if ``libEGL`` loads, else ``osmesa`` if ``libOSMesa`` does. Returns the value in
    force (``""``: MuJoCo's default, a window system)."""
    if "MUJOCO_GL" not in os.environ and "mujoco" not in sys.modules:
        for backend, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
            if ctypes.util.find_library(library) is not None:
                os.environ["MUJOCO_GL"] = backend
                break
    return os.environ.get("MUJOCO_GL", "")


def render_frames(
    xml: str,
    qpos: NDArray[np.float64],
    *,
    width: int = 320,
    height: int = 240,
    camera: str = "view",
) -> list[NDArray[np.uint8]]:
    """Render the model ``xml`` at each row of ``qpos`` ``(K, nq)`` from its camera.

    Raises:
        RenderingUnavailableError: No OpenGL context could be made.
        InputError: Bad sizes or ``qpos`` shape.
    """
    from .mujoco_replay import _mujoco

    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int) or not 16 <= value <= 640:
            raise InputError(name, value, "an integer number of pixels in [16, 640]")
    choose_gl()
    mujoco = _mujoco()
    model = mujoco.MjModel.from_xml_string(xml)
    q = np.asarray(qpos, dtype=float)
    if q.ndim != 2 or q.shape[1] != model.nq:
        raise InputError("qpos", f"shape {q.shape}", f"(K, {model.nq}) positions of this model")
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # the GL backends raise whatever their libraries raise
        raise RenderingUnavailableError(
            f"{NEEDS}; none could be made (MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}: "
            f"{type(exc).__name__}: {exc})"
        ) from exc
    data = mujoco.MjData(model)
    frames = []
    try:
        for row in q:
            data.qpos[:] = row
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            frames.append(np.array(renderer.render(), dtype=np.uint8))
    finally:
        renderer.close()
    return frames


def write_gif(frames: list[NDArray[np.uint8]], path: str | Path, *, fps: int = 8) -> Path:
    """Write RGB frames ``(H, W, 3)`` as a looping GIF, atomically (Pillow)."""
    from PIL import Image

    if Path(path).suffix.lower() != ".gif":
        raise InputError("path", str(path), "a .gif file")
    if not frames:
        raise InputError("frames", 0, "at least one frame")
    images = [Image.fromarray(f) for f in frames]
    buffer = io.BytesIO()
    images[0].save(
        buffer,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=max(1, round(1000 / fps)),
        loop=0,
    )
    return atomic_write_bytes(path, buffer.getvalue())


def render_replay(
    plan: Any, replay: Any, path: str | Path, *, width: int = 320, height: int = 240, fps: int = 8
) -> Path:
    """A GIF of a plan's MuJoCo replay (card or hemi-ellipsoid), one frame per knot.

    Raises:
        RenderingUnavailableError: No OpenGL context could be made.
    """
    from .mujoco_replay import plan_mjcf

    if Path(path).suffix.lower() != ".gif":
        raise InputError("video", str(path), "a .gif file")
    xml = plan_mjcf(plan)
    if hasattr(replay, "fingertip_radius"):  # the hemi model: the radius it was replayed with
        from .mujoco_hemi import hemi_plan_mjcf

        xml = hemi_plan_mjcf(plan, fingertip_radius=replay.fingertip_radius)
    return write_gif(render_frames(xml, replay.qpos, width=width, height=height), path, fps=fps)
