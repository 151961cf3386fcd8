"""Offscreen animation of a run (robot, object, the human's hand) with MuJoCo's renderer.

The scene is rebuilt from the scenario and replayed from the logged joint angles (kinematics
only, no physics), so rendering never changes a run. Needs an OpenGL backend: ``MUJOCO_GL=egl``
(headless GPU/Mesa) or ``osmesa``. Without one, :func:`render_animation` returns a message
saying so instead of raising, so ``cocarry demo`` carries on.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["render_animation"]


def render_animation(result, path: str | Path, *, fps: int = 20, width: int = 480,
                     height: int = 360, max_seconds: float = 15.0) -> str:
    """Write a GIF of the run to ``path``; returns a one-line message (written or why not)."""
    path = Path(path)
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - mujoco is a dependency
        return f"animation skipped: mujoco not importable ({exc})"
    os.environ.setdefault("MUJOCO_GL", "egl")
    from .scene import SceneSpec, build_scene

    sc = result.scenario
    obj, hum = sc["object"], sc["human"]
    spec = SceneSpec(object_kind=obj["kind"], length=obj["length"], mass=obj["mass"],
                     radius=obj["radius"], hand_mass=float(np.mean(hum["mass"])),
                     timestep=sc.dt / sc["robot"]["substeps"])
    model = build_scene(spec)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # no GL context (no EGL/OSMesa, no display)
        return (f"animation skipped: no offscreen renderer available ({type(exc).__name__}: "
                f"{str(exc).splitlines()[0] if str(exc) else ''}); set MUJOCO_GL=egl or osmesa")
    t = result.log["t"]
    q = result.log["q"]
    hint = result.log["hand_intended"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else sc.dt
    step = max(1, int(round(1.0 / (fps * dt))))
    idx = np.arange(0, len(t), step)[: int(max_seconds * fps)]
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [0.9, 0.0, 0.4]
    cam.distance = 3.0
    cam.azimuth = -120.0
    cam.elevation = -20.0
    frames = []
    try:
        for k in idx:
            data.qpos[:6] = q[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            # the human's intended hand position as a small green marker
            scn = renderer.scene
            if scn.ngeom < scn.maxgeom:
                g = scn.geoms[scn.ngeom]
                mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.02, 0, 0]),
                                    hint[k], np.eye(3).ravel(),
                                    np.array([0.1, 0.8, 0.2, 0.8], dtype=np.float32))
                scn.ngeom += 1
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    import imageio.v2 as imageio

    from ..outputs import atomic_path

    with atomic_path(path) as tmp:
        imageio.mimsave(tmp, frames, duration=1.0 / fps, loop=0)
    return f"animation {path} ({len(frames)} frames, {len(frames) / fps:.1f} s)"
