"""Energy tank and parameter rate limiting: the settings (the computation is in
:mod:`cocarry.core.admittance`, which documents the tank's energy balance).

:class:`EnergyTank` and :class:`RateLimiter` are validated settings that an
:class:`~cocarry.control.AdmittanceController` packs into its core arrays; the tank's state
(``level``, ``passive``, ``n_fallback``) lives in the controller's state array and is read
through the tank once the controller owns it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import positive
from ..core.admittance import STATE, passive_projection, rate_limited
from ..errors import CocarryError

__all__ = ["EnergyTank", "RateLimiter", "passive_projection"]


@dataclass
class EnergyTank:
    """Tank settings (energies in J).

    initial: starting level; t_min: empty threshold; t_max: cap; t_enable: level needed to
    leave passive fallback; fill_fraction: share of dissipated energy stored (Ferraguti's sigma).
    passive_damping / passive_rot_damping: minimum damping [N s/m], [N m s/rad] used when the
    tank cannot pay.
    """

    initial: float = 1.0
    t_min: float = 0.01
    t_max: float = 2.0
    t_enable: float = 0.1
    fill_fraction: float = 1.0
    passive_damping: float = 10.0
    passive_rot_damping: float = 1.0
    _state: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        for name in ("initial", "t_min", "t_max", "t_enable", "passive_damping",
                     "passive_rot_damping"):
            positive(getattr(self, name), name, allow_zero=True)
        positive(self.fill_fraction, "fill_fraction", allow_zero=True)
        if not self.t_min <= self.t_enable <= self.t_max or self.initial > self.t_max:
            raise CocarryError("EnergyTank: need t_min <= t_enable <= t_max and initial <= t_max")
        if self.fill_fraction > 1:
            raise CocarryError("fill_fraction: must be in [0, 1]")

    def _get(self, key: str, default):
        return default if self._state is None else STATE.get(self._state, key)

    @property
    def level(self) -> float:
        """Tank energy [J] (the controller's state; ``initial`` before one owns the tank)."""
        return float(self._get("tank_level", self.initial))

    @property
    def passive(self) -> bool:
        """In passive fallback (only steps that take no energy are accepted)."""
        return bool(self._get("tank_passive", 0.0))

    @property
    def n_fallback(self) -> int:
        """Cycles run with passive parameters since the last reset."""
        return int(self._get("tank_n_fallback", 0.0))


@dataclass
class RateLimiter:
    """Bound how fast parameter matrices may change (element-wise, units per second).

    ``None`` disables a limit; a rate must otherwise be finite and > 0. Defaults are generous
    (a full range change in ~0.1 s) and remove single-sample jumps of online estimators.

    Diagonal matrices are limited element by element (each axis moves at its own pace).
    Otherwise the whole change is scaled by one factor so that no element exceeds its rate:
    clamping elements independently can leave the set of positive (semi)definite matrices even
    when both ends are inside it, while a point on the segment between two definite matrices is
    definite (the set is convex). Limited parameters therefore keep the definiteness of the
    current and requested ones.
    """

    mass: float | None = 100.0           # kg/s
    damping: float | None = 2000.0       # (N s/m)/s
    stiffness: float | None = 5000.0     # (N/m)/s
    rot_mass: float | None = 20.0        # (kg m^2)/s
    rot_damping: float | None = 200.0
    rot_stiffness: float | None = 500.0

    def __post_init__(self):
        for name in ("mass", "damping", "stiffness", "rot_mass", "rot_damping",
                     "rot_stiffness"):
            v = getattr(self, name)
            if v is not None:
                setattr(self, name, positive(v, name))

    def limit(self, name: str, current: np.ndarray, requested: np.ndarray, dt: float):
        """The (3, 3) matrix one step of ``dt`` from ``current`` towards ``requested`` (the
        controller's own rule, :func:`cocarry.core.admittance.rate_limited`)."""
        rate = getattr(self, name)
        if rate is None:
            return np.array(requested, dtype=float)
        return rate_limited(np.array(current, dtype=float), np.array(requested, dtype=float),
                            float(rate) * float(dt))
