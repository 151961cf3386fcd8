"""Offscreen animation of a run with MuJoCo's renderer: the robot carrying the object with the
human, force arrows and a timeline strip.

The scene is rebuilt from the scenario and replayed from the logged joint angles (kinematics
only, no physics), so rendering never changes a run. Each frame (default 640 x 480) is the 3-D
view (640 x 384) above a timeline strip (640 x 96):

* the UR10e on a pedestal, the carried object and the human as a figure
  (:mod:`cocarry.system.figure`: legs, torso, head, upper arm and forearm to the hand at the
  object's end), standing on the floor :data:`~cocarry.system.figure.FLOOR_BELOW_BASE` below the
  robot's base;
* arrows: the human's force on the object at the hand (red) and the robot's measured
  (compensated, filtered) force at the TCP (blue), both :func:`~cocarry.system.figure.force_scale`
  metres per newton, drawn from :data:`ARROW_LIFT` above the point; the human's intended hand
  position (green ball) and its path (green dots);
* the strip: the two force magnitudes [N] and the tracking error [mm] over the whole run, drawn
  once with matplotlib, with a cursor at the frame's time.

Rendering cost: no shadows and no multisampling (MuJoCo's defaults made a 480 x 360 frame cost
~225 ms on the project's software-GL machine; without them a 640 x 384 frame costs ~10 ms), and
the GIF is written with one palette for all frames, so that pixels that did not change stay
equal and compress. Needs an OpenGL backend: ``MUJOCO_GL=egl`` (headless GPU/Mesa) or
``osmesa``. Without one, :func:`render_animation` returns a message saying so instead of
raising, so ``cocarry demo`` carries on.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["render_animation"]

STRIP_HEIGHT = 96
"""Height of the timeline strip [px] (the 3-D view gets the rest of the frame)."""
ARROW_LIFT = 0.08
"""The force arrows start this far [m] above their point (hand, TCP), so that a force along the
object is not hidden inside it."""


def render_animation(result, path: str | Path, *, fps: int = 20, width: int = 640,
                     height: int = 480, max_seconds: float = 15.0) -> str:
    """Write a GIF of the run to ``path``; returns a one-line message (written or why not)."""
    path = Path(path)
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - mujoco is a dependency
        return f"animation skipped: mujoco not importable ({exc})"
    os.environ.setdefault("MUJOCO_GL", "egl")
    from .figure import FLOOR_BELOW_BASE, force_scale, human_figure
    from .scene import build_scene, spec_of

    sc = result.scenario
    L = result.log
    view_h = height - STRIP_HEIGHT
    model = build_scene(spec_of(sc))
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, view_h)
    model.vis.quality.offsamples = 0
    floor = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    model.geom_pos[floor, 2] = -FLOOR_BELOW_BASE      # the robot on a pedestal (drawing only)
    data = mujoco.MjData(model)
    try:
        renderer = mujoco.Renderer(model, height=view_h, width=width)
    except Exception as exc:  # no GL context (no EGL/OSMesa, no display)
        return (f"animation skipped: no offscreen renderer available ({type(exc).__name__}: "
                f"{str(exc).splitlines()[0] if str(exc) else ''}); set MUJOCO_GL=egl or osmesa")
    t = L["t"]
    q = L["q"]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else sc.dt
    step = max(1, int(round(1.0 / (fps * dt))))
    idx = np.arange(0, len(t), step)[: int(max_seconds * fps)]
    fig = human_figure(L["hand"], t)
    scale = force_scale(L)
    hint = L["hand_intended"]
    dots = hint[np.linspace(0, len(t) - 1, 40).astype(int)]
    strip, x_of_t = _timeline_strip(L, width, STRIP_HEIGHT, scale)
    cam = mujoco.MjvCamera()
    cam.lookat[:] = [1.0, 0.0, 0.2]
    cam.distance = 3.2
    cam.azimuth = -105.0
    cam.elevation = -14.0
    lift = np.array([0.0, 0.0, ARROW_LIFT])
    frames = []
    skin = np.array([0.93, 0.72, 0.58, 1.0], np.float32)
    shirt = np.array([0.25, 0.45, 0.65, 1.0], np.float32)
    trousers = np.array([0.25, 0.25, 0.3, 1.0], np.float32)
    try:
        for k in idx:
            data.qpos[:6] = q[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            scn = renderer.scene
            scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            add = _Adder(mujoco, scn)
            add.box([0, 0, -FLOOR_BELOW_BASE / 2], [0.12, 0.12, FLOOR_BELOW_BASE / 2],
                    np.array([0.35, 0.35, 0.38, 1.0], np.float32))           # pedestal
            for foot in (fig.left_foot[k], fig.right_foot[k]):
                add.capsule(foot, fig.hip[k], 0.06, trousers)
            add.capsule(fig.hip[k], fig.neck[k], 0.11, shirt)          # torso
            add.capsule(fig.neck[k], fig.shoulder[k], 0.05, shirt)     # shoulder girdle
            add.capsule(fig.shoulder[k], fig.elbow[k], 0.042, shirt)   # upper arm
            add.capsule(fig.elbow[k], fig.hand[k], 0.035, skin)        # forearm
            add.sphere(fig.head[k], 0.095, skin)
            add.sphere(hint[k], 0.022, np.array([0.1, 0.75, 0.2, 0.9], np.float32))
            for p in dots:
                add.sphere(p, 0.006, np.array([0.1, 0.6, 0.2, 0.6], np.float32))
            add.arrow(L["hand"][k] + lift, scale * L["human_force"][k],
                      np.array([0.85, 0.12, 0.12, 1.0], np.float32))
            add.arrow(L["tcp"][k] + lift, scale * L["force"][k, :3],
                      np.array([0.15, 0.35, 0.9, 1.0], np.float32))
            img = np.empty((height, width, 3), np.uint8)
            img[:view_h] = renderer.render()
            img[view_h:] = strip
            x = x_of_t(t[k])
            img[view_h + 4:height - 14, max(0, x - 1):x + 1] = (20, 20, 20)
            frames.append(img)
    finally:
        renderer.close()
    _write_gif(path, frames, fps)
    return (f"animation {path} ({len(frames)} frames {width}x{height}, "
            f"{len(frames) / fps:.1f} s, {path.stat().st_size / 1e6:.1f} MB)")


class _Adder:
    """Extra geoms (human figure, markers, arrows) appended to a :class:`mujoco.MjvScene`."""

    def __init__(self, mujoco, scn):
        self.mj, self.scn = mujoco, scn

    def _next(self):
        if self.scn.ngeom >= self.scn.maxgeom:
            return None
        g = self.scn.geoms[self.scn.ngeom]
        self.scn.ngeom += 1
        return g

    def sphere(self, p, r, rgba):
        g = self._next()
        if g is not None and np.all(np.isfinite(p)):
            self.mj.mjv_initGeom(g, self.mj.mjtGeom.mjGEOM_SPHERE, np.array([r, 0, 0]),
                                 np.asarray(p, float), np.eye(3).ravel(), rgba)

    def box(self, p, half, rgba):
        g = self._next()
        if g is not None:
            self.mj.mjv_initGeom(g, self.mj.mjtGeom.mjGEOM_BOX, np.asarray(half, float),
                                 np.asarray(p, float), np.eye(3).ravel(), rgba)

    def capsule(self, a, b, r, rgba):
        g = self._next()
        if g is not None:
            self.mj.mjv_initGeom(g, self.mj.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                                 np.eye(3).ravel(), rgba)
            self.mj.mjv_connector(g, self.mj.mjtGeom.mjGEOM_CAPSULE, r, np.asarray(a, float),
                                  np.asarray(b, float))

    def arrow(self, origin, vec, rgba):
        if not (np.all(np.isfinite(origin)) and np.all(np.isfinite(vec))):
            return
        if np.linalg.norm(vec) < 0.01:      # below 1 cm an arrow is only its head
            return
        g = self._next()
        if g is not None:
            self.mj.mjv_initGeom(g, self.mj.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3),
                                 np.eye(3).ravel(), rgba)
            self.mj.mjv_connector(g, self.mj.mjtGeom.mjGEOM_ARROW, 0.018,
                                  np.asarray(origin, float), np.asarray(origin, float) + vec)


def _timeline_strip(L, width: int, height: int, scale: float):
    """The strip image ``(height, width, 3)`` and ``x_of_t(t) -> pixel column``."""
    from ..plotting import plt
    from .metrics import derived_signals

    t = L["t"]
    dpi = 100
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    ax = fig.add_axes((0.07, 0.3, 0.83, 0.5))
    ax.plot(t, np.linalg.norm(L["human_force"], axis=1), color="tab:red", lw=1.1,
            label="|human force| [N]")
    ax.plot(t, np.linalg.norm(L["force"][:, :3], axis=1), color="tab:blue", lw=1.0,
            label="|measured force| [N]")
    ax.set_xlim(t[0], t[-1])
    ax.tick_params(labelsize=7, pad=1)
    ax.set_xlabel("time [s]", fontsize=7, labelpad=0)
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    err = derived_signals(L).get("tracking_error")
    if err is not None:
        ax2.plot(t, 1000 * err, color="k", lw=0.9, ls="--", label="tracking error [mm]")
    ax2.tick_params(labelsize=7, pad=1)
    lines = ax.get_lines() + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], fontsize=6.5, ncol=3, loc="lower left",
              bbox_to_anchor=(0.0, 1.0), frameon=False, borderaxespad=0.1)
    fig.text(0.995, 0.02, f"arrows {scale * 100:.3g} cm/N", fontsize=6.5, ha="right")
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    x0, _, w, _ = ax.get_window_extent().bounds
    plt.close(fig)
    if img.shape[:2] != (height, width):   # a backend rounding the size: pad/crop
        out = np.full((height, width, 3), 255, np.uint8)
        h2, w2 = min(height, img.shape[0]), min(width, img.shape[1])
        out[:h2, :w2] = img[:h2, :w2]
        img = out
    t0, t1 = float(t[0]), float(t[-1])

    def x_of_t(tk: float) -> int:
        f = 0.0 if t1 <= t0 else (tk - t0) / (t1 - t0)
        return int(round(x0 + f * w))

    return img, x_of_t


def _write_gif(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """One palette (from a few frames) for every frame, no dithering: unchanged pixels stay
    identical from frame to frame, which the GIF's LZW compresses well."""
    from PIL import Image

    pick = [frames[i] for i in np.linspace(0, len(frames) - 1, min(6, len(frames))).astype(int)]
    palette = Image.fromarray(np.concatenate(pick, axis=0)).quantize(
        colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    imgs = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE)
            for f in frames]
    from ..outputs import atomic_path

    with atomic_path(path) as tmp:
        imgs[0].save(tmp, format="GIF", save_all=True, append_images=imgs[1:],
                     duration=int(1000 / fps), loop=0, optimize=False)
