"""ARX models: the thesis' ``arx`` + ``forecast`` (Algorithm 1), an improved ARX, and RLS online.

Sign convention (MATLAB's, thesis eq. 3.9/3.10)::

    A(q) y(t) = B(q) u(t − nk) + e(t)
    A(q) = 1 + a1 q⁻¹ + … + a_na q⁻ⁿᵃ,   B(q) = b1 + b2 q⁻¹ + … + b_nb q⁻ⁿᵇ⁺¹

i.e. ``y(t) = −a1 y(t−1) − … − a_na y(t−na) + b1 u(t−nk) + … + b_nb u(t−nk−nb+1)``.
(SysIdentPy uses the opposite sign for the ``a`` coefficients; we never mix them.)

``arx`` (MATLAB, ``InitialCondition='auto'`` for data that start at rest) is the least-squares
fit of that equation over the samples where all regressors exist; we solve it with
column-pivoted QR (LAPACK ``gelsy``), the factorisation MATLAB's backslash uses for
rectangular systems, without any scaling — exactly the numerics the thesis got. The fit, the
forecast recursion and the online predictors are computed by the compiled core
(:mod:`cocarry.core.pred_arx`, :mod:`cocarry.core.pred_rls`); the classes here check the
settings and the input, own the core's arrays and read the results back.
``forecast(sys, past, K, future_u)`` of an ARX model is the noise-free recursion of the equation
above started from the last ``na`` past outputs (the optimal K-step predictor of an ARX model
whose future inputs are known is the simulation with e = 0), which is what :meth:`ARXModel.forecast`
does.

The improved model (:data:`IMPROVED_ARX`) adds what the physics says: force drives acceleration,
so ``A(q)`` contains a known integrator ``(1 − q⁻¹)^r`` and only the remaining dynamics are fitted,
on the differenced output, with every regressor scaled to unit RMS and an SVD least-squares
solution that drops directions the data do not excite (minimum-norm; a non-moving axis gets a
zero model instead of noise). With ``r = 1, na = 1, nb = 3, nk = 0`` the model can represent
Numerov's formula ``Δ²x(t) = dt²/12m (f(t) + 10 f(t−1) + f(t−2))``, exact for quintic
(minimum-jerk) segments with ``f = m·a``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import DEFAULT_DT
from .._validation import positive
from ..core import pred_arx as core
from ..core import pred_rls as rls
from ..errors import CocarryError
from ._base import OnlinePredictor, guard_fields, warm_up

__all__ = [
    "ARXModel",
    "ARXSpec",
    "ArxOnline",
    "IMPROVED_ARX",
    "THESIS_ARX",
    "WindowedARX",
    "fit_arx",
    "roots_within",
    "warm_up",
]


def _int(value, name: str, low: int) -> int:
    if isinstance(value, bool) or int(value) != value or value < low:
        raise CocarryError(f"{name}: must be an integer >= {low}, got {value!r}")
    return int(value)


def roots_within(a, radius: float) -> bool:
    """True iff every root of ``A(z) = z^n + a_1 z^(n-1) + ... + a_n`` has ``|z| < radius``
    (the Schur–Cohn test of the core, :func:`cocarry.core.pred_arx.roots_within`; False for
    non-finite coefficients)."""
    return bool(core.roots_within(np.array(a, dtype=float).ravel(), float(radius)))


@dataclass(frozen=True)
class ARXSpec:
    """Structure and numerics of a batch ARX fit.

    ``na, nb, nk`` as in MATLAB; ``integrators`` known factors ``(1 − q⁻¹)`` in ``A(q)``;
    ``solver`` ``'qr'`` (unscaled column-pivoted QR, MATLAB-like) or ``'svd'`` (unit-RMS scaled
    regressors, truncated SVD with relative tolerance ``rcond``).
    """

    na: int = 5
    nb: int = 1
    nk: int = 1
    integrators: int = 0
    solver: str = "qr"
    rcond: float = 1e-10

    def __post_init__(self):
        _int(self.na, "na", 0)
        _int(self.nb, "nb", 1)
        _int(self.nk, "nk", 0)
        _int(self.integrators, "integrators", 0)
        if self.solver not in core.SOLVER:
            raise CocarryError(f"solver: expected 'qr' or 'svd', got {self.solver!r}")
        positive(self.rcond, "rcond")

    @property
    def lag(self) -> int:
        """Past samples needed by one step of the recursion on ``y``."""
        return max(self.na + self.integrators, self.nk + self.nb - 1, 1)


THESIS_ARX = ARXSpec(na=5, nb=1, nk=1, integrators=0, solver="qr")
"""The thesis' ARX (§3.2): na = 5, nb = 1, nk = 1, plain least squares."""

IMPROVED_ARX = ARXSpec(na=1, nb=3, nk=0, integrators=1, solver="svd")
"""Our improved ARX: one known integrator, one fitted pole, three force taps, scaled SVD LS."""


@dataclass
class ARXModel:
    """A fitted single-output ARX model. ``a`` are the coefficients of the *full* ``A(q)``
    (known integrators multiplied in), MATLAB sign convention; ``b`` of ``B(q)``."""

    a: np.ndarray
    b: np.ndarray
    nk: int

    def forecast(self, y_past: np.ndarray, u_past: np.ndarray, u_future: np.ndarray):
        """MATLAB ``forecast``: simulate ``len(u_future)`` samples after the past data
        (:func:`cocarry.core.pred_arx.arx_simulate`).

        ``y_past``/``u_past`` are aligned (sample k of each), ``u_future`` the inputs of the
        forecast samples. Needs ``len(y_past) >= len(a)``.
        """
        y = np.ascontiguousarray(y_past, dtype=float)
        u = np.concatenate([np.asarray(u_past, dtype=float), np.asarray(u_future, dtype=float)])
        if y.ndim != 1 or u.ndim != 1 or len(u) != len(y) + len(u_future):
            raise CocarryError(f"forecast: 1-D y_past, u_past of equal length and 1-D u_future "
                               f"expected, got {np.shape(y_past)}, {np.shape(u_past)}, "
                               f"{np.shape(u_future)}")
        if len(y) < len(self.a):
            raise CocarryError(f"forecast: needs at least {len(self.a)} past samples, got "
                               f"{len(y)}")
        out = np.empty(len(u_future))
        core.arx_simulate(np.ascontiguousarray(self.a, dtype=float),
                          np.ascontiguousarray(self.b, dtype=float), int(self.nk), y, u, out)
        return out


def _regressors(w: np.ndarray, u: np.ndarray, na: int, nb: int, nk: int):
    """Rows t = start..n-1 of ``[-w(t-1..t-na), u(t-nk..t-nk-nb+1)]`` and targets ``w(t)``
    (:func:`cocarry.core.pred_arx.arx_regressors`); ``(None, None)`` without a row."""
    XT, t = core.arx_regressors(np.ascontiguousarray(w, dtype=float),
                                np.ascontiguousarray(u, dtype=float), int(na), int(nb), int(nk))
    if t.shape[0] < 1:
        return None, None
    return XT.T, t


def _fit_columns(y: np.ndarray, u: np.ndarray, spec: ARXSpec) -> list[ARXModel]:
    """One core fit per column of the ``(n, k)`` arrays ``y``, ``u``."""
    n_a = spec.na + spec.integrators
    y = np.ascontiguousarray(y, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    models = []
    for col in range(y.shape[1]):
        a, b = np.empty(n_a), np.empty(spec.nb)
        code = core.arx_fit(y, u, col, spec.na, spec.nb, spec.nk, spec.integrators,
                            core.SOLVER[spec.solver], float(spec.rcond), a, b)
        if code == core.FIT["too-few-rows"]:
            raise CocarryError(f"fit_arx: need more than {spec.na + spec.nb + spec.lag} "
                               f"samples, got {len(y)}")
        if code != core.FIT["ok"]:
            raise CocarryError("fit_arx: the least-squares solver failed (LAPACK)")
        models.append(ARXModel(a=a, b=b, nk=spec.nk))
    return models


def fit_arx(y, u, spec: ARXSpec = THESIS_ARX) -> ARXModel:
    """Least-squares ARX fit of output ``y`` (n,) on input ``u`` (n,) (see module docstring;
    the core's :func:`~cocarry.core.pred_arx.arx_fit`, the fit the online predictor uses)."""
    y = np.asarray(y, dtype=float)
    u = np.asarray(u, dtype=float)
    if y.shape != u.shape or y.ndim != 1:
        raise CocarryError(f"fit_arx: y and u must be 1-D of equal length, got {y.shape}, "
                           f"{u.shape}")
    if not (np.isfinite(y).all() and np.isfinite(u).all()):
        raise CocarryError("fit_arx: y and u must be finite")
    return _fit_columns(y[:, None], u[:, None], spec)[0]


class BatchARX:
    """The thesis-protocol interface of an ARX method: ``fit`` on the history of one run (all
    axes), ``forecast`` the next samples from their forces."""

    def __init__(self, spec: ARXSpec):
        self.spec = spec

    def fit(self, y: np.ndarray, u: np.ndarray) -> list[ARXModel]:
        return _fit_columns(y, u, self.spec)

    @staticmethod
    def forecast(models, y, u, u_future) -> np.ndarray:
        return np.column_stack([m.forecast(y[:, i], u[:, i], u_future[:, i])
                                for i, m in enumerate(models)])


class WindowedARX(OnlinePredictor):
    """Online H-step prediction with a batch ARX refitted every ``refit`` samples on the last
    ``window`` samples; the future force is held at its last value over the horizon
    (compiled: :mod:`cocarry.core.pred_arx`).

    Cost per sample: the ``H``-step forecast, a precomputed linear map (three dot products),
    plus, every ``refit`` samples, a least-squares fit of ``window`` rows per axis. With
    ``stable_only`` a refit whose ``A(q)`` has a mode growing more than 2× over the horizon
    is discarded (the previous model is kept). ``arx-thesis`` runs without the guard (faithful).

    ``stagger`` (default off) spreads a refit over three samples, one axis per sample (axis
    ``i`` is refitted ``i`` samples after the refit instant, on its window at that sample), so
    that no control cycle pays for three least-squares fits; the models of axes 1 and 2 are
    then one and two samples newer than without it, otherwise the predictions are the same.
    """

    def __init__(self, horizon, dt=DEFAULT_DT, spec: ARXSpec = THESIS_ARX, window: int = 500,
                 refit: int = 20, name: str = "arx", stable_only: bool = True,
                 stagger: bool = False, guard: bool = True, guard_memory: float = 2.0):
        super().__init__(horizon, dt)
        if not isinstance(spec, ARXSpec):
            raise CocarryError(f"spec: expected an ARXSpec, got {type(spec).__name__}")
        self.stable_only = bool(stable_only)
        self.stagger = bool(stagger)
        self.spec = spec
        self.window = _int(window, "window", 4 * (spec.na + spec.nb) + spec.lag + 2)
        self.refit = _int(refit, "refit", 1)
        if self.stagger and self.refit < 3:
            raise CocarryError(f"refit: must be >= 3 samples with stagger, got {refit}")
        self.name = name
        na, nb, nk, r = spec.na, spec.nb, spec.nk, spec.integrators
        p, q = max(na + r, 1), max(nk + nb - 1, 1)
        w = self.window
        # an H-step forecast of an unstable A(q) explodes. Allowed: modes that at most double
        # over the horizon (integrator-like roots slightly above 1 are harmless; chosen from
        # 1.01, 1.1, 2 and no guard on mjt1/2 and the recordings, docs/intention.md).
        self._build("arx-window", core.ARX_PARAMS, core.ARX_STATE, window=w,
                    refit=self.refit, na=na, nb=nb, nk=nk, integrators=r,
                    solver=core.SOLVER[spec.solver], rcond=float(spec.rcond),
                    stable_only=float(self.stable_only), radius=2.0 ** (1.0 / self.horizon),
                    stagger=float(self.stagger), p=p, q=q, thresh=2 * (na + nb + spec.lag),
                    ybuf=(2 * w, 3), ubuf=(2 * w, 3), a=(3, na + r), b=(3, nb),
                    gain=(3, p + q + 1), new_a=(3, na + r), new_b=(3, nb),
                    **guard_fields(guard, guard_memory, self.horizon, self.dt))

    @property
    def models(self) -> list[ARXModel] | None:
        """The current per-axis models (copies), ``None`` before the first fit."""
        S = core.ARX_STATE
        if S.get(self._s, "have") == 0.0:
            return None
        A, B = S.view(self._s, "a"), S.view(self._s, "b")
        return [ARXModel(a=A[i].copy(), b=B[i].copy(), nk=self.spec.nk) for i in range(3)]

    @property
    def refit_event(self) -> str:
        """What the last step's refit did: ``none`` (no refit), ``accepted``, ``failed`` or
        ``unstable`` (discarded by ``stable_only``)."""
        code = int(core.ARX_STATE.get(self._s, "event"))
        return next(k for k, v in core.EVENT.items() if v == code)

    def window_samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The positions and forces the next refit sees, ``(m, 3)`` each, oldest first."""
        S = core.ARX_STATE
        w = self.window
        m = min(int(S.get(self._s, "n")), w)
        i = int(S.get(self._s, "newest"))
        rows = slice(i + 1 + w - m, i + 1 + w)
        return S.view(self._s, "ybuf")[rows].copy(), S.view(self._s, "ubuf")[rows].copy()


class ArxOnline(OnlinePredictor):
    """Recursive-least-squares ARX on the velocity increment, O(1) time and memory per sample
    (compiled: :mod:`cocarry.core.pred_rls`).

    Model per axis (``d(t) = x(t) − x(t−1)``, one known integrator)::

        d(t) = a1 d(t−1) + … + a_na d(t−na) + b1 f(t−nk) + … + b_nb f(t−nk−nb+1) [+ c]

    fitted by exponentially-weighted RLS (forgetting factor ``lam``). The H-step prediction
    iterates the model with the force held at ``f(t)`` and sums the increments. With
    ``coupled=True`` each axis uses all three force components (a 3×3 admittance per tap).

    Robustness (plain RLS diverges on noise-free 500 Hz data):

    * regressors and target are scaled (``d`` by ``d_scale`` m/sample, ``f`` by ``f_scale`` N);
    * the covariance is symmetrised every update and its trace is capped at ``p_max · n``;
    * updates are skipped while the regressor carries no information (``|φ| < dead_zone``,
      the motion has stopped and the force is ~zero), so forgetting does not blow ``P`` up;
    * the predicted displacement is clipped to ``max_speed · H · dt``;
    * an axis at exact rest (no force, no motion) predicts no motion.
    """

    name = "arx-online"

    def __init__(self, horizon, dt=DEFAULT_DT, na: int = 2, nb: int = 2, nk: int = 1,
                 bias: bool = True, lam: float = 0.995, p0: float = 100.0, p_max: float = 1e4,
                 d_scale: float | None = None, f_scale: float = 10.0, dead_zone: float = 1e-3,
                 max_speed: float = 3.0, coupled: bool = False, guard: bool = True,
                 guard_memory: float = 2.0):
        super().__init__(horizon, dt)
        self.coupled = bool(coupled)
        self._nf = 3 if self.coupled else 1   # force components per tap and axis
        self.na = _int(na, "na", 0)
        self.nb = _int(nb, "nb", 1)
        self.nk = _int(nk, "nk", 0)
        self.bias = bool(bias)
        if not 0.5 < lam <= 1.0:
            raise CocarryError(f"lam: forgetting factor must be in (0.5, 1], got {lam!r}")
        self.lam = float(lam)
        self.p0 = positive(p0, "p0")
        self.p_max = positive(p_max, "p_max")
        # default increment scale: 0.2 m/s worth of motion per sample
        self.d_scale = positive(d_scale, "d_scale") if d_scale is not None else 0.2 * self.dt
        self.f_scale = positive(f_scale, "f_scale")
        self.dead_zone = positive(dead_zone, "dead_zone", allow_zero=True)
        self.max_speed = positive(max_speed, "max_speed")
        self.n_par = self.na + self._nf * self.nb + int(self.bias)
        n = self.n_par
        self._build("arx-rls", rls.RLS_PARAMS, rls.RLS_STATE, na=self.na, nb=self.nb,
                    nk=self.nk, bias=float(self.bias), coupled=float(self.coupled), n_par=n,
                    lam=self.lam, p0=self.p0, p_max=self.p_max, d_scale=self.d_scale,
                    f_scale=self.f_scale, dead_zone=self.dead_zone, max_speed=self.max_speed,
                    theta=(3, n), P=(3, n, n), d_ring=(max(self.na, 1) + 1, 3),
                    f_ring=(self.nk + self.nb + 1, 3), phi=(3, n), Pphi=(n,),
                    hist=(max(self.na, 1),),
                    **guard_fields(guard, guard_memory, self.horizon, self.dt))

    @property
    def theta(self) -> np.ndarray:
        """The scaled coefficients per axis, ``(3, n_par)`` (a copy)."""
        return rls.RLS_STATE.get(self._s, "theta")

    @property
    def P(self) -> np.ndarray:
        """The RLS covariance per axis, ``(3, n_par, n_par)`` (a copy)."""
        return rls.RLS_STATE.get(self._s, "P")

    @property
    def coefficients(self) -> dict:
        """Current ``a`` (A(q) of the increment model, MATLAB sign), ``b`` [m/sample per N]
        and bias ``c`` [m/sample], per axis, in physical units."""
        th = self.theta
        a = -th[:, : self.na]
        b = th[:, self.na: self.na + self._nf * self.nb] * self.d_scale / self.f_scale
        if self.coupled:
            b = b.reshape(3, self.nb, 3)
        c = th[:, -1] * self.d_scale if self.bias else np.zeros(3)
        return {"a": a, "b": b, "c": c}

