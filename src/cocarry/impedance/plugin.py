"""Your own impedance estimator in the 500 Hz loop: any object with the online interface.

The interface (``docs/architecture.md``)::

    reset() -> None
    step(x, f) -> ImpedanceEstimate | None   # TCP position x (3,) [m], human force f (3,) [N];
                                             # None (or a missing mass/damping/stiffness):
                                             # no estimate, the admittance keeps its values

The estimate is anything with ``mass``, ``damping``, ``stiffness`` (3,) attributes (SI, per
axis; :class:`~cocarry.impedance.ImpedanceEstimate`). :class:`ObjectEstimator` wraps the object
as a Python-only :class:`~cocarry.impedance.base.OnlineEstimator` (``python`` kind) that the
compiled cycle calls back, like ``iefd`` and ``bayes``. Use it with
``run_scenario(scen, estimator=obj)`` or register a factory by name
(``cocarry.impedance.register_estimator``, docs/api.md).
"""

from __future__ import annotations

from .. import DEFAULT_DT
from .._plugins import check_object_dt
from ..errors import CocarryError
from .base import OnlineEstimator

__all__ = ["ObjectEstimator", "as_online_estimator"]


class ObjectEstimator(OnlineEstimator):
    """An :class:`OnlineEstimator` that calls a user object's ``reset`` / ``step``.

    An exception raised by the object inside the compiled cycle is kept in :attr:`error` (that
    sample gives no estimate) and :func:`cocarry.system.run_scenario` stops the run and raises
    it as a :class:`CocarryError`."""

    def __init__(self, obj, dt: float = DEFAULT_DT, name: str | None = None):
        for attr in ("reset", "step"):
            if not callable(getattr(obj, attr, None)):
                raise CocarryError(f"estimator object {obj!r}: has no {attr}() method (the "
                                   "interface is reset(), step(x, f) -> ImpedanceEstimate)")
        super().__init__(dt)
        self.obj = obj
        self.name = name or getattr(obj, "name", None) or type(obj).__name__
        self.error: BaseException | None = None

    def _reset(self) -> None:
        self.obj.reset()

    def _callback_reset(self) -> None:
        self.error = None
        try:                            # called back by the compiled cycle: keep the error
            self._reset()
        except Exception as exc:        # noqa: BLE001 - kept and re-raised after the loop
            self.error = exc

    def _step(self, x, f):
        est = self.obj.step(x, f)
        if est is not None:
            for attr in ("mass", "damping", "stiffness"):
                if not hasattr(est, attr):
                    raise CocarryError(f"estimator {self.name!r}: step() returned "
                                       f"{type(est).__name__} without {attr!r} (expected an "
                                       "ImpedanceEstimate or None)")
        return est

    def _callback_step(self, x, f, out) -> None:
        try:                            # called back by the compiled cycle: keep the error
            super()._callback_step(x, f, out)
        except Exception as exc:        # noqa: BLE001 - kept and re-raised after the loop
            if self.error is None:
                self.error = exc
            out[:] = 0.0                # no estimate this sample

    def raise_error(self) -> None:
        """Raise the kept exception of a step as a :class:`CocarryError` (none: nothing)."""
        if self.error is not None:
            raise CocarryError(f"estimator {self.name!r} raised in reset() or step(): "
                               f"{type(self.error).__name__}: {self.error}") from self.error


def as_online_estimator(obj, dt: float = DEFAULT_DT, name: str | None = None) -> OnlineEstimator:
    """``obj`` itself if it is a cocarry :class:`OnlineEstimator`, else an
    :class:`ObjectEstimator` calling it. An object with a ``dt`` must have the loop's ``dt``."""
    check_object_dt("estimator", obj, dt)
    if isinstance(obj, OnlineEstimator):
        return obj
    return ObjectEstimator(obj, dt, name=name)
