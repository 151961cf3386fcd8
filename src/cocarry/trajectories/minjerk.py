"""Minimum-jerk trajectories (thesis §3.1).

Two generators:

* :func:`flash_hogan` — the closed-form point-to-point profile of Flash & Hogan (thesis eq. 3.4),
  ``x(t) = x0 + (xf - x0) (10 τ³ - 15 τ⁴ + 6 τ⁵)``, ``τ = t / tf``.
* :class:`MinimumJerkTrajectory` — a multi-waypoint trajectory: one quintic per segment through
  waypoints at given times, with given start/end velocity and acceleration, and continuity of
  velocity, acceleration, jerk and snap at every interior waypoint. The Euler–Lagrange equation of
  the jerk cost ``∫ x'''² dt`` is ``x⁽⁶⁾ = 0``, so the optimum is a quintic between waypoints;
  optimality at an interior waypoint where only the position is constrained adds continuity of the
  3rd and 4th derivative (natural conditions). This is therefore the exact minimum-jerk via-point
  solution, and it is what the thesis' MATLAB generator computes (checked against its output in
  the tests).

Both work in any number of dimensions; sampling is vectorised.

No library in our dependency set solves this problem (scipy's splines are quintic B-splines with
different end conditions, and their interior knots do not enforce exact velocity/acceleration at
the ends together with pass-through of given waypoints at given times), so the small linear system
is assembled here by hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np

from .. import DEFAULT_RATE
from .._validation import as_array, positive
from ..errors import CocarryError

__all__ = ["MinimumJerkTrajectory", "SampledMotion", "flash_hogan", "sample_times"]

_DEGREE = 5
_NCOEF = _DEGREE + 1


@dataclass(frozen=True)
class SampledMotion:
    """Samples of a trajectory: ``t`` (n,), and ``position``, ``velocity``, ``acceleration``,
    ``jerk`` each shaped ``(n, n_dims)`` in SI units (m, m/s, m/s², m/s³)."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


def sample_times(t_start: float, t_end: float, rate: float = DEFAULT_RATE) -> np.ndarray:
    """Sample instants from ``t_start`` to ``t_end`` inclusive at ``rate`` Hz.

    The instants are ``t_start + k / rate`` (computed by multiplication, not accumulation, so they
    are exact to rounding) for every ``k`` with ``k / rate <= t_end - t_start`` (to 1e-9 of a
    sample): when the duration is a whole number of samples the last instant is ``t_end``.
    """
    rate = positive(rate, "rate")
    if not (np.isfinite(t_start) and np.isfinite(t_end)) or t_end < t_start:
        raise CocarryError(f"times: need finite t_start <= t_end, got {t_start}, {t_end}")
    n = int(np.floor((t_end - t_start) * rate + 1e-9)) + 1
    t = t_start + np.arange(n) / rate
    if n > 1 and abs(t[-1] - t_end) < 1e-9 * max(1.0, abs(t_end)):
        t[-1] = t_end  # remove rounding noise so that the end sample is exactly the end time
    return t


def _derivative_row(tau: float, h: float, order: int) -> np.ndarray:
    """Row r with r @ c = d^order/dt^order of sum_k c_k (s/h)^k evaluated at s/h = tau."""
    row = np.zeros(_NCOEF)
    for k in range(order, _NCOEF):
        row[k] = factorial(k) / factorial(k - order) * tau ** (k - order)
    return row / h**order


class MinimumJerkTrajectory:
    """Piecewise-quintic minimum-jerk trajectory through waypoints.

    Parameters
    ----------
    waypoints:
        ``(n_waypoints, n_dims)`` positions [m]; a 1-D array is one dimension. At least 2.
    times:
        ``(n_waypoints,)`` strictly increasing times [s] at which the waypoints are passed.
    v0, vf, a0, af:
        Start/end velocity [m/s] and acceleration [m/s²], each ``(n_dims,)`` (default zero).

    Examples
    --------
    >>> traj = MinimumJerkTrajectory([[0, 0], [1, 2]], [0, 2])
    >>> motion = traj.sample(rate=500)
    >>> motion.position.shape
    (1001, 2)
    """

    def __init__(self, waypoints, times, v0=None, vf=None, a0=None, af=None):
        wp = as_array(waypoints, "waypoints")
        if wp.ndim == 1:
            wp = wp[:, None]
        if wp.ndim != 2:
            raise CocarryError(f"waypoints: expected (n_waypoints, n_dims), got shape {wp.shape}")
        if wp.shape[0] < 2:
            raise CocarryError(f"waypoints: need at least 2 waypoints, got {wp.shape[0]}")
        if wp.shape[1] < 1:
            raise CocarryError("waypoints: need at least one dimension")
        t = as_array(times, "times", ndim=1)
        if t.shape[0] != wp.shape[0]:
            raise CocarryError(
                f"times: {t.shape[0]} times given for {wp.shape[0]} waypoints (need one each)"
            )
        if np.any(np.diff(t) <= 0):
            i = int(np.argmax(np.diff(t) <= 0))
            raise CocarryError(
                f"times: must be strictly increasing, but times[{i}]={t[i]} >= "
                f"times[{i + 1}]={t[i + 1]}"
            )
        n_dims = wp.shape[1]
        bounds = {}
        for name, val in (("v0", v0), ("vf", vf), ("a0", a0), ("af", af)):
            if val is None:
                bounds[name] = np.zeros(n_dims)
            else:
                arr = as_array(val, name)
                if arr.ndim == 0:
                    arr = np.full(n_dims, float(arr))
                if arr.shape != (n_dims,):
                    raise CocarryError(
                        f"{name}: expected {n_dims} values (one per dimension), got shape "
                        f"{arr.shape}"
                    )
                bounds[name] = arr
        self.waypoints = wp
        self.times = t
        self.v0, self.vf, self.a0, self.af = (bounds[k] for k in ("v0", "vf", "a0", "af"))
        self.coefficients = self._solve()

    # ------------------------------------------------------------------ construction
    @property
    def n_dims(self) -> int:
        return self.waypoints.shape[1]

    @property
    def n_segments(self) -> int:
        return self.waypoints.shape[0] - 1

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def _solve(self) -> np.ndarray:
        """Coefficients ``(n_segments, 6, n_dims)`` in normalised local time ``(t - t_i) / h_i``."""
        m = self.n_segments
        h = np.diff(self.times)
        n = _NCOEF * m
        A = np.zeros((n, n))
        b = np.zeros((n, self.n_dims))
        r = 0

        def put(seg, tau, order, rhs=None, other=None):
            nonlocal r
            A[r, _NCOEF * seg : _NCOEF * (seg + 1)] = _derivative_row(tau, h[seg], order)
            if other is not None:
                oseg, otau = other
                A[r, _NCOEF * oseg : _NCOEF * (oseg + 1)] -= _derivative_row(otau, h[oseg], order)
            if rhs is not None:
                b[r] = rhs
            r += 1

        put(0, 0.0, 0, self.waypoints[0])
        put(0, 0.0, 1, self.v0)
        put(0, 0.0, 2, self.a0)
        for i in range(m - 1):
            put(i, 1.0, 0, self.waypoints[i + 1])
            put(i + 1, 0.0, 0, self.waypoints[i + 1])
            for order in (1, 2, 3, 4):
                put(i, 1.0, order, other=(i + 1, 0.0))
        put(m - 1, 1.0, 0, self.waypoints[-1])
        put(m - 1, 1.0, 1, self.vf)
        put(m - 1, 1.0, 2, self.af)
        assert r == n
        coef = np.linalg.solve(A, b)
        return coef.reshape(m, _NCOEF, self.n_dims)

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, t, order: int = 0) -> np.ndarray:
        """The ``order``-th time derivative (0 = position … 4 = snap) at times ``t``.

        ``t`` may be a scalar or an array of any shape; the result has shape ``t.shape +
        (n_dims,)``. Times outside ``[times[0], times[-1]]`` are rejected.
        """
        return self.evaluate_many(t, (order,))[0]

    def evaluate_many(self, t, orders=(0, 1, 2, 3)) -> list[np.ndarray]:
        """Several derivatives at once (one segment look-up); see :meth:`evaluate`."""
        orders = tuple(orders)
        if any(o not in range(5) for o in orders):
            raise CocarryError(f"order: must be 0..4, got {orders}")
        tt = as_array(t, "t")
        flat = tt.reshape(-1)
        t0, tf = self.times[0], self.times[-1]
        tol = 1e-9 * max(abs(t0), abs(tf), 1.0)
        if flat.size and (flat.min() < t0 - tol or flat.max() > tf + tol):
            raise CocarryError(
                f"t: outside the trajectory's time span [{t0}, {tf}] "
                f"(got {flat.min()} .. {flat.max()})"
            )
        seg = np.clip(np.searchsorted(self.times, flat, side="right") - 1, 0, self.n_segments - 1)
        h = np.diff(self.times)[seg]
        tau = np.clip((flat - self.times[seg]) / h, 0.0, 1.0)
        coef = self.coefficients[seg]
        return [
            (_horner(coef, tau, order) / (h**order)[:, None]).reshape(tt.shape + (self.n_dims,))
            for order in orders
        ]

    def sample(self, rate: float = DEFAULT_RATE, t=None) -> SampledMotion:
        """Sample position, velocity, acceleration and jerk.

        By default samples from the first to the last waypoint time inclusive at ``rate`` Hz.
        """
        if t is None:
            t = sample_times(self.times[0], self.times[-1], rate)
        else:
            t = as_array(t, "t", ndim=1)
        pos, vel, acc, jerk = self.evaluate_many(t, (0, 1, 2, 3))
        return SampledMotion(t=t, position=pos, velocity=vel, acceleration=acc, jerk=jerk)

    def jerk_cost(self) -> float:
        """The cost ``½ ∫ ||x'''(t)||² dt`` over the whole trajectory (thesis eq. 3.3), exact."""
        # x''' on a segment is a quadratic in tau; integrate exactly with 3-point Gauss-Legendre.
        nodes, weights = np.polynomial.legendre.leggauss(3)
        tau = 0.5 * (nodes + 1.0)
        total = 0.0
        for i, h in enumerate(np.diff(self.times)):
            j = _horner(np.broadcast_to(self.coefficients[i], (3,) + self.coefficients[i].shape),
                        tau, 3) / h**3
            total += 0.5 * h * np.sum(weights[:, None] * j**2)
        return 0.5 * total

    def __repr__(self) -> str:
        return (
            f"MinimumJerkTrajectory(n_waypoints={len(self.times)}, n_dims={self.n_dims}, "
            f"t=[{self.times[0]}, {self.times[-1]}])"
        )


def _horner(coef: np.ndarray, tau: np.ndarray, order: int) -> np.ndarray:
    """Evaluate the ``order``-th tau-derivative of per-sample polynomials.

    ``coef`` is ``(n, 6, d)``, ``tau`` is ``(n,)``; returns ``(n, d)``.
    """
    out = np.zeros((coef.shape[0], coef.shape[2]))
    for k in range(_DEGREE, order - 1, -1):
        factor = factorial(k) / factorial(k - order)
        out = out * tau[:, None] + factor * coef[:, k, :]
    return out


def flash_hogan(x0, xf, duration: float, t=None, rate: float = DEFAULT_RATE) -> SampledMotion:
    """Closed-form point-to-point minimum-jerk profile (Flash & Hogan; thesis eq. 3.4).

    Zero velocity and acceleration at both ends. ``x0`` and ``xf`` are ``(n_dims,)`` (or scalars);
    ``t`` defaults to ``0 .. duration`` inclusive at ``rate`` Hz.
    """
    x0 = np.atleast_1d(as_array(x0, "x0"))
    xf = np.atleast_1d(as_array(xf, "xf"))
    if x0.shape != xf.shape or x0.ndim != 1:
        raise CocarryError(f"x0, xf: need equal 1-D shapes, got {x0.shape} and {xf.shape}")
    duration = positive(duration, "duration")
    t = sample_times(0.0, duration, rate) if t is None else as_array(t, "t", ndim=1)
    tau = (t / duration)[:, None]
    d = xf - x0
    pos = x0 + d * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    vel = d * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
    acc = d * (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
    jerk = d * (60 - 360 * tau + 360 * tau**2) / duration**3
    return SampledMotion(t=t, position=pos, velocity=vel, acceleration=acc, jerk=jerk)
