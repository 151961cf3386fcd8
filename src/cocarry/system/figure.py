"""The human drawn as a figure: torso, head and a two-link arm (upper arm + forearm) to the hand.

One implementation for the demo's animation (:mod:`cocarry.system.render`) and the Rerun
recording (:mod:`cocarry.system.rerun_log`). The figure is schematic (it does not enter the
simulation, whose human is a point mass at the hand): at the start the shoulder is
:data:`SHOULDER_UP` above and :data:`SHOULDER_BACK` beyond the hand (away from the robot's base,
in the horizontal plane), :data:`SHOULDER_SIDE` to the side; the shoulder then follows the hand's
horizontal motion through a first-order lag of :data:`FOLLOW_TAU` seconds (the human walks with
the object, a little behind it), at a constant height. The elbow is the two-link inverse
kinematics of the shoulder–hand distance, bent downwards and outwards; a hand beyond the arm's
reach (longer than ``UPPER_ARM + FOREARM``) gets a straight arm pointing at it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["FOREARM", "HumanFigure", "UPPER_ARM", "human_figure"]

UPPER_ARM = 0.31
"""Shoulder -> elbow [m]."""
FOREARM = 0.30
"""Elbow -> grip [m]."""
SHOULDER_UP = 0.42
SHOULDER_BACK = 0.30
SHOULDER_SIDE = 0.10
TORSO = 0.50
"""Neck -> hip [m]."""
HALF_SHOULDERS = 0.19
FOLLOW_TAU = 0.4


class HumanFigure:
    """Key points of the figure, each ``(n, 3)`` [m, base frame]: ``shoulder``, ``elbow``,
    ``hand``, ``neck`` (the top of the torso, between the shoulders), ``hip`` and ``head``
    (the head's centre)."""

    def __init__(self, **points):
        for k, v in points.items():
            setattr(self, k, v)

    def arm_strip(self) -> np.ndarray:
        """``(n, 5, 3)``: hip -> neck -> shoulder -> elbow -> hand, one polyline per sample."""
        return np.stack([self.hip, self.neck, self.shoulder, self.elbow, self.hand], axis=1)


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
    # the body's horizontal position: a first-order lag of the hand's (exact discretisation)
    body = np.empty((n, 2))
    body[0] = h0[:2]
    dt = np.diff(t) if n > 1 else np.zeros(0)
    a = np.exp(-np.clip(dt, 0.0, None) / FOLLOW_TAU)
    for k in range(1, n):
        body[k] = a[k - 1] * body[k - 1] + (1.0 - a[k - 1]) * hand[k, :2]
    shoulder = np.empty((n, 3))
    shoulder[:, :2] = body + SHOULDER_BACK * away[:2] + SHOULDER_SIDE * side[:2]
    shoulder[:, 2] = h0[2] + SHOULDER_UP
    elbow = _elbow(shoulder, hand, side)
    neck = shoulder - HALF_SHOULDERS * side
    hip = neck - np.array([0.0, 0.0, TORSO]) + 0.05 * away
    head = neck + np.array([0.0, 0.0, 0.16])
    return HumanFigure(shoulder=shoulder, elbow=elbow, hand=hand, neck=neck, hip=hip, head=head)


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
