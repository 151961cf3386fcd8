"""Energy tank (Ferraguti, Secchi & Fantuzzi, 2013/2015) and parameter rate limiting.

The admittance offset dynamics ``M dv + D v + K x = f`` store
``H = 1/2 v^T M v + 1/2 x^T K x`` (+ the rotational analogue ``1/2 w^T M_o w + 2 eps^T K_o eps``).
Over one step, with the requested parameters, the virtual system would exchange with the tank

    E_step = dt * v_mid^T D v_mid           (dissipated: > 0 fills the tank; < 0 if D is not PSD)
             - 1/2 x^T (K_new - K_old) x    (raising stiffness at an offset injects energy)
             - 1/2 v^T (M_new - M_old) v    (raising mass at a speed injects energy)

(the implicit-midpoint integrator makes the first term exact). The tank level ``T`` is updated
by ``T += E_step`` (filling capped at ``T_max``; only a fraction ``fill_fraction`` of
dissipation is stored). If the update would take ``T`` below ``T_min`` the step is taken with
*passive* parameters instead (damping projected to ``>= passive_damping``, mass and stiffness
kept at their previous values); until the tank is refilled above ``T_enable`` (hysteresis,
avoids chattering) only requested steps that take no energy are accepted. Hence ``H + T`` can
only grow by the work of the external wrench: the controller is passive for any parameter
schedule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import positive
from ..errors import CocarryError


@dataclass
class EnergyTank:
    """Tank state and settings (energies in J).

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

    def __post_init__(self):
        for name in ("initial", "t_min", "t_max", "t_enable", "passive_damping",
                     "passive_rot_damping"):
            positive(getattr(self, name), name, allow_zero=True)
        positive(self.fill_fraction, "fill_fraction", allow_zero=True)
        if not self.t_min <= self.t_enable <= self.t_max or self.initial > self.t_max:
            raise CocarryError("EnergyTank: need t_min <= t_enable <= t_max and initial <= t_max")
        if self.fill_fraction > 1:
            raise CocarryError("fill_fraction: must be in [0, 1]")
        self.level = float(self.initial)
        self.passive = False           # currently in passive fallback
        self.n_fallback = 0            # cycles run with passive parameters

    def reset(self) -> None:
        self.level = float(self.initial)
        self.passive = False
        self.n_fallback = 0

    def can_pay(self, energy_step: float) -> bool:
        """Whether a step exchanging ``energy_step`` (J, > 0 fills) may be taken.

        In passive fallback only steps that do not take energy are allowed.
        """
        if self.passive:
            return energy_step >= 0.0
        return self.level + energy_step >= self.t_min

    def update(self, energy_step: float, fallback: bool) -> None:
        """Book the step's exchange; ``fallback`` tells that passive parameters were used."""
        if energy_step > 0:
            energy_step *= self.fill_fraction
        self.level = min(self.t_max, self.level + energy_step)
        if fallback:
            self.n_fallback += 1
            if not self.passive:
                self.passive = True
        if self.passive and self.level >= self.t_enable:
            self.passive = False


def passive_projection(D: np.ndarray, floor: float) -> np.ndarray:
    """Symmetric matrix with eigenvalues raised to at least ``floor`` (same eigenvectors)."""
    if D[0, 1] == 0 and D[0, 2] == 0 and D[1, 2] == 0:          # diagonal: cheap path
        return np.diag(np.maximum(np.diag(D), floor))
    w, V = np.linalg.eigh(D)
    return (V * np.maximum(w, floor)) @ V.T


@dataclass
class RateLimiter:
    """Bound how fast parameter matrices may change (element-wise, units per second).

    ``None`` disables a limit; a rate must otherwise be finite and > 0. Defaults are generous
    (a full range change in ~0.1 s) and remove single-sample jumps of online estimators.

    Diagonal matrices are limited element by element (each axis moves at its own pace).
    Otherwise the whole change is scaled by one factor so that no element exceeds its rate:
    clamping elements independently can leave the set of positive (semi)definite matrices even
    when both ends are inside it (tested), while a point on the segment between two definite
    matrices is definite (the set is convex). Limited parameters therefore keep the
    definiteness of the current and requested ones.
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
        """The (3, 3) matrix one step of ``dt`` from ``current`` towards ``requested``."""
        rate = getattr(self, name)
        if rate is None:
            return requested
        step = rate * dt
        delta = requested - current
        big = float(np.abs(delta).max())
        if big <= step:
            return requested
        if _is_diagonal(current) and _is_diagonal(requested):
            return current + np.minimum(np.maximum(delta, -step), step)
        return current + (step / big) * delta


    def limit_diag(self, name: str, current, requested, dt: float):
        """:meth:`limit` for diagonal matrices given as 3-float diagonals (the same floats).

        Returns ``None`` when ``requested`` is within one step (take it as is), else the
        limited diagonal as a list.
        """
        rate = getattr(self, name)
        if rate is None:
            return None
        step = rate * dt
        d0, d1, d2 = (requested[0] - current[0], requested[1] - current[1],
                      requested[2] - current[2])
        if max(abs(d0), abs(d1), abs(d2)) <= step:
            return None
        return [current[0] + min(max(d0, -step), step), current[1] + min(max(d1, -step), step),
                current[2] + min(max(d2, -step), step)]


def _is_diagonal(M: np.ndarray) -> bool:
    return M[0, 1] == 0 and M[0, 2] == 0 and M[1, 2] == 0 and M[1, 0] == 0 and \
        M[2, 0] == 0 and M[2, 1] == 0
