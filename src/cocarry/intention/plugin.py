"""Your own predictor in the 500 Hz loop: any object with the online interface, by object or by
name.

An object implementing the documented interface (``docs/architecture.md``)::

    horizon: int                       # samples ahead (the pipeline uses *this* horizon)
    reset(x0) -> None                  # x0 (3,) [m], base frame, at rest
    step(x, f) -> (3,)                 # TCP position x (3,) [m], human force f (3,) [N]
                                       # -> predicted position at t + horizon [m]

runs in the compiled cycle through :class:`ObjectPredictor`, a Python-only
:class:`~cocarry.intention.OnlinePredictor` (``python`` kind): the cycle calls it back through a
``ctypes`` callback, exactly like ``sbl``. Optionally the object reports its estimate of the
intended motion *now*: ``reports_rates = True`` with ``velocity`` / ``acceleration`` (3,)
attributes read after every step (for ``predictor.use = "rates"``).

Use it with ``run_scenario(scen, predictor=obj)``, or register a factory so that a scenario's
``[predictor] name`` finds it (``cocarry.intention.register_predictor``, docs/api.md).
"""

from __future__ import annotations

import numpy as np

from .. import DEFAULT_DT
from .._plugins import check_object_dt
from ..core.pred_common import OUT
from ..errors import CocarryError
from ._base import OnlinePredictor

__all__ = ["ObjectPredictor", "as_online_predictor"]

_X_HAT = OUT.ix.x_hat


class ObjectPredictor(OnlinePredictor):
    """An :class:`OnlinePredictor` that calls a user object's ``reset`` / ``step``.

    ``horizon`` is the object's. An exception raised by the object inside the compiled cycle
    cannot propagate through the C callback: the first one is kept in :attr:`error` (the
    prediction of that sample is NaN, i.e. no lead) and :func:`cocarry.system.run_scenario`
    stops the run and raises it as a :class:`CocarryError`."""

    min_horizon = 0

    def __init__(self, obj, dt: float = DEFAULT_DT, name: str | None = None):
        for attr in ("reset", "step"):
            if not callable(getattr(obj, attr, None)):
                raise CocarryError(f"predictor object {obj!r}: has no {attr}() method (the "
                                   "interface is horizon, reset(x0), step(x, f) -> x_hat)")
        if not hasattr(obj, "horizon"):
            raise CocarryError(f"predictor object {obj!r}: has no horizon attribute (samples "
                               "ahead)")
        super().__init__(obj.horizon, dt)
        self.obj = obj
        self.name = name or getattr(obj, "name", None) or type(obj).__name__
        self.reports_rates = bool(getattr(obj, "reports_rates", False))
        self.error: BaseException | None = None

    def _reset(self, x0: np.ndarray) -> None:
        self.obj.reset(x0)

    def _callback_reset(self, x0) -> None:
        self.error = None
        try:                            # called back by the compiled cycle: keep the error
            self._reset(x0)
        except Exception as exc:        # noqa: BLE001 - kept and re-raised after the loop
            self.error = exc

    def _step(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:
        xh = np.asarray(self.obj.step(x, f), dtype=float)
        if xh.shape != (3,):
            raise CocarryError(f"predictor {self.name!r}: step() returned shape {xh.shape}, "
                               "expected (3,)")
        if self.reports_rates:
            self.velocity = np.asarray(self.obj.velocity, dtype=float)
            self.acceleration = np.asarray(self.obj.acceleration, dtype=float)
        return xh

    def _callback_step(self, x, f, out) -> None:
        if out is self._out:            # called from Python (step, predict_batch): raise
            super()._callback_step(x, f, out)
            return
        try:                            # called back by the compiled cycle: keep the error
            super()._callback_step(x, f, out)
        except Exception as exc:        # noqa: BLE001 - kept and re-raised after the loop
            if self.error is None:
                self.error = exc
            out[:] = 0.0
            out[_X_HAT] = np.nan

    def raise_error(self) -> None:
        """Raise the kept exception of a step as a :class:`CocarryError` (none: nothing)."""
        if self.error is not None:
            raise CocarryError(f"predictor {self.name!r} raised in reset() or step(): "
                               f"{type(self.error).__name__}: {self.error}") from self.error


def as_online_predictor(obj, dt: float = DEFAULT_DT, name: str | None = None) -> OnlinePredictor:
    """``obj`` itself if it is a cocarry :class:`OnlinePredictor`, else an
    :class:`ObjectPredictor` calling it. An object with a ``dt`` must have the loop's ``dt``."""
    check_object_dt("predictor", obj, dt)
    if isinstance(obj, OnlinePredictor):
        return obj
    return ObjectPredictor(obj, dt, name=name)
