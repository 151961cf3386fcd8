"""Naive baselines every predictor must beat: hold-position and constant velocity
(compiled: :mod:`cocarry.core.pred_basic`)."""

from __future__ import annotations

from .. import DEFAULT_DT
from ..core import pred_basic as core
from ..errors import CocarryError
from ._base import OnlinePredictor

__all__ = ["ConstantVelocity", "HoldPosition"]


class HoldPosition(OnlinePredictor):
    """``x̂(t + H | t) = x(t)``."""

    name = "hold"

    def __init__(self, horizon: int, dt: float = DEFAULT_DT):
        super().__init__(horizon, dt)
        self._build("hold", core.HOLD_PARAMS, core.HOLD_STATE)


class ConstantVelocity(OnlinePredictor):
    """``x̂(t + H | t) = x(t) + H · (x(t) − x(t − w)) / w``: velocity from a ``window``-sample
    difference (``window = 1`` is the plain last-step velocity; larger windows average noise)."""

    name = "cv"

    def __init__(self, horizon: int, dt: float = DEFAULT_DT, window: int = 1):
        super().__init__(horizon, dt)
        if isinstance(window, bool) or int(window) != window or window < 1:
            raise CocarryError(f"window: must be an integer >= 1 (samples), got {window!r}")
        self.window = int(window)
        self._build("cv", core.CV_PARAMS, core.CV_STATE, window=self.window,
                    hist=(self.window + 1, 3))
