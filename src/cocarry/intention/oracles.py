"""Ground-truth "predictors" of the simulation: the human's true intended motion (``oracle``)
and the free-hand motion along which the human pushes nothing (``oracle-freehand``). Upper
bounds for any intention predictor; never available on a real robot. Compiled:
:mod:`cocarry.core.pred_oracle` (a table lookup per sample).

The caller (``cocarry.system.components.make_predictor_or_none``, from a scenario) gives the
intended motion sampled on the control grid — row ``j`` at ``j dt`` after the motion starts —
and the start delay; this package knows nothing of scenarios.
"""

from __future__ import annotations

import numpy as np

from .._validation import as_samples, positive
from ..core import pred_oracle as core
from ..errors import CocarryError
from ._base import OnlinePredictor

__all__ = ["FreeHandOracle", "IntentionOracle"]


def _table(name: str, *columns) -> list[np.ndarray]:
    arrs = [as_samples(c, f"{name}: {k}", n_axes=3) for k, c in columns]
    n = {a.shape[0] for a in arrs}
    if len(n) != 1 or 0 in n:
        raise CocarryError(f"{name}: {', '.join(k for k, _ in columns)} must be non-empty "
                           f"(n, 3) arrays of one length, got "
                           f"{', '.join(str(a.shape) for a in arrs)}")
    return arrs


class IntentionOracle(OnlinePredictor):
    """``oracle``: the simulated human's *true* intended motion.

    ``position``, ``velocity``, ``acceleration``: the intended TCP motion ``(n, 3)`` [m, m/s,
    m/s²], row ``j`` at ``j dt`` after the motion starts (zero rates where it does not move);
    ``start_delay`` [s] from the run's start to the motion's (rounded to samples). At sample
    ``k`` after :meth:`reset` the motion is at row ``j = k − delay`` (the first row before the
    start, the last after the end); reports that row's velocity and acceleration (zero outside
    the motion) as ``velocity`` / ``acceleration`` (for ``predictor.use = "rates"``) and
    returns ``x`` moved by the intended displacement over the horizon.
    """

    name = "oracle"
    reports_rates = True

    def __init__(self, horizon: int, dt: float, position=None, velocity=None,
                 acceleration=None, start_delay: float = 0.0):
        super().__init__(horizon, dt)
        if position is None or velocity is None or acceleration is None:
            raise CocarryError(f"{self.name}: needs the intended motion (position, velocity, "
                               "acceleration sampled on the control grid)")
        pos, vel, acc = _table(self.name, ("position", position), ("velocity", velocity),
                               ("acceleration", acceleration))
        self._make(pos, vel, acc, start_delay)

    def _make(self, pos, vel, acc, start_delay) -> None:
        self.start_delay = positive(start_delay, "start_delay", allow_zero=True)
        table = np.hstack([pos, vel, acc])
        self._build("oracle", core.ORACLE_PARAMS, core.ORACLE_STATE,
                    delay=int(round(self.start_delay / self.dt)), table=table.shape)
        core.ORACLE_PARAMS.set(self._p, "table", table)

    def reset(self, x0=None) -> None:
        """Back to the start of the run (sample 0; ``x0`` is not needed)."""
        super().reset(np.zeros(3) if x0 is None else x0)

    @property
    def table(self) -> np.ndarray:
        """The motion ``(n, 9)``: position, velocity, acceleration per sample (a copy)."""
        return core.ORACLE_PARAMS.get(self._p, "table")


class FreeHandOracle(IntentionOracle):
    """``oracle-freehand``: the motion of the human's hand if nothing held it (ground truth).

    With the arm model ``f = K_h (x_h − x) + D_h (ẋ_h − ẋ) − M_h ẍ`` the force on the object
    is zero exactly when the object moves along the *free-hand* trajectory ``x_f``, the
    solution of ``M_h ẍ + D_h (ẋ − ẋ_h) + K_h (x − x_h) = 0`` from rest at the start of the
    intended path ``x_h`` — not along ``x_h`` itself (following ``x_h`` makes the object
    accelerate the human's own hand, ``f = −M_h ẍ_h``). Computed once at construction, per
    axis (``scipy.signal.lsim``, the input linear between samples) from the intended
    ``position`` and ``velocity`` (as :class:`IntentionOracle`) held at their end for
    ``settle`` more seconds (the hand settles in ~0.5 s for the nominal human), with the
    human's ``mass``, ``damping``, ``stiffness`` (per axis or one value). Reports ``velocity``
    / ``acceleration`` like :class:`IntentionOracle`; it is the floor of the assistance
    experiment, never something a robot can know.
    """

    name = "oracle-freehand"

    def __init__(self, horizon: int, dt: float, position=None, velocity=None,
                 start_delay: float = 0.0, mass=None, damping=None, stiffness=None,
                 settle: float = 2.0):
        from scipy.signal import lsim

        OnlinePredictor.__init__(self, horizon, dt)
        if position is None or velocity is None:
            raise CocarryError(f"{self.name}: needs the intended motion (position, velocity "
                               "sampled on the control grid)")
        pos, vel = _table(self.name, ("position", position), ("velocity", velocity))
        if mass is None or damping is None or stiffness is None:
            raise CocarryError(f"{self.name}: needs the human's mass, damping and stiffness")
        try:
            M, D, K = (np.broadcast_to(np.asarray(v, float), (3,)).copy()
                       for v in (mass, damping, stiffness))
        except (TypeError, ValueError) as exc:
            raise CocarryError(f"{self.name}: mass, damping, stiffness must be one value or "
                               f"three ({exc})") from None
        if not all(np.all(np.isfinite(v)) and np.all(v > 0) for v in (M, D, K)):
            raise CocarryError(f"{self.name}: mass, damping and stiffness must be positive, "
                               f"got {M.tolist()}, {D.tolist()}, {K.tolist()}")
        extra = int(np.ceil(positive(settle, "settle", allow_zero=True) / self.dt))
        xh = np.vstack([pos, np.repeat(pos[-1:], extra, axis=0)])
        vh = np.vstack([vel, np.zeros((extra, 3))])
        tau = np.arange(len(xh)) * self.dt
        xf, vf = np.empty_like(xh), np.empty_like(xh)
        for i in range(3):
            A = [[0.0, 1.0], [-K[i] / M[i], -D[i] / M[i]]]
            B = [[0.0, 0.0], [K[i] / M[i], D[i] / M[i]]]
            if len(tau) > 1:
                _, _, xs = lsim((A, B, np.eye(2), np.zeros((2, 2))),
                                np.column_stack([xh[:, i], vh[:, i]]), tau,
                                X0=[xh[0, i], 0.0], interp=True)
            else:
                xs = np.array([[xh[0, i], 0.0]])
            xf[:, i], vf[:, i] = xs[:, 0], xs[:, 1]
        af = (D * (vh - vf) + K * (xh - xf)) / M
        self._make(xf, vf, af, start_delay)
