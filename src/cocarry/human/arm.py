"""The simulated human arm: the ground truth for every impedance estimator.

Model (per axis, or with full 3×3 matrices), base frame::

    f = K_h (x_h − x) + D_h (ẋ_h − ẋ) − M_h ẍ

``f`` is the force the human applies to the carried object (what the wrist sensor reads after
payload compensation), ``x`` the hand/object position, ``x_h`` the human's intended position.
Optionally the five-parameter arm + grip model of Fu et al. (thesis eq. 3.29): the arm mass ``M``
is tied to the intention by the arm spring/damper ``k2, b2`` and to the handle by the grip
spring/damper ``k1, b1``::

    M ÿ = k2 (x_h − y) + b2 (ẋ_h − ẏ) − f,      f = k1 (y − x) + b1 (ẏ − ẋ)

whose admittance from the force applied to the hand to the hand position is exactly eq. 3.29
(derivation in ``docs/impedance.md``). Parameters may change over time
(:class:`ParameterChange`, e.g. the human stiffens mid-task). A force-sensor error (AR(1) noise,
bias and slow random-walk drift, :class:`~cocarry.trajectories.SensorNoise`) can be added.

Two uses:

* batch: :meth:`HumanArm.forces` — given the robot path ``x(t)`` return ``f(t)``;
* step by step inside a closed loop: :meth:`HumanArm.force` (``force(t, x, v, a) -> (3,)``,
  a few µs per call) and :meth:`HumanArm.measure` (adds the next sensor-error sample).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import DEFAULT_DT
from .._validation import as_array, as_samples, positive, same_length
from ..core import human as _core
from ..errors import CocarryError
from ..trajectories.forces import SensorNoise

__all__ = ["RANGES", "HumanArm", "Intention", "ParameterChange", "as_matrix"]

RANGES = {"mass": (0.5, 2.5), "damping": (5.0, 60.0), "stiffness": (100.0, 1500.0)}
"""Parameter ranges the project supports for a human arm (per axis, SI: kg, N·s/m, N/m)."""

_LIMITS = {"mass": (1e-3, 100.0), "damping": (0.0, 1e4), "stiffness": (0.0, 1e6)}


def as_matrix(value, name: str, *, low: float = 0.0, high: float = np.inf) -> np.ndarray:
    """A scalar, a ``(3,)`` diagonal or a ``(3, 3)`` matrix as a ``(3, 3)`` float matrix.

    Diagonal entries must lie in ``[low, high]``; a full matrix must be symmetric positive
    semi-definite (a passive arm).
    """
    arr = as_array(value, name)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape == (3,):
        mat = np.diag(arr)
    elif arr.shape == (3, 3):
        mat = arr.copy()
        if not np.allclose(mat, mat.T, rtol=1e-9, atol=1e-9):
            raise CocarryError(f"{name}: a full matrix must be symmetric")
        if np.linalg.eigvalsh(mat).min() < -1e-9 * max(1.0, np.abs(mat).max()):
            raise CocarryError(f"{name}: matrix must be positive semi-definite")
    else:
        raise CocarryError(f"{name}: expected a scalar, (3,) or (3, 3), got shape {arr.shape}")
    d = np.diag(mat)
    if np.any(d < low) or np.any(d > high):
        raise CocarryError(f"{name}: diagonal {d.tolist()} outside the allowed [{low}, {high}]")
    return mat


@dataclass(frozen=True)
class ParameterChange:
    """From time ``t`` [s] the given parameters move to new values, linearly over ``ramp`` s.

    ``mass``, ``damping``, ``stiffness`` are ``None`` (unchanged), a scalar, ``(3,)`` or ``(3, 3)``.
    """

    t: float
    mass: object = None
    damping: object = None
    stiffness: object = None
    ramp: float = 0.0


class Intention:
    """The human's intended position ``x_h(t)`` and velocity, looked up by time.

    ``source`` is a :class:`~cocarry.trajectories.Trajectory`, a
    :class:`~cocarry.trajectories.SampledMotion` (anything with ``t``, ``position`` and optionally
    ``velocity``), a :class:`~cocarry.trajectories.MinimumJerkTrajectory` (sampled at 1 kHz), a
    constant ``(3,)`` position, or a callable ``t -> (position, velocity)``.
    Sampled sources are linearly interpolated and held constant outside their time span (by the
    core, :func:`cocarry.core.human.intention_at`; its array is :attr:`core_array`); a callable
    is called (it cannot drive the compiled simulation).
    """

    def __init__(self, source):
        self._fn = None
        self.core_array = None
        if hasattr(source, "evaluate") and hasattr(source, "sample"):
            # a MinimumJerkTrajectory: sample it at 1 kHz (cheap lookups in the 500 Hz loop)
            source = source.sample(1000.0)
        if callable(source) and not hasattr(source, "position"):
            self._fn = source
            return
        if hasattr(source, "position"):
            t = as_array(source.t, "intention.t", ndim=1)
            pos = as_samples(source.position, "intention.position", n_axes=3)
            same_length(t=t, position=pos)
            vel = getattr(source, "velocity", None)
            if vel is None:
                vel = (np.gradient(pos, t, axis=0) if len(t) > 1 else np.zeros_like(pos))
            vel = as_samples(vel, "intention.velocity", n_axes=3)
        else:
            pos = as_array(source, "intention", shape=(3,))[None, :]
            t, vel = np.array([0.0]), np.zeros((1, 3))
        if len(t) > 1 and np.any(np.diff(t) <= 0):
            raise CocarryError("intention.t: must be strictly increasing")
        self.t, self.pos, self.vel = t, pos, vel
        if len(t) > 1:
            dts = np.diff(t)
            uniform, t0, h = bool(np.allclose(dts, dts[0], rtol=1e-6)), float(t[0]), float(dts[0])
        else:
            uniform, t0, h = True, float(t[0]), 1.0
        self.core_array = _core.INTENTION.new(uniform=uniform, t0=t0, h=h, t=t.shape,
                                              pos=pos.shape, vel=vel.shape)
        for key, val in (("t", t), ("pos", pos), ("vel", vel)):
            _core.INTENTION.set(self.core_array, key, val)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(x_h, ẋ_h)`` at time ``t``, each ``(3,)``."""
        if self._fn is not None:
            p, v = self._fn(t)
            return np.asarray(p, float), np.asarray(v, float)
        x, v = np.empty(3), np.empty(3)
        _core.intention_at(self.core_array, float(t), x, v)
        return x, v

    def sample(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised lookup: ``(n, 3)`` positions and velocities at times ``t``."""
        t = as_array(t, "t", ndim=1)
        if self._fn is not None:
            pv = [self._fn(float(tk)) for tk in t]
            return (np.array([p for p, _ in pv], float), np.array([v for _, v in pv], float))
        x, v = np.empty((len(t), 3)), np.empty((len(t), 3))
        _core.intention_sample(self.core_array, np.ascontiguousarray(t, dtype=float), x, v)
        return x, v


class HumanArm:
    """A simulated human arm holding the carried object (ground truth).

    Parameters
    ----------
    mass, damping, stiffness:
        ``M_h`` [kg], ``D_h`` [N·s/m], ``K_h`` [N/m]: scalar, per-axis ``(3,)`` or full
        symmetric ``(3, 3)``. In the five-parameter model these are the arm's ``M``, ``b2``,
        ``k2``.
    intention:
        The intended path ``x_h`` (see :class:`Intention`); default: hold ``x_h = 0``.
    changes:
        Time-varying parameters, a list of :class:`ParameterChange`.
    grip:
        ``None`` for the three-parameter model, or ``(k1, b1)`` — grip stiffness [N/m] and
        damping [N·s/m], scalar or ``(3,)`` each — for the five-parameter model of Fu et al.
        (diagonal matrices only).
    noise:
        A :class:`~cocarry.trajectories.SensorNoise` (default: none). Its ``drift_std`` adds a
        slow random-walk bias; the step-by-step stream keeps AR(1) and drift continuous.
    dt:
        Sample time [s] of the step-by-step use (the 5-parameter model integrates its internal
        arm-mass state with the trapezoidal rule at this step; the sensor-noise stream uses it).
    """

    def __init__(self, mass=1.0, damping=20.0, stiffness=500.0, *, intention=None,
                 changes=(), grip=None, noise: SensorNoise | None = None,
                 dt: float = DEFAULT_DT):
        self.dt = positive(dt, "dt")
        self._base = {
            "mass": as_matrix(mass, "mass", low=_LIMITS["mass"][0], high=_LIMITS["mass"][1]),
            "damping": as_matrix(damping, "damping", high=_LIMITS["damping"][1]),
            "stiffness": as_matrix(stiffness, "stiffness", high=_LIMITS["stiffness"][1]),
        }
        self.intention = Intention(np.zeros(3) if intention is None else intention)
        chs = []
        for c in changes:
            if not isinstance(c, ParameterChange):
                raise CocarryError(f"changes: expected ParameterChange items, got {c!r}")
            if not np.isfinite(c.t):
                raise CocarryError(f"changes: time must be finite, got {c.t}")
            positive(c.ramp, "changes.ramp", allow_zero=True)
            vals = {}
            for k in ("mass", "damping", "stiffness"):
                v = getattr(c, k)
                if v is not None:
                    lo, hi = _LIMITS[k]
                    vals[k] = as_matrix(v, f"changes.{k}", low=lo if k == "mass" else 0.0,
                                        high=hi)
            chs.append((float(c.t), float(c.ramp), vals))
        self._changes = sorted(chs, key=lambda c: c[0])
        self.grip = None
        if grip is not None:
            try:
                k1, b1 = grip
            except (TypeError, ValueError):
                raise CocarryError("grip: expected (k1, b1)") from None
            k1 = np.diag(as_matrix(k1, "grip k1", high=1e7))
            b1 = np.diag(as_matrix(b1, "grip b1", high=1e5))
            if np.any(k1 <= 0) or np.any(b1 <= 0):
                raise CocarryError("grip: k1 and b1 must be > 0 (a rigid grip is grip=None)")
            for k, m in self._base.items():
                if np.any(m != np.diag(np.diag(m))):
                    raise CocarryError(f"{k}: the five-parameter model takes diagonal values")
            self.grip = (k1, b1)
        self.noise = noise
        if noise is not None and len(noise.std) != 3:
            raise CocarryError("noise: SensorNoise must have 3 axes")
        rows = np.zeros((len(self._changes), _core.CHANGE_WIDTH))
        for r, (tc, ramp, vals) in enumerate(self._changes):
            rows[r, :2] = tc, ramp
            for k, key in enumerate(("mass", "damping", "stiffness")):
                if key in vals:
                    rows[r, 2 + k] = 1.0
                    rows[r, 5 + 9 * k:14 + 9 * k] = vals[key].ravel()
        self._p = _core.ARM_PARAMS.new(mass=self._base["mass"], damping=self._base["damping"],
                                       stiffness=self._base["stiffness"], changes=rows.shape)
        _core.ARM_PARAMS.set(self._p, "changes", rows)
        self._s = _core.ARM_STATE.new()
        self.reset()

    @property
    def core_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(params, state, intention)``: the arrays of the core's arm law (three-parameter
        model with a sampled intention; shared with the compiled simulation)."""
        if self.grip is not None or self.intention.core_array is None:
            raise CocarryError("the compiled simulation needs the three-parameter arm with a "
                               "sampled intention (not a grip model or a callable intention)")
        return self._p, self._s, self.intention.core_array

    # ------------------------------------------------------------------ parameters
    def parameters(self, t: float) -> dict[str, np.ndarray]:
        """``{'mass', 'damping', 'stiffness'}`` → ``(3, 3)`` matrices in force at time ``t``
        (:func:`cocarry.core.human.arm_parameters`)."""
        s = _core.ARM_STATE.new()
        _core.arm_parameters(self._p, float(t), s)
        return {k: _core.ARM_STATE.get(s, k) for k in ("mass", "damping", "stiffness")}

    def truth(self, t: float) -> dict[str, list]:
        """Per-axis true parameters at time ``t`` (JSON-friendly): diagonals, plus the
        low-frequency (static) stiffness and the grip of the five-parameter model."""
        p = self.parameters(t)
        out = {k: np.diag(v).tolist() for k, v in p.items()}
        if self.grip is not None:
            k1, b1 = self.grip
            k2 = np.diag(p["stiffness"])
            out["grip_stiffness"] = k1.tolist()
            out["grip_damping"] = b1.tolist()
            out["static_stiffness"] = (k1 * k2 / (k1 + k2)).tolist()
        return out

    # ------------------------------------------------------------------ step by step
    def reset(self) -> None:
        """Forget the internal state (5-parameter arm mass, sensor-noise stream)."""
        self._y = None          # 5-parameter model: arm-mass position and velocity (3,) each
        self._prev = None       # previous inputs (x, v, x_h, v_h) for the trapezoidal rule
        self._tz_key = None     # cache of the trapezoidal-rule matrix
        self._noise_buf = np.zeros((0, 3))
        self._noise_i = 0
        self._drift = np.zeros(3)
        if self.noise is not None:
            self._ar_noise = SensorNoise(std=self.noise.std, bias=self.noise.bias,
                                         ar=self.noise.ar, drift_std=0.0, seed=self.noise.seed)
            seed = None if self.noise.seed is None else self.noise.seed + 7919
            self._drift_rng = np.random.default_rng(seed)

    def force(self, t: float, x, v, a) -> np.ndarray:
        """True human force ``(3,)`` [N] at time ``t`` for object position/velocity/acceleration
        ``x, v, a`` (each ``(3,)``, base frame). Cheap: no validation beyond numpy's.

        In the five-parameter model the call advances the arm-mass state to ``t``; call it once
        per time step, with increasing ``t``.
        """
        t = float(t)
        x, v, a = (np.asarray(u, dtype=float) for u in (x, v, a))
        if self.grip is not None:
            _core.arm_parameters(self._p, t, self._s)
            xh, vh = self.intention(t)
            return self._grip_step(t, x, v, xh, vh)
        f = np.empty(3)
        if self.intention.core_array is not None:
            _core.arm_force(self._p, self._s, self.intention.core_array, t, x, v, a, f)
        else:                                   # a callable intention
            _core.arm_parameters(self._p, t, self._s)
            xh, vh = self.intention(t)
            _core.arm_law(self._s, x, v, a, xh, vh, f)
        return f

    def _grip_step(self, t, x, v, xh, vh):
        k1, b1 = self.grip
        S = _core.ARM_STATE
        m, b2, k2 = (np.diag(S.get(self._s, k)) for k in ("mass", "damping", "stiffness"))
        if self._y is None:
            # start at rest in equilibrium: k1 (y − x) = k2 (x_h − y)
            y = (k1 * x + k2 * xh) / (k1 + k2)
            self._y = (y, np.zeros(3))
            self._prev = (t, x, v, xh, vh)
        else:
            t0, x0, v0, xh0, vh0 = self._prev
            h = t - t0
            if h > 0:
                # trapezoidal rule on s = [y, ẏ]: s' = A s + B u, A = [[0, 1], [−kk/m, −bb/m]];
                # solve (I − h/2 A) s1 = s0 + h/2 (A s0 + B u0) + h/2 B u1, 2×2 per axis. The
                # matrix depends only on (h, parameters): cached between calls.
                y, yd = self._y
                key = (h, self._s.tobytes())
                if self._tz_key != key:
                    kk, bb = k1 + k2, b1 + b2
                    a21, a22 = 0.5 * h * kk / m, 1.0 + 0.5 * h * bb / m
                    det = a22 + 0.5 * h * a21
                    self._tz = (kk, bb, a21, a22, det)
                    self._tz_key = key
                kk, bb, a21, a22, det = self._tz
                u0 = k1 * x0 + b1 * v0 + k2 * xh0 + b2 * vh0
                u1 = k1 * x + b1 * v + k2 * xh + b2 * vh
                a0 = (u0 - kk * y - bb * yd) / m
                r1 = y + 0.5 * h * yd
                r2 = yd + 0.5 * h * (a0 + u1 / m)
                self._y = ((r1 * a22 + 0.5 * h * r2) / det, (r2 - a21 * r1) / det)
            self._prev = (t, x, v, xh, vh)
        y, yd = self._y
        return k1 * (y - x) + b1 * (yd - v)

    def _next_noise(self) -> np.ndarray:
        if self._noise_i >= len(self._noise_buf):
            self._noise_buf = self._ar_noise.sample(4096, self.dt)
            self._noise_i = 0
        e = self._noise_buf[self._noise_i]
        self._noise_i += 1
        if self.noise.drift_std > 0:
            self._drift = self._drift + (self._drift_rng.standard_normal(3)
                                         * self.noise.drift_std * np.sqrt(self.dt))
            return e + self._drift
        return e

    def measure(self, force) -> np.ndarray:
        """``force`` plus the next sample of sensor error (unchanged without ``noise``)."""
        if self.noise is None:
            return np.asarray(force, float)
        return force + self._next_noise()

    def sense(self, t: float, x, v, a) -> tuple[np.ndarray, np.ndarray]:
        """``(true force, measured force)`` at time ``t`` (see :meth:`force`, :meth:`measure`)."""
        f = self.force(t, x, v, a)
        return f, self.measure(f)

    # ------------------------------------------------------------------ batch
    def forces(self, t, x, v=None, a=None, *, noisy: bool = False) -> np.ndarray:
        """Human force ``(n, 3)`` [N] along a robot path ``x(t)`` ``(n, 3)`` [m].

        ``v`` and ``a`` default to second-order central differences of ``x``. With
        ``noisy=True`` the sensor error of ``noise`` is added (a fresh stream: the state of the
        step-by-step stream is reset).
        """
        t = as_array(t, "t", ndim=1)
        x = as_samples(x, "x", n_axes=3)
        same_length(t=t, x=x)
        if len(t) < 3 and (v is None or a is None):
            raise CocarryError("forces: need at least 3 samples to differentiate x")
        if len(t) > 1 and np.any(np.diff(t) <= 0):
            raise CocarryError("t: must be strictly increasing")
        v = np.gradient(x, t, axis=0, edge_order=2) if v is None else as_samples(v, "v", 3)
        a = np.gradient(v, t, axis=0, edge_order=2) if a is None else as_samples(a, "a", 3)
        same_length(t=t, x=x, v=v, a=a)
        self.reset()
        if self.grip is not None or self.intention.core_array is None:
            f = np.array([self.force(float(tk), x[k], v[k], a[k]) for k, tk in enumerate(t)])
        else:
            f = np.empty_like(x)
            c = np.ascontiguousarray
            _core.arm_forces(self._p, _core.ARM_STATE.new(), self.intention.core_array,
                             c(t, dtype=float), c(x, dtype=float), c(v, dtype=float),
                             c(a, dtype=float), f)
        if noisy and self.noise is not None:
            err = self._ar_noise.sample(len(t), float(np.median(np.diff(t))) if len(t) > 1
                                        else self.dt)
            if self.noise.drift_std > 0:
                h = np.diff(t, prepend=t[0])
                steps = (self._drift_rng.standard_normal((len(t), 3)) * self.noise.drift_std
                         * np.sqrt(h)[:, None])
                err = err + np.cumsum(steps, axis=0)
            f = f + err
        self.reset()
        return f
