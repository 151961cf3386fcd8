"""Pluggable parts of the pipeline, chosen by name: intention predictor (or ``none``) and
impedance estimator (or ``constant``).

The predictors and estimators themselves live in :mod:`cocarry.intention` and
:mod:`cocarry.impedance`; this module only turns a scenario's ``name`` + ``settings`` into an
object with the online interface of ``docs/architecture.md`` and adds the two trivial choices
the pipeline needs when a part is switched off.
"""

from __future__ import annotations

import numpy as np

from ..errors import CocarryError
from ..impedance.base import ConstantImpedance

__all__ = [
    "ConstantImpedance",
    "HumanModelInverse",
    "FreeHandOracle",
    "IntentionOracle",
    "make_estimator_or_constant",
    "make_predictor_or_none",
]


class HumanModelInverse:
    """``human-inverse``: the human's intended position from the arm model, inverted.

    The human's force on the object is ``f_h = K_h (x_h − x) + D_h (ẋ_h − ẋ) − M_h ẍ``
    (thesis eq. 3.1, hand at the object's end, rigidly translated to the TCP). With the lag
    ``e = x_h − x`` this is the first-order system ``K_h e + D_h ė = f_h + M_h ẍ``, so ``e`` is
    ``(f_h + M_h ẍ) / K_h`` through the low-pass ``1 / (1 + s D_h / K_h)``, integrated exactly
    per sample. The robot does not measure ``f_h`` but the force the object passes to the
    flange, ``f ≈ f_h − m_o ẍ``; ``acc_mass`` (``M_h + m_o``) times a measured acceleration
    (twice differentiated TCP position, low-passed at ``acc_cutoff``) is added back, scaled by
    ``acc_gain`` (0 = static inversion: ``K_h e + D_h ė = f``).

    ``step(x, f)`` returns ``x̂_h(t + H dt) = x + e + (ẋ + ė) H dt``: the TCP position the human
    intends, ``horizon`` samples ahead along its current velocity.

    ``stiffness``, ``damping``: the human's ``K_h``, ``D_h`` (per axis). These are the
    *ground-truth* values of the simulated human unless an estimate is supplied — rows of the
    assistance table that use it say so. Written here (not in ``cocarry.intention``) because it
    needs the impedance, which the intention predictors' interface does not carry.
    """

    name = "human-inverse"

    def __init__(self, horizon: int = 1, dt: float = 0.002, stiffness=400.0, damping=40.0,
                 acc_mass=0.0, acc_gain: float = 1.0, acc_cutoff: float = 10.0):
        from .._validation import positive

        self.h = int(horizon)
        self.dt = positive(dt, "dt")
        self.K = np.broadcast_to(np.asarray(stiffness, float), (3,)).copy()
        self.D = np.broadcast_to(np.asarray(damping, float), (3,)).copy()
        if not (np.all(np.isfinite(self.K)) and np.all(self.K > 0)
                and np.all(np.isfinite(self.D)) and np.all(self.D > 0)):
            raise CocarryError(f"human-inverse: stiffness and damping must be positive, got "
                               f"{self.K.tolist()}, {self.D.tolist()}")
        self.acc_mass = float(acc_mass) * float(acc_gain)
        if not np.isfinite(self.acc_mass) or self.acc_mass < 0:
            raise CocarryError(f"human-inverse: acc_mass x acc_gain must be >= 0, got "
                               f"{self.acc_mass}")
        self._c = (1.0 - np.exp(-self.K * self.dt / self.D)).tolist()
        self._iK = (1.0 / self.K).tolist()
        self._beta = 1.0 - float(np.exp(-2 * np.pi * positive(acc_cutoff, "acc_cutoff") * dt))
        self.reset()

    def reset(self, x0=None) -> None:
        """Forget the state (``x0``: the TCP start position)."""
        self._e = [0.0, 0.0, 0.0]
        self._x1 = None if x0 is None else [float(v) for v in x0]
        self._v1 = [0.0, 0.0, 0.0]
        self._a = [0.0, 0.0, 0.0]
        self.e = np.zeros(3)
        self.e_dot = np.zeros(3)

    def step(self, x, f) -> np.ndarray:
        """One sample: TCP position ``x`` (3,) [m] and the compensated force ``f`` (3,) [N]."""
        # plain floats: numpy calls on 3-vectors cost more than the arithmetic
        xs = [float(x[0]), float(x[1]), float(x[2])]
        inv = 1.0 / self.dt
        if self._x1 is None:
            self._x1 = xs
        v = [(xs[i] - self._x1[i]) * inv for i in range(3)]
        b = self._beta
        a = self._a
        for i in range(3):
            a[i] += b * ((v[i] - self._v1[i]) * inv - a[i])
        self._x1, self._v1 = xs, v
        e, c, iK, m = self._e, self._c, self._iK, self.acc_mass
        e_old = list(e)
        for i in range(3):
            e[i] += c[i] * ((float(f[i]) + m * a[i]) * iK[i] - e[i])
        H = self.h * self.dt
        out = [xs[i] + e[i] + (v[i] + (e[i] - e_old[i]) * inv) * H for i in range(3)]
        self.e = np.array(e)
        return np.array(out)


class IntentionOracle:
    """``oracle``: the simulated human's *true* intended motion (ground truth, an upper bound for
    any intention predictor; never available on a real robot).

    Built from the scenario (:meth:`Scenario.intended_path`, ``trajectory.start_delay``); the
    intended hand and the TCP move by the same offsets while the bar keeps its orientation, so
    the path's velocity and acceleration at the time of the state are the TCP's intended ones.
    Reports them as ``velocity`` / ``acceleration`` (for ``predictor.use = "rates"``) and
    returns ``x`` moved by the intended displacement over the horizon.
    """

    name = "oracle"
    reports_rates = True

    def __init__(self, horizon: int, dt: float, scenario):
        self.h, self.dt = int(horizon), float(dt)
        self._path = scenario.intended_path()
        self._t0 = float(scenario["trajectory"]["start_delay"])
        self._T = float(self._path.times[-1])
        self._t = 0.0
        self.reset()

    def reset(self, x0=None) -> None:
        """Back to the start of the run (time 0)."""
        self._t = 0.0
        self.velocity = np.zeros(3)
        self.acceleration = np.zeros(3)

    def _eval(self, t, order):
        tau = min(max(t - self._t0, 0.0), self._T)
        if order and not (self._t0 < t < self._t0 + self._T):
            return np.zeros(3)
        return self._path.evaluate(np.array([tau]), order=order)[0]

    def step(self, x, f) -> np.ndarray:
        """The intended state at this sample's time (samples counted from :meth:`reset`)."""
        t = self._t
        self._t += self.dt
        self.velocity = self._eval(t, 1)
        self.acceleration = self._eval(t, 2)
        return np.asarray(x, float) + self._eval(t + self.h * self.dt, 0) - self._eval(t, 0)


class FreeHandOracle(IntentionOracle):
    """``oracle-freehand``: the motion of the human's hand if nothing held it (ground truth).

    With the arm model ``f = K_h (x_h − x) + D_h (ẋ_h − ẋ) − M_h ẍ`` the force on the object
    is zero exactly when the object moves along the *free-hand* trajectory ``x_f``, the
    solution of ``M_h ẍ + D_h (ẋ − ẋ_h) + K_h (x − x_h) = 0`` from rest at the start of the
    intended path ``x_h`` — not along ``x_h`` itself (following ``x_h`` makes the object
    accelerate the human's own hand, ``f = −M_h ẍ_h``). Computed once, per axis, with the
    scenario's *initial* human impedance (``scipy.signal.lsim``; human changes are ignored),
    on the control grid until 2 s after the path ends (the hand settles in ~0.5 s for the
    nominal human). Reports ``velocity`` / ``acceleration`` like :class:`IntentionOracle`; it
    is the floor of the assistance experiment, never something a robot can know.
    """

    name = "oracle-freehand"

    def __init__(self, horizon: int, dt: float, scenario):
        from scipy.signal import lsim

        super().__init__(horizon, dt, scenario)
        h = scenario["human"]
        M, D, K = (np.broadcast_to(np.asarray(h[k], float), (3,))
                   for k in ("mass", "damping", "stiffness"))
        n = int(np.ceil((self._T + 2.0) / self.dt)) + 1
        tau = np.arange(n) * self.dt
        tc = np.minimum(tau, self._T)
        xh = self._path.evaluate(tc, order=0)
        vh = np.where((tau < self._T)[:, None], self._path.evaluate(tc, order=1), 0.0)
        self._pos = np.empty((n, 3))
        self._vel = np.empty((n, 3))
        for i in range(3):
            A = [[0.0, 1.0], [-K[i] / M[i], -D[i] / M[i]]]
            B = [[0.0, 0.0], [K[i] / M[i], D[i] / M[i]]]
            _, _, xs = lsim((A, B, np.eye(2), np.zeros((2, 2))), np.column_stack(
                [xh[:, i], vh[:, i]]), tau, X0=[xh[0, i], 0.0], interp=True)
            self._pos[:, i], self._vel[:, i] = xs[:, 0], xs[:, 1]
        self._acc = (D * (vh - self._vel) + K * (xh - self._pos)) / M

    def _eval(self, t, order):
        k = int(round((t - self._t0) / self.dt))
        arr = (self._pos, self._vel, self._acc)[order]
        if k < 0:
            return arr[0] if order == 0 else np.zeros(3)
        if k >= len(arr):
            return arr[-1] if order == 0 else np.zeros(3)
        return arr[k]


def _minjerk_rates_class():
    from ..intention.minjerk import MinJerkPredictor

    class MinJerkRates(MinJerkPredictor):
        """``minjerk-rates``: the ``minjerk`` predictor that also reports the fitted movement's
        velocity and acceleration *now* (``velocity``, ``acceleration``, (3,) each, base frame),
        ``Δ s'(τ) / T`` and ``Δ s''(τ) / T²``, zero while no movement is fitted. With
        ``predictor.use = "rates"`` the pipeline moves ``p_d`` with this velocity (instead of
        the mean velocity over the horizon) and ``object.compensate_inertia = "predicted"``
        uses this acceleration: feedforward from the movement model, not from the robot's own
        measured motion."""

        name = "minjerk-rates"
        reports_rates = True

        def _reset(self, x0):
            super()._reset(x0)
            self.velocity = np.zeros(3)
            self.acceleration = np.zeros(3)

        def _step(self, x, f):
            out = super()._step(x, f)
            v = a = None
            if self._fit is not None:
                delta, T, tau_now = self._fit
                tau = tau_now + (self._k % self.refit) * self.dt / T
                if np.linalg.norm(delta) >= self.min_motion and 0.0 <= tau < 1.0:
                    # derivatives of s(τ) = 10τ³ − 15τ⁴ + 6τ⁵
                    s1 = 30.0 * tau * tau * (1.0 - tau) ** 2
                    s2 = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
                    v, a = delta * (s1 / T), delta * (s2 / (T * T))
            self.velocity = np.zeros(3) if v is None else v
            self.acceleration = np.zeros(3) if a is None else a
            return out

    return MinJerkRates


def __getattr__(name):          # MinJerkRates is built lazily (cocarry.intention is optional)
    if name == "MinJerkRates":
        return _minjerk_rates_class()
    raise AttributeError(name)


def _kwargs(settings: dict, what: str) -> dict:
    if not isinstance(settings, dict):
        raise CocarryError(f"{what} settings: expected a table, got {settings!r}")
    out = {}
    for k, v in settings.items():
        out[str(k).replace("-", "_")] = np.asarray(v, float) if isinstance(v, list) else v
    return out


def make_predictor_or_none(name: str, horizon: int, dt: float, settings: dict | None = None,
                           scenario=None):
    """``None`` for ``"none"``, else ``cocarry.intention.make_predictor(name, horizon, dt,
    **settings)`` (or one of this module's ``minjerk-rates``, ``human-inverse``, ``oracle``;
    ``oracle`` needs the ``scenario``). Errors (unknown name, bad settings) are
    :class:`CocarryError` naming them."""
    if name == "none":
        if settings:
            raise CocarryError(f"predictor 'none' takes no settings, got {sorted(settings)}")
        return None
    if name in (IntentionOracle.name, FreeHandOracle.name):
        if settings:
            raise CocarryError(f"predictor {name!r} takes no settings, got {sorted(settings)}")
        if scenario is None:
            raise CocarryError(f"predictor {name!r} needs the scenario (its intended path)")
        cls = IntentionOracle if name == IntentionOracle.name else FreeHandOracle
        return cls(max(int(horizon), 1), dt, scenario)
    if name == "minjerk-rates":
        if horizon < 1:
            raise CocarryError(f"predictor {name!r}: horizon must be >= 1 sample, got {horizon}")
        try:
            return _minjerk_rates_class()(horizon, dt, **_kwargs(settings or {}, "predictor"))
        except TypeError as exc:
            raise CocarryError(f"predictor {name!r}: bad settings ({exc})") from None
    if name == HumanModelInverse.name:
        try:
            return HumanModelInverse(horizon, dt, **_kwargs(settings or {}, "predictor"))
        except TypeError as exc:
            raise CocarryError(f"predictor {name!r}: bad settings ({exc})") from None
    try:
        from ..intention import make_predictor
    except ImportError:
        raise CocarryError(f"unknown predictor {name!r}: this build has no intention "
                           "predictors (cocarry.intention.make_predictor is missing); use "
                           "name = \"none\"") from None
    if horizon < 1:
        raise CocarryError(f"predictor {name!r}: horizon must be >= 1 sample, got {horizon}")
    try:
        return make_predictor(name, horizon, dt, **_kwargs(settings or {}, "predictor"))
    except TypeError as exc:
        raise CocarryError(f"predictor {name!r}: bad settings ({exc})") from None
    except (KeyError, ValueError) as exc:
        raise CocarryError(f"predictor {name!r}: {exc}") from None


def make_estimator_or_constant(name: str, dt: float, settings: dict | None = None):
    """:class:`ConstantImpedance` for ``"constant"``, else
    ``cocarry.impedance.make_estimator(name, dt, **settings)``."""
    if name == "constant":
        if settings:
            raise CocarryError(f"estimator 'constant' takes no settings, got {sorted(settings)}")
        return ConstantImpedance()
    try:
        from ..impedance import make_estimator
    except ImportError:
        raise CocarryError(f"unknown estimator {name!r}: this build has no impedance "
                           "estimators (cocarry.impedance.make_estimator is missing); use "
                           "name = \"constant\"") from None
    try:
        return make_estimator(name, dt, **_kwargs(settings or {}, "estimator"))
    except TypeError as exc:
        raise CocarryError(f"estimator {name!r}: bad settings ({exc})") from None
    except (KeyError, ValueError) as exc:
        raise CocarryError(f"estimator {name!r}: {exc}") from None
