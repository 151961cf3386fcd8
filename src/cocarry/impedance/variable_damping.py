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
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from .. import DEFAULT_DT
from .._validation import as_array, in_range, positive
from ..errors import CocarryError
from .base import CausalFilter, ImpedanceEstimate, ImpedanceTrack, check_dt, check_xf, check_xf_step

__all__ = ["VariableDamping", "critically_damped_stiffness", "damping_law", "user_intent"]

TABLE_3_8 = {"b_ub": 60.0, "b_lb": -20.0, "b_c": 0.0, "s": 0.95}
"""Thesis Table 3.8 (from Bitz et al.)."""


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


_ZERO3 = np.zeros(3)


def _expit(u: float) -> float:
    """Logistic 1 / (1 + exp(-u)) for one float without overflow."""
    if u >= 0:
        return 1.0 / (1.0 + math.exp(-u))
    e = math.exp(u)
    return e / (1.0 + e)


def _gains(s, p_max, p_min):
    k_p = np.log((1 + s) / (1 - s)) / p_max
    k_n = np.log((1 - s) / (1 + s)) / p_min
    return k_p, k_n


def damping_law(p, b_ub=60.0, b_lb=-20.0, b_c=0.0, s=0.95, p_max=0.1, p_min=-0.1):
    """Eq. 3.31 with the gains of eq. 3.32 (signs corrected, see the module docstring).

    ``p`` is the user intent ``ẋẍ`` [m²/s³] (any shape); ``p_max > 0`` and ``p_min < 0`` (scalars
    or per-axis arrays broadcasting with ``p``) are the largest and smallest intent of normal
    movements. Returns the damping [N·s/m], always within ``[b_lb + b_c, b_ub + b_c]``.
    """
    p = as_array(p, "user intent")
    b_ub, b_lb, b_c = float(b_ub), float(b_lb), float(b_c)
    _check_law(b_ub, b_lb, b_c, s)
    p_max = as_array(p_max, "p_max")
    p_min = as_array(p_min, "p_min")
    if np.any(p_max <= 0) or np.any(p_min >= 0):
        raise CocarryError(f"p_max must be > 0 and p_min < 0, got {p_max}, {p_min}")
    k_p, k_n = _gains(s, p_max, p_min)
    # logistic written with scipy's expit: no overflow for any |k p|
    from scipy.special import expit

    pos = -b_lb + 2 * b_lb * expit(k_p * p) + b_c
    neg = b_ub - 2 * b_ub * expit(k_n * p) + b_c
    return np.where(p >= 0, pos, neg)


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
    filtered differentiator the online object uses."""
    t, x, _, dt = check_xf(traj, need_force=False, min_samples=3)
    vd = VariableDamping(dt=dt, cutoff=cutoff)
    return np.array([vd._intent(xk) for xk in x])


class VariableDamping:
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
        self.dt = check_dt(dt)
        _check_law(float(b_ub), float(b_lb), float(b_c), float(s))
        self.b_ub, self.b_lb, self.b_c, self.s = float(b_ub), float(b_lb), float(b_c), float(s)
        self.set_range(p_max, p_min)
        m = np.broadcast_to(as_array(mass, "mass"), (3,)).astype(float)
        if np.any(m <= 0):
            raise CocarryError(f"mass: must be > 0, got {mass}")
        self.mass = m
        cutoff = positive(cutoff, "cutoff")
        cutoff = in_range(cutoff, "cutoff", 1e-3, 0.45 / self.dt)
        self._sos = signal.butter(2, cutoff, "lowpass", fs=1 / self.dt, output="sos")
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

    def set_range(self, p_max, p_min) -> None:
        """Set ``(ẋẍ)max`` / ``(ẋẍ)min`` (scalars or ``(3,)``)."""
        pmax = np.broadcast_to(as_array(p_max, "p_max"), (3,)).astype(float)
        pmin = np.broadcast_to(as_array(p_min, "p_min"), (3,)).astype(float)
        if np.any(pmax <= 0) or np.any(pmin >= 0):
            raise CocarryError(f"p_max must be > 0 and p_min < 0, got {p_max}, {p_min}")
        self.p_max, self.p_min = pmax, pmin
        k_p, k_n = _gains(self.s, pmax, pmin)
        self._k_f = (k_p.tolist(), k_n.tolist())  # plain floats for the 500 Hz step

    def calibrate(self, traj, quantile: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Set ``p_max``/``p_min`` per axis from the intent of a recorded normal movement (its
        ``quantile`` of the positive / negative values; 1 = the extremes). Axes without
        movement keep their current values. Returns ``(p_max, p_min)``."""
        q = in_range(quantile, "quantile", 0.5, 1.0)
        p = user_intent(traj)
        pmax, pmin = self.p_max.copy(), self.p_min.copy()
        for j in range(3):
            pos, neg = p[:, j][p[:, j] > 0], p[:, j][p[:, j] < 0]
            if pos.size and np.quantile(pos, q) > 1e-9:
                pmax[j] = np.quantile(pos, q)
            if neg.size and np.quantile(neg, 1 - q) < -1e-9:
                pmin[j] = np.quantile(neg, 1 - q)
        self.set_range(pmax, pmin)
        return self.p_max, self.p_min

    def reset(self) -> None:
        """Forget the differentiator state."""
        self._filt = CausalFilter(self._sos, 3)
        self._xf = None
        self._vf = None
        self.intent = np.zeros(3)
        self._fast = None  # float state of step(): (filter state, last x_f, last v)

    def _intent(self, x) -> np.ndarray:
        if self._xf is None:
            self._filt.reset(x)
            self._xf = np.asarray(x, float).copy()
            self._vf = np.zeros(3)
        xf = self._filt(x)
        v = (xf - self._xf) / self.dt
        a = (v - self._vf) / self.dt
        self._xf, self._vf = xf, v
        self.intent = v * a
        return self.intent

    def damping(self, intent) -> np.ndarray:
        """Eq. 3.31 for an intent ``(3,)`` or ``(n, 3)``."""
        return damping_law(intent, self.b_ub, self.b_lb, self.b_c, self.s, self.p_max,
                           self.p_min)

    def step(self, x, f=None) -> ImpedanceEstimate:
        """One sample of position ``x`` (3,) [m] (the force is not used) → damping, the
        critically damped stiffness (eq. 3.35) and the admittance mass.

        Runs every 2 ms in the controller, so it is written in plain floats (the same filter,
        differentiator and eq. 3.31 as :meth:`_intent` / :func:`damping_law`, which ``run`` and
        the tests compare it with); numpy calls on 3-vectors cost ~1 µs each.
        """
        if f is None:
            f = _ZERO3
        x, _ = check_xf_step(x, f)
        xs = x.tolist()
        dt = self.dt
        if self._fast is None:
            zi = signal.sosfilt_zi(self._sos)
            state = [[[float(zi[i, j]) * xs[c] for c in range(3)] for j in range(2)]
                     for i in range(len(self._sos))]
            self._fast = (state, list(xs), [0.0, 0.0, 0.0], self._sos.tolist())
        state, x_prev, v_prev, sos = self._fast
        k_p, k_n = self._k_f
        b_ub, b_lb, b_c = self.b_ub, self.b_lb, self.b_c
        b = [0.0, 0.0, 0.0]
        intent = [0.0, 0.0, 0.0]
        for c in range(3):
            y = xs[c]
            for i, (b0, b1, b2, _a0, a1, a2) in enumerate(sos):  # DF-II transposed
                z = state[i]
                out = b0 * y + z[0][c]
                z[0][c] = b1 * y - a1 * out + z[1][c]
                z[1][c] = b2 * y - a2 * out
                y = out
            v = (y - x_prev[c]) / dt
            p = v * (v - v_prev[c]) / dt
            x_prev[c], v_prev[c] = y, v
            intent[c] = p
            # eq. 3.31 with a logistic that cannot overflow (as scipy's expit)
            if p >= 0:
                b[c] = -b_lb + 2.0 * b_lb * _expit(k_p[c] * p) + b_c
            else:
                b[c] = b_ub - 2.0 * b_ub * _expit(k_n[c] * p) + b_c
        self.intent = np.array(intent)
        m = self.mass
        damping = np.array(b)
        # stiffness of the damping clipped at 0: eq. 3.35 has no solution for b < 0 (see
        # critically_damped_stiffness); the damping itself is reported unclipped
        stiffness = np.array([(bb * bb / (4.0 * m[c]) if bb > 0 else 0.0)
                              for c, bb in enumerate(b)])
        return ImpedanceEstimate(mass=m.copy(), damping=damping, stiffness=stiffness)

    def run(self, traj, calibrate: bool = False) -> ImpedanceTrack:
        """Apply to a whole trajectory (optionally calibrating ``p_max``/``p_min`` on it)."""
        t, x, _, _ = check_xf(traj, need_force=False, min_samples=3)
        if calibrate:
            self.calibrate(traj)
        self.reset()
        ests = [self.step(xk) for xk in x]
        return ImpedanceTrack.from_steps(self.name, t, ests,
                                         info={"p_max": self.p_max.tolist(),
                                               "p_min": self.p_min.tolist(),
                                               "damping_lower_bound":
                                                   self.damping_lower_bound.tolist()})
