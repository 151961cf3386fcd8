"""``variable-damping``: the user-intent damping law of Bitz et al. (thesis eqs. 3.31–3.32, 3.35).

Not an estimator: a heuristic that sets the admittance damping from the "user intent"
``p = ẋ ẍ`` (per axis): lower damping while the human accelerates the object (``p > 0``), higher
while it decelerates (``p < 0``)::

    b(p) = −b_lb + 2 b_lb / (1 + exp(−k_p p)) + b_c      p ≥ 0
    b(p) =  b_ub − 2 b_ub / (1 + exp(−k_n p)) + b_c      p < 0

with ``k_p = ln((1+s)/(1−s)) / p_max`` and ``k_n = ln((1−s)/(1+s)) / p_min``. Note: the thesis
prints eq. 3.32 with the two logarithms swapped; with those signs ``b(p_max) = −s b_lb + b_c``
(damping *raised* on acceleration, the opposite of its own text). We use the signs that make the
stated defining points hold: ``b(0) = b_c``, ``b(p_max) = s b_lb + b_c``, ``b(p_min) = s b_ub +
b_c``; ``b`` stays in ``[b_lb + b_c, b_ub + b_c]`` for every input (derivation in
``docs/impedance.md``).

The stiffness that keeps the admittance critically damped is ``k = d² / (4 m)`` (eq. 3.35, from
eq. 4.5 with ζ = 1). With Table 3.8's ``b_lb = −20`` the damping can be negative: an admittance
with negative damping is not passive, so a controller using it needs an energy tank (or must clip
at zero); :attr:`VariableDamping.damping_lower_bound` gives the bound it must be prepared for.
Velocity and acceleration come from a causal filtered differentiator (2nd-order Butterworth low
pass on position, then backward differences).

The computation is :mod:`cocarry.core.est_vd` (compiled); this module validates the settings,
designs the filter, owns the core arrays and runs the core over recordings (:func:`user_intent`,
:meth:`VariableDamping.run`), so the online step, the batch helpers and the compiled 500 Hz cycle
share one implementation.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from .. import DEFAULT_DT
from .._validation import as_array, in_range, positive
from ..core import est_vd as core
from ..core.est_common import OUT
from ..core.estimator import estimator_run
from ..errors import CocarryError
from .base import ImpedanceTrack, OnlineEstimator, check_xf, estimate_from_out

__all__ = ["VariableDamping", "critically_damped_stiffness", "damping_law", "user_intent"]

TABLE_3_8 = {"b_ub": 60.0, "b_lb": -20.0, "b_c": 0.0, "s": 0.95}
"""Thesis Table 3.8 (from Bitz et al.)."""

_O = OUT.ix
_ZERO3 = np.zeros(3)


def critically_damped_stiffness(damping, mass):
    """``k = d² / (4 m)`` (thesis eq. 3.35): the stiffness giving damping ratio 1 in eq. 4.5.

    Only defined for ``d >= 0``: with negative damping (Table 3.8's ``b_lb = −20`` allows it) the
    admittance ``m ẍ + d ẋ + k x`` has poles with positive real part for every ``k >= 0`` — no
    stiffness makes it critically damped (``d²/(4m)`` would give ζ = −1, a repeated unstable
    pole). Negative ``d`` raises :class:`CocarryError`; a controller scheduling negative damping
    must keep the admittance passive by other means (energy tank, or clipping ``d`` at 0, for
    which ``k = 0``). :meth:`VariableDamping.step` reports the stiffness of ``max(d, 0)``.
    """
    d = as_array(damping, "damping")
    m = as_array(mass, "mass")
    if np.any(m <= 0):
        raise CocarryError("mass: must be > 0")
    if np.any(d < 0):
        raise CocarryError(f"damping: must be >= 0 for a critically damped stiffness, got "
                           f"{d.min():.4g} N·s/m — no stiffness gives damping ratio 1 with "
                           "negative damping (non-passive admittance: use an energy tank, or "
                           "clip the damping at 0)")
    return d**2 / (4.0 * m)


def _gains(s, p_max, p_min):
    k_p = np.log((1 + s) / (1 - s)) / p_max
    k_n = np.log((1 - s) / (1 + s)) / p_min
    return k_p, k_n


def _check_range(p_max, p_min):
    p_max = as_array(p_max, "p_max")
    p_min = as_array(p_min, "p_min")
    if np.any(p_max <= 0) or np.any(p_min >= 0):
        raise CocarryError(f"p_max must be > 0 and p_min < 0, got {p_max}, {p_min}")
    return p_max, p_min


def damping_law(p, b_ub=60.0, b_lb=-20.0, b_c=0.0, s=0.95, p_max=0.1, p_min=-0.1):
    """Eq. 3.31 with the gains of eq. 3.32 (signs corrected, see the module docstring).

    ``p`` is the user intent ``ẋẍ`` [m²/s³] (any shape); ``p_max > 0`` and ``p_min < 0`` (scalars
    or per-axis arrays broadcasting with ``p``) are the largest and smallest intent of normal
    movements. Returns the damping [N·s/m], always within ``[b_lb + b_c, b_ub + b_c]``.
    """
    p = as_array(p, "user intent")
    b_ub, b_lb, b_c = float(b_ub), float(b_lb), float(b_c)
    _check_law(b_ub, b_lb, b_c, s)
    p_max, p_min = _check_range(p_max, p_min)
    k_p, k_n = _gains(s, p_max, p_min)
    try:
        p, k_p, k_n = np.broadcast_arrays(p, k_p, k_n)
    except ValueError:
        raise CocarryError(f"p_max/p_min: shapes {p_max.shape}, {p_min.shape} do not broadcast "
                           f"with the intent's {p.shape}") from None
    out = np.empty(p.size)
    core.damping_law_many(np.ascontiguousarray(p, float).ravel(),
                          b_ub, b_lb, b_c, np.ascontiguousarray(k_p, float).ravel(),
                          np.ascontiguousarray(k_n, float).ravel(), out)
    return out.reshape(p.shape) if p.ndim else float(out[0])


def _check_law(b_ub, b_lb, b_c, s):
    for name, v in (("b_ub", b_ub), ("b_lb", b_lb), ("b_c", b_c)):
        if not np.isfinite(v):
            raise CocarryError(f"{name}: must be finite, got {v}")
    if b_ub <= 0:
        raise CocarryError(f"b_ub: the upper bound must be > 0, got {b_ub}")
    if b_lb >= 0:
        raise CocarryError(f"b_lb: the lower bound must be < 0 (eq. 3.31), got {b_lb}")
    if b_c < 0:
        raise CocarryError(f"b_c: the constant (resting) damping must be >= 0 N·s/m, got {b_c}: "
                           "b(0) = b_c would be a non-passive admittance at rest")
    if not (0 < s < 1):
        raise CocarryError(f"s: the sensitivity must be in (0, 1), got {s}")


def user_intent(traj, cutoff: float = 10.0) -> np.ndarray:
    """``ẋ ẍ`` per axis ``(n, 3)`` from a trajectory's position, with the same causal
    filtered differentiator the online object uses (the core stepped over the recording)."""
    _, x, _, dt = check_xf(traj, need_force=False, min_samples=3)
    return VariableDamping(dt=dt, cutoff=cutoff)._intents(x)


class VariableDamping(OnlineEstimator):
    """Online variable damping (see the module docstring).

    Parameters
    ----------
    dt: sample time [s].
    b_ub, b_lb, b_c, s: Table 3.8 defaults 60, −20, 0, 0.95.
    p_max, p_min: ``(ẋẍ)max`` > 0 and ``(ẋẍ)min`` < 0 [m²/s³], scalar or per axis (defaults
        ±0.1, about a 0.3 m reach in 1.5 s); or use :meth:`calibrate`.
    mass: admittance mass [kg] used for the critically damped stiffness (default 1 kg, the
        thesis' choice for its minimum-jerk force).
    cutoff: low-pass cut-off [Hz] of the differentiator (default 10 Hz).
    """

    name = "variable-damping"

    def __init__(self, dt: float = DEFAULT_DT, b_ub: float = 60.0, b_lb: float = -20.0,
                 b_c: float = 0.0, s: float = 0.95, p_max=0.1, p_min=-0.1, mass=1.0,
                 cutoff: float = 10.0):
        super().__init__(dt)
        try:
            b_ub, b_lb, b_c, s = float(b_ub), float(b_lb), float(b_c), float(s)
        except (TypeError, ValueError):
            raise CocarryError(f"b_ub, b_lb, b_c, s: must be numbers, got {b_ub!r}, {b_lb!r}, "
                               f"{b_c!r}, {s!r}") from None
        _check_law(b_ub, b_lb, b_c, s)
        self.b_ub, self.b_lb, self.b_c, self.s = b_ub, b_lb, b_c, s
        try:
            m = np.broadcast_to(as_array(mass, "mass"), (3,)).astype(float)
        except ValueError:
            raise CocarryError(f"mass: expected a scalar or 3 values (per axis), got "
                               f"{mass!r}") from None
        if np.any(m <= 0):
            raise CocarryError(f"mass: must be > 0, got {mass}")
        self.mass = m
        cutoff = positive(cutoff, "cutoff")
        self.cutoff = in_range(cutoff, "cutoff", 1e-3, 0.45 / self.dt)
        sos = signal.butter(2, self.cutoff, "lowpass", fs=1 / self.dt, output="sos")
        self._build("variable-damping", core.VD_PARAMS, core.VD_STATE, b_ub=b_ub, b_lb=b_lb,
                    b_c=b_c, mass=m, sos=sos.shape, zi=(len(sos), 2), z=(len(sos), 2, 3))
        core.VD_PARAMS.view(self._p, "sos")[...] = sos
        core.VD_PARAMS.view(self._p, "zi")[...] = signal.sosfilt_zi(sos)
        self.set_range(p_max, p_min)
        self.reset()

    @property
    def damping_lower_bound(self) -> np.ndarray:
        """``b_lb + b_c`` per axis: the lowest damping this law can output (negative with the
        thesis' defaults — a controller must keep the admittance passive, e.g. energy tank)."""
        return np.full(3, self.b_lb + self.b_c)

    @property
    def damping_upper_bound(self) -> np.ndarray:
        """``b_ub + b_c`` per axis."""
        return np.full(3, self.b_ub + self.b_c)

    @property
    def intent(self) -> np.ndarray:
        """The user intent ``ẋẍ`` (3,) of the last sample [m²/s³] (0 after :meth:`reset`)."""
        return core.VD_STATE.get(self._s, "intent")

    def set_range(self, p_max, p_min) -> None:
        """Set ``(ẋẍ)max`` / ``(ẋẍ)min`` (scalars or ``(3,)``)."""
        pmax, pmin = _check_range(p_max, p_min)
        try:
            pmax = np.broadcast_to(pmax, (3,)).astype(float)
            pmin = np.broadcast_to(pmin, (3,)).astype(float)
        except ValueError:
            raise CocarryError(f"p_max/p_min: expected scalars or 3 values (per axis), got "
                               f"{p_max!r}, {p_min!r}") from None
        self.p_max, self.p_min = pmax, pmin
        k_p, k_n = _gains(self.s, pmax, pmin)
        core.VD_PARAMS.set(self._p, "k_p", k_p)
        core.VD_PARAMS.set(self._p, "k_n", k_n)

    def calibrate(self, traj, quantile: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Set ``p_max``/``p_min`` per axis from the intent of a recorded normal movement (its
        ``quantile`` of the positive / negative values; 1 = the extremes), measured with this
        object's differentiator. Axes without movement keep their current values. Returns
        ``(p_max, p_min)``. Resets the object."""
        q = in_range(quantile, "quantile", 0.5, 1.0)
        _, x, _, dt = check_xf(traj, need_force=False, min_samples=3)
        self._check_rate(dt)
        p = self._intents(x)
        pmax, pmin = self.p_max.copy(), self.p_min.copy()
        for j in range(3):
            pos, neg = p[:, j][p[:, j] > 0], p[:, j][p[:, j] < 0]
            if pos.size and np.quantile(pos, q) > 1e-9:
                pmax[j] = np.quantile(pos, q)
            if neg.size and np.quantile(neg, 1 - q) < -1e-9:
                pmin[j] = np.quantile(neg, 1 - q)
        self.set_range(pmax, pmin)
        return self.p_max, self.p_min

    def _check_rate(self, dt: float) -> None:
        if abs(dt - self.dt) > 1e-3 * self.dt:
            raise CocarryError(f"trajectory sample time {dt} s differs from dt={self.dt} s")

    def _intents(self, x) -> np.ndarray:
        """The intent of every sample of the positions ``x`` ``(n, 3)``, from a reset."""
        self.reset()
        out = np.empty((len(x), 3))
        core.vd_intents(self._p, self._s, np.ascontiguousarray(x, float), out)
        self.reset()
        return out

    def damping(self, intent) -> np.ndarray:
        """Eq. 3.31 for an intent ``(3,)`` or ``(n, 3)``."""
        return damping_law(intent, self.b_ub, self.b_lb, self.b_c, self.s, self.p_max,
                           self.p_min)

    def step(self, x, f=None):
        """One sample of position ``x`` (3,) [m] (the force is not used) → damping, the
        critically damped stiffness (eq. 3.35) and the admittance mass."""
        return super().step(x, _ZERO3 if f is None else f)

    def run(self, traj, calibrate: bool = False) -> ImpedanceTrack:
        """Apply to a whole trajectory (optionally calibrating ``p_max``/``p_min`` on it)."""
        t, x, _, dt = check_xf(traj, need_force=False, min_samples=3)
        self._check_rate(dt)
        if calibrate:
            self.calibrate(traj)
        self.reset()
        x = np.ascontiguousarray(x, float)
        out = np.empty((len(x), OUT.size))
        estimator_run(self._entries[0], self._p, self._s, x, np.zeros_like(x), out)
        track = ImpedanceTrack(self.name, t, mass=out[:, _O.mass], damping=out[:, _O.damping],
                               stiffness=out[:, _O.stiffness],
                               info={"p_max": self.p_max.tolist(), "p_min": self.p_min.tolist(),
                                     "damping_lower_bound": self.damping_lower_bound.tolist()})
        track.final = estimate_from_out(out[-1])
        return track
