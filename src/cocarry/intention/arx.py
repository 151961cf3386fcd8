"""ARX models: the thesis' ``arx`` + ``forecast`` (Algorithm 1), an improved ARX, and RLS online.

Sign convention (MATLAB's, thesis eq. 3.9/3.10)::

    A(q) y(t) = B(q) u(t − nk) + e(t)
    A(q) = 1 + a1 q⁻¹ + … + a_na q⁻ⁿᵃ,   B(q) = b1 + b2 q⁻¹ + … + b_nb q⁻ⁿᵇ⁺¹

i.e. ``y(t) = −a1 y(t−1) − … − a_na y(t−na) + b1 u(t−nk) + … + b_nb u(t−nk−nb+1)``.
(SysIdentPy uses the opposite sign for the ``a`` coefficients; we never mix them.)

``arx`` (MATLAB, ``InitialCondition='auto'`` for data that start at rest) is the least-squares
fit of that equation over the samples where all regressors exist; we solve it with
column-pivoted QR (LAPACK ``gelsy``), the factorisation MATLAB's backslash uses for
rectangular systems, without any scaling — exactly the numerics the thesis got.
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

import math
from dataclasses import dataclass

import llvmlite.binding
import numpy as np
import scipy.linalg
from numba import types as nbtypes
from numba.extending import get_cython_function_address

from .. import DEFAULT_DT
from .._validation import positive
from ..core.jit import jit
from ..errors import CocarryError
from ._base import OnlinePredictor, Ring

__all__ = [
    "ARXModel",
    "ARXSpec",
    "ArxOnline",
    "IMPROVED_ARX",
    "THESIS_ARX",
    "WindowedARX",
    "fit_arx",
]


def _int(value, name: str, low: int) -> int:
    if isinstance(value, bool) or int(value) != value or value < low:
        raise CocarryError(f"{name}: must be an integer >= {low}, got {value!r}")
    return int(value)


# scipy's LAPACK ``dgelsy`` (the routine behind ``scipy.linalg.lstsq(..., "gelsy")``): the C
# entry point scipy.linalg.cython_lapack exports, registered with LLVM under a name of our own
# and called as an external symbol. Compiled code refers to the symbol by name, not by address,
# so it can be cached on disk (a ctypes pointer cannot: its address changes per process); the
# name is re-registered at every import, before any cached kernel is loaded.
llvmlite.binding.add_symbol(
    "cocarry_scipy_dgelsy",
    get_cython_function_address("scipy.linalg.cython_lapack", "dgelsy"))
_DGELSY = nbtypes.ExternalFunction("cocarry_scipy_dgelsy",
                                   nbtypes.void(*([nbtypes.voidptr] * 13)))


@jit
def _gelsy_fit(Y, U, col, na, nb, nk, start, eps, lwork):
    """Least squares ``X theta = y`` of one axis' ARX regression (regressors of
    :func:`_regressors`: ``-y(t-1) .. -y(t-na), u(t-nk) .. u(t-nk-nb+1)``) by ``dgelsy`` with
    all columns free and ``rcond = eps``. ``Y``, ``U``: (m, 3) windows, ``col`` the axis."""
    m = Y.shape[0]
    n_par = na + nb
    rows = m - start
    X = np.empty((n_par, rows))          # C (n_par, rows) = Fortran (rows, n_par)
    for j in range(1, na + 1):
        for r in range(rows):
            X[j - 1, r] = -Y[start - j + r, col]
    for j in range(nb):
        for r in range(rows):
            X[na + j, r] = U[start - nk - j + r, col]
    b = np.empty(rows)
    for r in range(rows):
        b[r] = Y[start + r, col]
    iv = np.empty(7, np.int32)          # m, n, nrhs, lda, ldb, lwork, rank
    iv[0], iv[1], iv[2], iv[3], iv[4], iv[5], iv[6] = rows, n_par, 1, rows, rows, lwork, 0
    info = np.zeros(1, np.int32)
    jpvt = np.zeros(n_par, np.int32)
    rc = np.array([eps])
    work = np.empty(lwork)
    _DGELSY(iv[0:].ctypes, iv[1:].ctypes, iv[2:].ctypes, X.ctypes, iv[3:].ctypes, b.ctypes,
            iv[4:].ctypes, jpvt.ctypes, rc.ctypes, iv[6:].ctypes, work.ctypes, iv[5:].ctypes,
            info.ctypes)
    return b[:n_par].copy(), info[0]


@jit
def _gain_row(a, b, nk, p, q, horizon, out):
    """First row of ``T^horizon`` for one axis with ``A(q)`` coefficients ``a`` (``na <= p``;
    the missing y slots are zero) and ``B(q)`` coefficients ``b``, written into ``out``
    (``p + q + 1``,): ``horizon`` row-vector products ``g <- g T`` (see
    :func:`_forecast_rows`). Also the compiled ARX mirror's forecast map
    (:mod:`cocarry.intention._arx_kernel`)."""
    na = a.shape[0]
    nb = b.shape[0]
    n = p + q + 1
    T = np.zeros((n, n))
    g = np.zeros(n)
    h = np.empty(n)
    for j in range(na):
        T[0, j] = -a[j]
    for j in range(na, p):          # na = 0: the zero y slot (-0.0, as -A[i, j] of a zero A)
        T[0, j] = -0.0
    for j in range(nb):
        d = nk + j - 1
        T[0, p + d if d >= 0 else n - 1] += b[j]
    for r in range(1, p):
        T[r, r - 1] = 1.0
    T[p, n - 1] = 1.0
    for r in range(1, q):
        T[p + r, p + r - 1] = 1.0
    T[n - 1, n - 1] = 1.0
    g[0] = 1.0
    for _ in range(horizon):
        for c in range(n):
            acc = 0.0
            for r in range(n):
                acc += g[r] * T[r, c]
            h[c] = acc
        g[:] = h
    out[:] = g


@jit
def _forecast_rows(A, B, nk, q, horizon):
    """First row of ``T^horizon`` for each axis' one-step map ``T`` (see
    :meth:`WindowedARX._forecast_gain`), one :func:`_gain_row` per axis, exploiting that ``T``
    is a companion/shift matrix (hand-written: numpy's ``matrix_power`` of a 7x7 costs ~15 µs
    of call overhead in the 2 ms loop, this ~1 µs)."""
    k, p = A.shape
    out = np.zeros((k, p + q + 1))
    for i in range(k):
        _gain_row(A[i], B[i], nk, p, q, horizon, out[i])
    return out


@jit
def _forecast_apply(gy, gu, gf, Y, U, f, x):
    """``sum_k gy[k] Y[-1-k] + sum_k gu[k] U[-1-k] + gf f`` per axis (newest sample first), in
    numpy's summation order (row by row); ``x`` itself when the result is not finite or more
    than 10 m away from it."""
    p, q, n = gy.shape[0], gu.shape[0], Y.shape[0]
    out = np.empty(3)
    ok = True
    for c in range(3):
        a = gy[0, c] * Y[n - 1, c]
        for k in range(1, p):
            a += gy[k, c] * Y[n - 1 - k, c]
        b = gu[0, c] * U[n - 1, c]
        for k in range(1, q):
            b += gu[k, c] * U[n - 1 - k, c]
        v = a + b + gf[c] * f[c]
        out[c] = v
        if not (abs(v - x[c]) <= 10.0):
            ok = False
    if not ok:
        return x.copy()
    return out


def warm_up() -> None:
    """Compile (or load from numba's cache) the windowed ARX's kernels (:func:`_gelsy_fit`,
    :func:`_forecast_rows`, :func:`_forecast_apply`) now, not in a timed cycle."""
    g = _forecast_rows(np.zeros((1, 2)), np.ones((1, 1)), 1, 1, 2)
    _gelsy_fit(np.ones((8, 3)), np.ones((8, 3)), 0, 1, 1, 1, 1, 2.2e-16, 64)
    z = np.zeros((4, 3))
    _forecast_apply(np.ascontiguousarray(g[:, :2].T), np.ones((1, 3)), np.ones(3), z, z,
                    np.zeros(3), np.zeros(3))


def roots_within(a, radius: float) -> bool:
    """True iff every root of ``A(z) = z^n + a_1 z^(n-1) + ... + a_n`` has ``|z| < radius``.

    The Schur–Cohn step-down test on ``A(radius w)``: ``n`` divisions instead of the
    eigenvalues of the companion matrix (``np.roots``: ~30 µs per call, in the refit of an ARX
    predictor inside the 2 ms loop). Same decision as ``max |np.roots(...)| < radius`` except
    for roots within rounding of the radius (tested).
    """
    n = len(a)
    c = [1.0] + [float(a[j]) / radius ** (j + 1) for j in range(n)]
    if not math.isfinite(sum(c)):
        return False
    while len(c) > 1:
        k = c[-1] / c[0]
        if not abs(k) < 1.0:
            return False
        c = [c[i] - k * c[-1 - i] for i in range(len(c) - 1)]
    return True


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
        if self.solver not in ("qr", "svd"):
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
        """MATLAB ``forecast``: simulate ``len(u_future)`` samples after the past data.

        ``y_past``/``u_past`` are aligned (sample k of each), ``u_future`` the inputs of the
        forecast samples. Needs ``len(y_past) >= len(a)``.
        """
        na, nb, nk = len(self.a), len(self.b), self.nk
        n_past, n_fut = len(y_past), len(u_future)
        u = np.concatenate([u_past, u_future])
        y = np.concatenate([y_past, np.zeros(n_fut)])
        a, b = self.a, self.b
        # A plain loop: every output depends on the previous ones (an IIR recursion). With
        # nk = 0 and the input known, scipy.signal.lfilter would do the same; we keep one code
        # path for all (na, nb, nk) and the explicit initial conditions MATLAB uses.
        for t in range(n_past, n_past + n_fut):
            acc = 0.0
            for i in range(na):
                acc -= a[i] * y[t - 1 - i]
            for j in range(nb):
                k = t - nk - j
                if k >= 0:
                    acc += b[j] * u[k]
            y[t] = acc
        return y[n_past:]


def _regressors(w: np.ndarray, u: np.ndarray, na: int, nb: int, nk: int):
    """Rows t = start..n-1 of ``[-w(t-1..t-na), u(t-nk..t-nk-nb+1)]`` and targets ``w(t)``."""
    n = len(w)
    start = max(na, nk + nb - 1)
    if n - start < 1:
        return None, None
    cols = [-w[start - i: n - i] for i in range(1, na + 1)]
    cols += [u[start - nk - j: n - nk - j] for j in range(nb)]
    return np.column_stack(cols), w[start:]


def fit_arx(y, u, spec: ARXSpec = THESIS_ARX) -> ARXModel:
    """Least-squares ARX fit of output ``y`` (n,) on input ``u`` (n,) (see module docstring)."""
    y = np.asarray(y, dtype=float)
    u = np.asarray(u, dtype=float)
    if y.shape != u.shape or y.ndim != 1:
        raise CocarryError(f"fit_arx: y and u must be 1-D of equal length, got {y.shape}, "
                           f"{u.shape}")
    w, uw = y, u
    for _ in range(spec.integrators):
        w = np.diff(w)
        uw = uw[1:]
    X, target = _regressors(w, uw, spec.na, spec.nb, spec.nk)
    n_par = spec.na + spec.nb
    if X is None or X.shape[0] < n_par:
        raise CocarryError(f"fit_arx: need more than {n_par + spec.lag} samples, got {len(y)}")
    if spec.solver == "qr":
        theta = scipy.linalg.lstsq(X, target, lapack_driver="gelsy", check_finite=False)[0]
    else:
        scale = np.sqrt(np.mean(X**2, axis=0))
        used = scale > 0
        theta = np.zeros(n_par)
        if used.any():
            Xs = X[:, used] / scale[used]
            sol = np.linalg.lstsq(Xs, target, rcond=spec.rcond)[0]
            theta[used] = sol / scale[used]
    a_fit = theta[: spec.na]
    b = theta[spec.na:]
    poly = np.concatenate([[1.0], a_fit])
    for _ in range(spec.integrators):
        poly = np.convolve(poly, [1.0, -1.0])
    return ARXModel(a=poly[1:].copy(), b=b.copy(), nk=spec.nk)


class BatchARX:
    """The thesis-protocol interface of an ARX method: ``fit`` on the history of one run (all
    axes), ``forecast`` the next samples from their forces."""

    def __init__(self, spec: ARXSpec):
        self.spec = spec

    def fit(self, y: np.ndarray, u: np.ndarray) -> list[ARXModel]:
        return [fit_arx(y[:, i], u[:, i], self.spec) for i in range(y.shape[1])]

    @staticmethod
    def forecast(models, y, u, u_future) -> np.ndarray:
        return np.column_stack([m.forecast(y[:, i], u[:, i], u_future[:, i])
                                for i, m in enumerate(models)])


class WindowedARX(OnlinePredictor):
    """Online H-step prediction with a batch ARX refitted every ``refit`` samples on the last
    ``window`` samples; the future force is held at its last value over the horizon.

    Cost per sample: the ``H``-step forecast, reduced to three dot products by precomputing its
    linear map once per refit (:meth:`_forecast_gain`), plus, every ``refit`` samples, a
    least-squares fit of ``window`` rows. With
    ``stable_only`` a refit whose ``A(q)`` has a mode growing more than 2× over the horizon
    is discarded (the previous model is kept). ``arx-thesis`` runs without the guard (faithful).

    ``stagger`` (default off) spreads a refit over three samples, one axis per sample (axis
    ``i`` is refitted ``i`` samples after the refit instant, on its window at that sample), so
    that no control cycle pays for three least-squares fits; the models of axes 1 and 2 are
    then one and two samples newer than without it, otherwise the predictions are the same.
    """

    def __init__(self, horizon, dt=DEFAULT_DT, spec: ARXSpec = THESIS_ARX, window: int = 500,
                 refit: int = 20, name: str = "arx", stable_only: bool = True,
                 stagger: bool = False):
        super().__init__(horizon, dt)
        self.stable_only = bool(stable_only)
        self.stagger = bool(stagger)
        self.spec = spec
        self.window = _int(window, "window", 4 * (spec.na + spec.nb) + spec.lag + 2)
        self.refit = _int(refit, "refit", 1)
        if self.stagger and self.refit < 3:
            raise CocarryError(f"refit: must be >= 3 samples with stagger, got {refit}")
        self.name = name

    def _reset(self, x0):
        # the window as a view into a buffer of twice its length: every sample is written at
        # i and i + window, so buf[i + 1 : i + 1 + window] is the window, oldest first, without
        # the copy of np.roll (hand-written: numpy has no ring buffer)
        w = self.window
        self._ybuf = np.tile(x0, (2 * w, 1))
        self._ubuf = np.zeros((2 * w, 3))
        self._i = w - 1
        self._y = self._ybuf[w:]
        self._u = self._ubuf[w:]
        self._n = 0
        self._models = None
        self._gain = None
        self._lapack = None

    def _refit(self, axes) -> None:
        """Refit the models of ``axes`` on their current windows (all of them at once, or kept
        if a fit fails or, with ``stable_only``, is unstable)."""
        m = min(self._n, self.window)
        try:
            if self.spec.solver == "qr" and self.spec.integrators == 0:
                new = self._fit_qr(m, axes)
            else:
                new = [fit_arx(self._y[-m:, i], self._u[-m:, i], self.spec) for i in axes]
        except (CocarryError, np.linalg.LinAlgError):
            return
        if self.stable_only:
            # an H-step forecast of an unstable A(q) explodes: keep the previous model.
            # Allowed: modes that at most double over the horizon (integrator-like roots
            # slightly above 1 are harmless; chosen from 1.01, 1.1, 2 and no guard on
            # mjt1/2 and the recordings, docs/intention.md).
            limit = 2.0 ** (1.0 / self.horizon)
            if not all(roots_within(mdl.a, limit) for mdl in new):
                return
        if self._models is None:
            if len(new) != 3:
                return
            models = new
        else:
            models = list(self._models)
            for i, mdl in zip(axes, new, strict=True):
                models[i] = mdl
        self._models = models
        if self._gain is None or len(axes) == 3:
            self._gain = self._forecast_gain(models)
        else:                       # only the refitted axes' forecast maps change
            p, q, gy, gu, gf = self._forecast_gain(new)
            if p != self._gain[0] or q != self._gain[1]:
                self._gain = self._forecast_gain(models)
            else:
                _, _, GY, GU, GF = self._gain
                for j, i in enumerate(axes):
                    GY[:, i], GU[:, i], GF[i] = gy[:, j], gu[:, j], gf[j]

    def _fit_qr(self, m: int, axes=(0, 1, 2)) -> list[ARXModel]:
        """:func:`fit_arx` of the last ``m`` samples of each axis for the ``qr`` solver without
        integrators, bit for bit: the same regressors and the same LAPACK ``dgelsy`` (scipy's)
        with the same ``cond`` and work size as ``scipy.linalg.lstsq(..., lapack_driver=
        "gelsy")``, called from one compiled function (:func:`_gelsy_fit`) instead of through
        the wrapper's checks and work-size query (18 µs instead of 27 µs per axis)."""
        sp = self.spec
        na, nb, nk = sp.na, sp.nb, sp.nk
        n_par = na + nb
        start = max(na, nk + nb - 1)
        rows = m - start
        if rows < n_par:
            raise CocarryError(f"fit_arx: need more than {n_par + sp.lag} samples, got {m}")
        if self._lapack is None or self._lapack[0] != rows:
            from scipy.linalg import lapack
            from scipy.linalg._basic import _compute_lwork

            X = np.zeros((rows, n_par), order="F")
            fn_lw = lapack.get_lapack_funcs("gelsy_lwork", (X, X[:, 0]))
            eps = float(np.finfo(float).eps)
            self._lapack = (rows, eps, int(_compute_lwork(fn_lw, rows, n_par, 1, eps)))
        _, eps, lwork = self._lapack
        Y, U = self._y[-m:], self._u[-m:]
        models = []
        for i in axes:
            theta, info = _gelsy_fit(Y, U, i, na, nb, nk, start, eps, lwork)
            if info < 0:
                raise np.linalg.LinAlgError(f"gelsy: illegal argument {-info}")
            models.append(ARXModel(a=theta[:na].copy(), b=theta[na:].copy(), nk=nk))
        return models

    def _forecast_gain(self, models):
        """The H-step forecast with the force held is linear in the last samples: with the state
        ``z = [y_t .. y_{t-p+1}, u_t .. u_{t-q+1}, f]`` one step is ``z' = T z`` and
        ``x̂(t + H) = (T^H)[0] · z``. Returns the first rows of ``T^H`` per axis, split into
        the y, u and f parts; computed once per refit (compiled, :func:`_forecast_rows`), so a
        sample costs three dot products instead of three H-step Python recursions
        (:meth:`ARXModel.forecast`, same result to rounding)."""
        nk, nb = self.spec.nk, self.spec.nb
        p = max(max(len(m.a) for m in models), 1)   # na = 0 still gets a (zero) y slot
        q = max(nk + nb - 1, 1)
        A = np.zeros((len(models), p))
        B = np.zeros((len(models), nb))
        for i, m in enumerate(models):
            A[i, : len(m.a)] = m.a
            B[i] = m.b[:nb]
        g = _forecast_rows(A, B, nk, q, self.horizon)
        return p, q, g[:, :p].T.copy(), g[:, p:p + q].T.copy(), g[:, p + q].copy()

    def _step(self, x, f):
        w = self.window
        i = self._i = (self._i + 1) % w
        yb, ub = self._ybuf, self._ubuf
        yb[i] = yb[i + w] = x
        ub[i] = ub[i + w] = f
        self._y = yb[i + 1: i + 1 + w]
        self._u = ub[i + 1: i + 1 + w]
        self._n += 1
        if self._n >= 2 * (self.spec.na + self.spec.nb + self.spec.lag):
            if self._models is None:
                self._refit((0, 1, 2))
            elif self.stagger:
                phase = self._n % self.refit
                if phase < 3:
                    self._refit((phase,))
            elif self._n % self.refit == 0:
                self._refit((0, 1, 2))
        if self._models is None:
            return x.copy()
        _, _, gy, gu, gf = self._gain
        # x̂ = sum_k gy[k] y[t-k] + sum_k gu[k] u[t-k] + gf f (compiled; an unstable refit
        # returns x itself: it must not send the robot away)
        return _forecast_apply(gy, gu, gf, self._y, self._u, f, x)


class ArxOnline(OnlinePredictor):
    """Recursive-least-squares ARX on the velocity increment, O(1) time and memory per sample.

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
                 max_speed: float = 3.0, coupled: bool = False):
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

    def _reset(self, x0):
        n = self.n_par
        self.theta = np.zeros((3, n))
        self.P = np.tile(np.eye(n) * self.p0, (3, 1, 1))
        self._x = x0.copy()
        self._d = Ring(max(self.na, 1) + 1, np.zeros(3))          # scaled increments
        self._f = Ring(self.nk + self.nb + 1, np.zeros(3))        # scaled forces
        self._phi = np.zeros((3, n))
        self._active = np.zeros(3, dtype=bool)

    def _step(self, x, f):
        d_new = (x - self._x) / self.d_scale
        self._x = x.copy()
        self._f.push(f / self.f_scale)  # f_ring.last(k) = f(t - k)
        phi = self._phi                 # regressor of d(t); d_ring.last(i) = d(t - 1 - i)
        for i in range(self.na):
            phi[:, i] = self._d.last(i)
        for j in range(self.nb):
            if self.coupled:  # every axis sees all three force components
                phi[:, self.na + 3 * j: self.na + 3 * j + 3] = self._f.last(self.nk + j)
            else:
                phi[:, self.na + j] = self._f.last(self.nk + j)
        if self.bias:
            phi[:, -1] = 1.0
        self._update(phi, d_new)
        self._d.push(d_new)
        return self._predict(x, f)

    def _update(self, phi: np.ndarray, y: np.ndarray) -> None:
        energy = np.abs(phi[:, : self.n_par - int(self.bias)]).max(axis=1)
        active = (energy > self.dead_zone) | (np.abs(y) > self.dead_zone)
        self._active = active
        if not active.any():
            return
        P = self.P
        Pphi = np.einsum("aij,aj->ai", P, phi)
        denom = self.lam + np.einsum("ai,ai->a", phi, Pphi)
        K = Pphi / denom[:, None]
        err = y - np.einsum("ai,ai->a", self.theta, phi)
        m = active[:, None]
        self.theta += np.where(m, K * err[:, None], 0.0)
        newP = (P - K[:, :, None] * Pphi[:, None, :]) / self.lam
        newP = 0.5 * (newP + newP.transpose(0, 2, 1))
        tr = np.einsum("aii->a", newP)
        cap = self.p_max * self.n_par
        over = tr > cap
        if over.any():
            newP[over] *= (cap / tr[over])[:, None, None]
        self.P = np.where(m[:, :, None], newP, P)

    def _predict(self, x, f):
        """Sum of the next ``H`` increments of the fitted model, future force held at f(t).

        The increments obey the IIR recursion ``d(k) = Σ a_i d(k−i) + g(k)`` with a known
        input term ``g``; scipy's ``lfilter`` runs it (initial state from the newest
        increments) instead of a Python loop over the horizon.
        """
        from scipy.signal import lfilter

        H, na, nb, nk = self.horizon, self.na, self.nb, self.nk
        th = self.theta
        fs = f / self.f_scale
        # input term g(k), k = 1..H: force taps f(t+k-nk-j) — held value once in the future
        g = np.empty((3, H))
        g[:] = th[:, -1:] if self.bias else 0.0
        for j in range(nb):
            lag = nk + j - 1          # f(t + k - nk - j) with k = 1 is f(t - lag)
            # tap matrix: axis <- force component (diagonal unless coupled)
            M = (th[:, na + 3 * j: na + 3 * j + 3] if self.coupled
                 else np.diag(th[:, na + j]))
            n_past = min(max(lag, 0), H)
            if n_past:
                past = np.array([self._f.last(lag - k) for k in range(n_past)])
                g[:, :n_past] += M @ past.T
            g[:, n_past:] += (M @ fs)[:, None]
        total = np.empty(3)
        den = np.concatenate([[1.0], np.zeros(na)])
        for ax in range(3):
            if not self._active[ax]:
                total[ax] = 0.0       # at rest with no force: no motion predicted
                continue
            a = th[ax, :na]
            den[1:] = -a
            zi = np.array([sum(a[i] * self._d.last(i - k)[ax] for i in range(k, na))
                           for k in range(na)])
            dk = lfilter([1.0], den, g[ax], zi=zi)[0] if na else g[ax]
            total[ax] = dk.sum()
        dmax = self.max_speed * self.dt / self.d_scale * H
        np.clip(total, -dmax, dmax, out=total)
        return x + total * self.d_scale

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
