"""The human drawn as a figure: torso, head and a two-link arm (upper arm + forearm) to the hand.

One implementation for the demo's animation (:mod:`cocarry.system.render`) and the Rerun
recording (:mod:`cocarry.system.rerun_log`). The figure is schematic (it does not enter the
simulation, whose human is a point mass at the hand): at the start the shoulder is
:data:`SHOULDER_UP` above and :data:`SHOULDER_BACK` beyond the hand (away from the robot's base,
in the horizontal plane), :data:`SHOULDER_SIDE` to the side; the shoulder then follows the hand's
horizontal motion through a first-order lag of :data:`FOLLOW_TAU` seconds (the human walks with
the object, a little behind it), and half of its vertical motion (:data:`VERTICAL_SHARE`).
The elbow is the two-link inverse kinematics of the shoulder–hand distance, bent downwards and
outwards; a hand beyond the arm's reach (longer than ``UPPER_ARM + FOREARM``) gets a straight arm
pointing at it. The legs reach
down to a floor :data:`FLOOR_BELOW_BASE` below the robot's base (drawings show the robot on a
pedestal of that height: with the shipped scenarios' hand about 0.4 m above the base, the hand is
then about 1 m above the floor, the shoulder 1.4 m, the hip 0.9 m — an adult's).
"""

from __future__ import annotations

import numpy as np

__all__ = ["ARROW_LENGTH", "FOREARM", "HumanFigure", "UPPER_ARM", "force_scale", "human_figure"]

UPPER_ARM = 0.32
"""Shoulder -> elbow [m]."""
FOREARM = 0.33
"""Elbow -> grip [m]."""
SHOULDER_UP = 0.36
SHOULDER_BACK = 0.30
SHOULDER_SIDE = 0.10
TORSO = 0.50
"""Neck -> hip [m]."""
HALF_SHOULDERS = 0.19
FOLLOW_TAU = 0.4
VERTICAL_SHARE = 0.5
FLOOR_BELOW_BASE = 0.6
"""The floor the figure stands on, below the robot's base frame [m] (a pedestal's height)."""
ARROW_LENGTH = 0.3
"""The largest force of a run is drawn this long [m] (see :func:`force_scale`)."""


def force_scale(log: dict) -> float:
    """Metres of arrow per newton for the force arrows of a run: the largest force (the
    human's ``human_force`` or the robot's measured ``force``) is drawn :data:`ARROW_LENGTH`
    long, with at least 1 N (a run without force draws no long arrows)."""
    peak = 1.0
    for k in ("human_force", "force"):
        if k in log:
            f = np.linalg.norm(np.asarray(log[k], float)[:, :3], axis=1)
            f = f[np.isfinite(f)]
            if f.size:
                peak = max(peak, float(f.max()))
    return ARROW_LENGTH / peak


class HumanFigure:
    """Key points of the figure, each ``(n, 3)`` [m, base frame]: ``shoulder``, ``elbow``,
    ``hand``, ``neck`` (the top of the torso, between the shoulders), ``hip``, ``head`` (the
    head's centre), ``left_foot`` and ``right_foot`` (on the floor)."""

    def __init__(self, **points):
        for k, v in points.items():
            setattr(self, k, v)

    def arm_strip(self) -> np.ndarray:
        """``(n, 5, 3)``: hip -> neck -> shoulder -> elbow -> hand, one polyline per sample."""
        return np.stack([self.hip, self.neck, self.shoulder, self.elbow, self.hand], axis=1)

    def leg_strip(self) -> np.ndarray:
        """``(n, 3, 3)``: left foot -> hip -> right foot."""
        return np.stack([self.left_foot, self.hip, self.right_foot], axis=1)


def human_figure(hand: np.ndarray, t: np.ndarray) -> HumanFigure:
    """The figure holding ``hand`` ``(n, 3)`` at times ``t`` ``(n,)`` (see the module
    docstring)."""
    hand = np.asarray(hand, float)
    t = np.asarray(t, float)
    n = len(hand)
    h0 = hand[0]
    away = np.array([h0[0], h0[1], 0.0])
    away = away / np.linalg.norm(away) if np.linalg.norm(away) > 1e-9 else np.array([1.0, 0, 0])
    side = np.cross([0.0, 0.0, 1.0], away)
    # the body's position: a first-order lag of the hand's (exact discretisation); vertically
    # it follows half the hand's motion (the human bends the knees / stretches a little)
    body = np.empty((n, 3))
    body[0] = h0
    dt = np.diff(t) if n > 1 else np.zeros(0)
    a = np.exp(-np.clip(dt, 0.0, None) / FOLLOW_TAU)
    for k in range(1, n):
        body[k] = a[k - 1] * body[k - 1] + (1.0 - a[k - 1]) * hand[k]
    shoulder = np.empty((n, 3))
    shoulder[:, :2] = body[:, :2] + SHOULDER_BACK * away[:2] + SHOULDER_SIDE * side[:2]
    shoulder[:, 2] = h0[2] + SHOULDER_UP + VERTICAL_SHARE * (body[:, 2] - h0[2])
    elbow = _elbow(shoulder, hand, side)
    neck = shoulder - HALF_SHOULDERS * side
    hip = neck - np.array([0.0, 0.0, TORSO]) + 0.05 * away
    head = neck + np.array([0.0, 0.0, 0.16])
    feet = hip.copy()
    feet[:, 2] = -FLOOR_BELOW_BASE
    return HumanFigure(shoulder=shoulder, elbow=elbow, hand=hand, neck=neck, hip=hip, head=head,
                       left_foot=feet + 0.12 * side, right_foot=feet - 0.12 * side)


def _elbow(s: np.ndarray, h: np.ndarray, side: np.ndarray) -> np.ndarray:
    l1, l2 = UPPER_ARM, FOREARM
    v = h - s
    d = np.linalg.norm(v, axis=1)
    e = v / np.maximum(d, 1e-9)[:, None]
    # bend direction: down and outwards, perpendicular to the shoulder-hand line
    pref = np.array([0.0, 0.0, -1.0]) + 0.6 * side
    w = pref - (e @ pref)[:, None] * e
    w /= np.maximum(np.linalg.norm(w, axis=1), 1e-9)[:, None]
    dc = np.clip(d, abs(l1 - l2) + 1e-6, l1 + l2)
    a = (l1 * l1 - l2 * l2 + dc * dc) / (2 * dc)      # along the line, from the shoulder
    r = np.sqrt(np.clip(l1 * l1 - a * a, 0.0, None))   # off the line
    return s + a[:, None] * e + r[:, None] * w
