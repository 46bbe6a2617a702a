"""Snapshot strips: the robot rendered offscreen by MuJoCo at a few instants of a run, side by side.

Rendering runs on the CPU: ``MUJOCO_GL=egl`` (Mesa's llvmpipe; rnsqp sets it when there is no display)
or ``osmesa``. The camera looks at the model's geometry from ``camera`` = (azimuth, elevation) [deg], at a
distance that fits every non-plane geom of the first frame, and follows the system's CoM.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

WIDTH, HEIGHT = 320, 240  # px per frame


def _frame_radius(model: mujoco.MjModel, data: mujoco.MjData, center: np.ndarray) -> float:
    r = 0.0
    for g in range(model.ngeom):
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        r = max(r, float(np.linalg.norm(data.geom_xpos[g] - center) + model.geom_rbound[g]))
    return max(r, 0.05)


def render_strip(model: mujoco.MjModel, qpos: np.ndarray, path: str | Path, camera: tuple[float, float] = (135.0, -20.0),
                 width: int = WIDTH, height: int = HEIGHT) -> Path:
    """Render one frame per row of ``qpos`` (MuJoCo coordinates) and write them side by side as a PNG.

    Raises ValueError naming the shape when ``qpos`` rows do not match ``model.nq``; RuntimeError (from
    MuJoCo) when no OpenGL platform is available (see the README: EGL or OSMesa libraries).
    """
    from PIL import Image

    qpos = np.atleast_2d(np.asarray(qpos, dtype=float))
    if qpos.shape[1] != model.nq:
        raise ValueError(f"render_strip: qpos rows have {qpos.shape[1]} entries, the model has nq = {model.nq}")
    data = mujoco.MjData(model)
    frames = []
    renderer = mujoco.Renderer(model, height, width)
    try:
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.azimuth, cam.elevation = camera
        dist = None
        for row in qpos:
            if not np.all(np.isfinite(row)):
                continue  # a NaN state has no picture
            data.qpos[:] = row
            mujoco.mj_forward(model, data)
            center = data.subtree_com[0].copy()
            if dist is None:  # fixed from the first frame, so that motion is visible against the frame
                fovy = math.radians(float(model.vis.global_.fovy))
                dist = 1.15 * _frame_radius(model, data, center) / math.sin(fovy / 2)
            cam.lookat[:] = center
            cam.distance = dist
            renderer.update_scene(data, cam)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    if not frames:
        raise ValueError("render_strip: every state is NaN, nothing to draw")
    strip = np.concatenate([np.pad(f, ((0, 0), (0, 2), (0, 0)), constant_values=255) for f in frames], axis=1)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(strip).save(path, optimize=True)
    return path
