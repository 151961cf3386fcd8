"""Naive baselines every predictor must beat: hold-position and constant velocity."""

from __future__ import annotations

import numpy as np

from .. import DEFAULT_DT
from ..errors import CocarryError
from ._base import OnlinePredictor, Ring

__all__ = ["ConstantVelocity", "HoldPosition"]


class HoldPosition(OnlinePredictor):
    """``x̂(t + H | t) = x(t)``."""

    name = "hold"

    def _reset(self, x0):
        pass

    def _step(self, x, f):
        return x.copy()


class ConstantVelocity(OnlinePredictor):
    """``x̂(t + H | t) = x(t) + H · (x(t) − x(t − w)) / w``: velocity from a ``window``-sample
    difference (``window = 1`` is the plain last-step velocity; larger windows average noise)."""

    name = "cv"

    def __init__(self, horizon: int, dt: float = DEFAULT_DT, window: int = 1):
        super().__init__(horizon, dt)
        if int(window) != window or window < 1:
            raise CocarryError(f"window: must be an integer >= 1 (samples), got {window!r}")
        self.window = int(window)

    def _reset(self, x0):
        self._hist = Ring(self.window + 1, x0)

    def _step(self, x, f):
        self._hist.push(x)
        v = (x - self._hist.last(self.window)) / self.window
        return x + self.horizon * v
