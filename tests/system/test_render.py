"""The demo's animation (cocarry.system.render) and the human figure it draws
(cocarry.system.figure)."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.system import builtin_scenario, run_scenario
from cocarry.system.figure import FLOOR_BELOW_BASE, FOREARM, UPPER_ARM, human_figure


def test_the_figure_holds_the_hand_with_a_two_link_arm():
    t = np.arange(2000) * 0.002
    hand = np.column_stack([1.35 + 0.3 * np.sin(t), 0.1 * t, 0.375 + 0.15 * np.sin(2 * t)])
    f = human_figure(hand, t)
    np.testing.assert_array_equal(f.hand, hand)
    reach = np.linalg.norm(f.hand - f.shoulder, axis=1)
    ok = reach < UPPER_ARM + FOREARM - 1e-6
    assert ok.mean() > 0.9          # the plausible shoulder puts the hand within reach
    np.testing.assert_allclose(np.linalg.norm(f.elbow - f.shoulder, axis=1)[ok], UPPER_ARM)
    np.testing.assert_allclose(np.linalg.norm(f.hand - f.elbow, axis=1)[ok], FOREARM)
    # the elbow bends downwards (below the shoulder-hand line), the shoulder stays above the hand
    mid_z = 0.5 * (f.shoulder[:, 2] + f.hand[:, 2])
    assert np.all(f.elbow[ok, 2] < mid_z[ok])
    assert np.all(f.shoulder[:, 2] > f.hand[:, 2])
    # the body walks with the hand (lagging), beyond it as seen from the robot's base
    assert np.all(np.linalg.norm(f.shoulder[:, :2], axis=1) > np.linalg.norm(hand[:, :2], axis=1))
    np.testing.assert_allclose(f.left_foot[:, 2], -FLOOR_BELOW_BASE)
    assert np.all(f.head[:, 2] > f.neck[:, 2]) and np.all(f.neck[:, 2] > f.hip[:, 2])


def test_the_animation_is_640x480_with_the_figure_arrows_and_a_moving_cursor(tmp_path):
    import imageio.v2 as imageio

    from cocarry.system.render import STRIP_HEIGHT, render_animation

    run = run_scenario(builtin_scenario("push-and-stop"))
    msg = render_animation(run, tmp_path / "a.gif", max_seconds=1.5)
    if msg.startswith("animation skipped"):
        pytest.skip(msg)
    frames = imageio.mimread(tmp_path / "a.gif")
    assert len(frames) == 30 and frames[0].shape[:2] == (480, 640)
    f = [np.asarray(fr)[..., :3].astype(int) for fr in frames]
    view = 480 - STRIP_HEIGHT

    def has(img, rgb, tol=40):
        return int(np.sum(np.all(np.abs(img - np.array(rgb)) < tol, axis=-1)))

    # the figure's shirt and the red force arrow (the human pushes hard at ~1 s) in the 3-D view
    assert has(f[0][:view], (64, 115, 166)) > 500
    def red(img):       # the arrow's shaded red: red-dominant, green ~ blue
        r, g, b = img[..., 0], img[..., 1], img[..., 2]
        return int(np.sum((r > g + 60) & (np.abs(g - b) < 30)))
    # the same run drawn without forces: the arrows' pixels are missing
    import dataclasses
    quiet = dataclasses.replace(run, log={**run.log, "human_force": 0 * run.log["human_force"],
                                          "force": 0 * run.log["force"]})
    render_animation(quiet, tmp_path / "b.gif", max_seconds=1.5)
    g = np.asarray(imageio.mimread(tmp_path / "b.gif")[20])[..., :3].astype(int)
    assert red(f[20][:view]) > red(g[:view]) + 50
    # the strip's cursor (a dark column) moves right with time
    def cursor(img):
        dark = np.all(img[view + 10:view + 60] < 60, axis=-1).mean(axis=0)
        return int(np.argmax(dark))
    assert cursor(f[0]) < cursor(f[15]) < cursor(f[29])
    assert (tmp_path / "a.gif").stat().st_size < 5e6 * 1.5 / 7      # on course for < 5 MB / 7 s
