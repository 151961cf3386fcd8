"""The thesis' four minimum-jerk trajectories (thesis Table 3.1).

All start and end at rest (zero velocity and acceleration). ``mjt3`` is planar: ``x`` and ``y``
visit (2, 0) and (1, √3) — the corners of an equilateral triangle with side 2 m.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import CocarryError
from .minjerk import MinimumJerkTrajectory

__all__ = ["PRESETS", "preset", "preset_names"]

PRESETS: dict[str, dict] = {
    "mjt1": {
        "waypoints": [[-0.25, 0.0, 0.25], [0.25, 0.0, 0.4]],
        "times": [0.0, 5.0],
    },
    "mjt2": {
        "waypoints": [[-0.25, 0.0, 0.25], [0.25, 0.0, 0.4]],
        "times": [0.0, 2.0],
    },
    "mjt3": {
        "waypoints": [
            [0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [1.0, math.sqrt(3.0), 0.0], [0.0, 0.0, 0.0]
        ],
        "times": [0.0, 4.0, 8.0, 12.0],
    },
    "mjt4": {
        "waypoints": [[-0.4, 0.1, 0.5], [-0.1, -0.35, 0.2], [0.3, 0.05, 0.7]],
        "times": [0.0, 7.0, 13.0],
    },
}
"""Waypoints [m] and times [s] of thesis Table 3.1."""


def preset_names() -> list[str]:
    """Names of the thesis trajectories: ``['mjt1', 'mjt2', 'mjt3', 'mjt4']``."""
    return list(PRESETS)


def preset(name: str) -> MinimumJerkTrajectory:
    """The thesis trajectory ``name`` (``'mjt1'`` … ``'mjt4'``) as a 3-D minimum-jerk trajectory."""
    key = str(name).lower()
    if key not in PRESETS:
        raise CocarryError(f"unknown trajectory preset {name!r}; choose from {preset_names()}")
    spec = PRESETS[key]
    return MinimumJerkTrajectory(np.array(spec["waypoints"]), np.array(spec["times"]))
