"""``human-inverse``: the human's intended position from the arm model, inverted (compiled:
:mod:`cocarry.core.pred_human`)."""

from __future__ import annotations

import numpy as np

from .. import DEFAULT_DT
from .._validation import positive
from ..core import pred_human as core
from ..errors import CocarryError
from ._base import OnlinePredictor

__all__ = ["HumanModelInverse"]


class HumanModelInverse(OnlinePredictor):
    """``human-inverse``: the human's intended position from the arm model, inverted.

    The human's force on the object is ``f_h = K_h (x_h − x) + D_h (ẋ_h − ẋ) − M_h ẍ``
    (thesis eq. 3.1, hand at the object's end, rigidly translated to the TCP). With the lag
    ``e = x_h − x`` this is the first-order system ``K_h e + D_h ė = f_h + M_h ẍ``, so ``e`` is
    ``(f_h + M_h ẍ) / K_h`` through the low-pass ``1 / (1 + s D_h / K_h)``, integrated exactly
    per sample. The robot does not measure ``f_h`` but the force the object passes to the
    flange, ``f ≈ f_h − m_o ẍ``; ``acc_mass`` (``M_h + m_o``) times a measured acceleration
    (twice differenced TCP position, low-passed at ``acc_cutoff`` [Hz]) is added back, scaled by
    ``acc_gain`` (0 = static inversion: ``K_h e + D_h ė = f``).

    ``step(x, f)`` returns ``x̂_h(t + H dt) = x + e + (ẋ + ė) H dt``: the TCP position the human
    intends, ``horizon`` samples ahead along its current velocity (``horizon`` 0: the intended
    position now).

    ``stiffness``, ``damping``: the human's ``K_h`` [N/m], ``D_h`` [N·s/m] (per axis or one
    value). In the simulation these are the *ground-truth* values of the simulated human unless
    an estimate is supplied — rows of the assistance table that use it say so.
    """

    name = "human-inverse"
    min_horizon = 0

    def __init__(self, horizon: int = 1, dt: float = DEFAULT_DT, stiffness=400.0,
                 damping=40.0, acc_mass=0.0, acc_gain: float = 1.0, acc_cutoff: float = 10.0):
        super().__init__(horizon, dt)
        try:
            K = np.broadcast_to(np.asarray(stiffness, float), (3,)).copy()
            D = np.broadcast_to(np.asarray(damping, float), (3,)).copy()
            m = float(acc_mass) * float(acc_gain)
        except (TypeError, ValueError) as exc:
            raise CocarryError(f"human-inverse: stiffness and damping must be one value or "
                               f"three, acc_mass and acc_gain numbers ({exc})") from None
        if not (np.all(np.isfinite(K)) and np.all(K > 0)
                and np.all(np.isfinite(D)) and np.all(D > 0)):
            raise CocarryError(f"human-inverse: stiffness and damping must be positive, got "
                               f"{K.tolist()}, {D.tolist()}")
        if not np.isfinite(m) or m < 0:
            raise CocarryError(f"human-inverse: acc_mass x acc_gain must be >= 0, got {m}")
        self.K, self.D, self.acc_mass = K, D, m
        cutoff = positive(acc_cutoff, "acc_cutoff")
        # the lag's exact discretisation (input held over the sample) and the acceleration
        # filter's coefficient
        self._build("human-inverse", core.HI_PARAMS, core.HI_STATE,
                    c=1.0 - np.exp(-K * self.dt / D), inv_k=1.0 / K, acc_mass=m,
                    beta=1.0 - float(np.exp(-2 * np.pi * cutoff * self.dt)))

    def reset(self, x0=None) -> None:
        """Start a new run at the TCP position ``x0`` (3,) (default: the origin)."""
        super().reset(np.zeros(3) if x0 is None else x0)

    @property
    def e(self) -> np.ndarray:
        """The estimated lag ``x_h − x`` of the human's hand behind the TCP [m]."""
        return core.HI_STATE.get(self._s, "e")
