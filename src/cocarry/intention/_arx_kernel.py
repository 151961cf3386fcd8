"""Compiled step of the windowed ARX intention predictor (``arx-thesis``), for the numba driver.

Mirrors, and must stay equal to, the Python reference :class:`cocarry.intention.arx.WindowedARX`
(``src/cocarry/intention/arx.py``: ``_reset``, ``_step``, ``_refit``, ``_fit_qr``,
``_forecast_gain`` / ``_forecast_rows``, ``_forecast_apply``, ``roots_within``, the ``stagger``
schedule and the failure paths that keep the previous model) together with the input check of
:meth:`cocarry.intention._base.OnlinePredictor.step`. The Python class is the reference; the
replay test ``tests/intention/test_arx_kernel.py`` drives both with the same inputs (a recorded
thesis_ch6 run and synthetic sequences) and asserts bit-identical predictions, models and
forecast maps at every step.

Supported: the ``qr`` solver without integrators (what ``arx-thesis`` uses: na = 5, nb = 1,
nk = 1), any window / refit, ``stable_only`` and ``stagger`` both ways. The least squares is the
same compiled :func:`cocarry.intention.arx._gelsy_fit` (scipy's LAPACK ``dgelsy``) the Python
class calls, so the fitted coefficients are the same bits.

Layout (all arrays C-contiguous; built by :func:`pack_arx`)::

    ipar  int64 (12,)   constants: see the I_* indices below
    fpar  float64 (2,)  constants: [rcond eps of gelsy, stable_only root radius 2**(1/H)]
    lwork int64 (window + 1,)   dgelsy work size by number of regression rows (as scipy's)
    istate int64 (4,)   [ring index i, samples seen n, have a model (0/1), last refit event]
    ybuf  float64 (2 * window, 3)   position ring, each sample at i and i + window
    ubuf  float64 (2 * window, 3)   force ring, same indexing
    model float64 (3, na + nb)      per axis [a_1 .. a_na, b_1 .. b_nb] (MATLAB signs)
    gain  float64 (3, p + q + 1)    per axis the first row of T^H: [y part (p), u part (q), f]

with ``p = max(na, 1)``, ``q = max(nk + nb - 1, 1)``. The window (oldest first) is
``ybuf[i + 1 : i + 1 + window]``.

Refit events (``istate[3]``, set by every step): 0 no refit this step, 1 refit accepted,
2 refit failed (too few rows, or dgelsy reported an illegal argument; previous model kept),
3 refit rejected by the ``stable_only`` guard (previous model kept).

:func:`arx_reset` is ``predictor.reset(x0)`` on the packed arrays (the driver may pack once
and reset in compiled code). Status codes of :func:`arx_step`: 0 ok; 1 ``x`` or ``f`` not
finite (the Python ``step`` raises :class:`~cocarry.errors.CocarryError`); the state is then
unchanged and ``x_hat`` not written.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.jit import jit
from ..errors import CocarryError
from .arx import WindowedARX, _gain_row, _gelsy_fit

__all__ = ["arx_refit", "arx_reset", "arx_step", "pack_arx", "warm_up"]

# ipar indices
I_WINDOW, I_REFIT, I_NA, I_NB, I_NK, I_HORIZON = 0, 1, 2, 3, 4, 5
I_STAGGER, I_STABLE, I_P, I_Q, I_START, I_THRESH = 6, 7, 8, 9, 10, 11
# istate indices
S_I, S_N, S_HAVE, S_EVENT = 0, 1, 2, 3
EV_NONE, EV_ACCEPTED, EV_FAILED, EV_UNSTABLE = 0, 1, 2, 3


def pack_arx(predictor):
    """Arrays ``(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain)`` (layout in the module
    docstring) holding ``predictor``'s configuration and current state; normally called right
    after ``predictor.reset(x0)``, but any state of a started predictor is packed exactly.

    Raises :class:`CocarryError` for anything but a :class:`WindowedARX` with the ``qr`` solver
    and no integrators (``arx-thesis``), or one not yet reset.
    """
    if type(predictor) is not WindowedARX:
        raise CocarryError(f"pack_arx: the compiled ARX step supports WindowedARX "
                           f"(arx-thesis) only, got {type(predictor).__name__}")
    sp = predictor.spec
    if sp.solver != "qr" or sp.integrators != 0:
        raise CocarryError(f"pack_arx: the compiled ARX step supports the 'qr' solver without "
                           f"integrators (arx-thesis) only, got solver={sp.solver!r}, "
                           f"integrators={sp.integrators}")
    if not predictor._started:
        raise CocarryError("pack_arx: call predictor.reset(x0) before packing it")
    from scipy.linalg import lapack
    from scipy.linalg._basic import _compute_lwork

    na, nb, nk, w = sp.na, sp.nb, sp.nk, predictor.window
    n_par = na + nb
    start = max(na, nk + nb - 1)
    p, q = max(na, 1), max(nk + nb - 1, 1)
    thresh = 2 * (na + nb + sp.lag)
    ipar = np.array([w, predictor.refit, na, nb, nk, predictor.horizon, int(predictor.stagger),
                     int(predictor.stable_only), p, q, start, thresh], np.int64)
    eps = float(np.finfo(float).eps)                    # as WindowedARX._fit_qr
    fpar = np.array([eps, 2.0 ** (1.0 / predictor.horizon)])   # as WindowedARX._refit
    lwork = np.zeros(w + 1, np.int64)
    for rows in range(n_par, w - start + 1):        # the work size _fit_qr asks scipy for
        X = np.zeros((rows, n_par), order="F")
        fn_lw = lapack.get_lapack_funcs("gelsy_lwork", (X, X[:, 0]))
        lwork[rows] = int(_compute_lwork(fn_lw, rows, n_par, 1, eps))
    have = predictor._models is not None
    istate = np.array([predictor._i, predictor._n, int(have), EV_NONE], np.int64)
    ybuf = np.ascontiguousarray(predictor._ybuf, dtype=np.float64).copy()
    ubuf = np.ascontiguousarray(predictor._ubuf, dtype=np.float64).copy()
    model = np.zeros((3, n_par))
    gain = np.zeros((3, p + q + 1))
    if have:
        _, _, GY, GU, GF = predictor._gain
        for c, mdl in enumerate(predictor._models):
            model[c, :na] = mdl.a
            model[c, na:] = mdl.b
            gain[c, :p] = GY[:, c]
            gain[c, p:p + q] = GU[:, c]
            gain[c, p + q] = GF[c]
    return ipar, fpar, lwork, istate, ybuf, ubuf, model, gain


@jit
def _roots_within(a, radius):
    """:func:`cocarry.intention.arx.roots_within` (Schur-Cohn step-down), same arithmetic:
    ``radius ** float(j + 1)`` is C ``pow`` like Python's float power, the finiteness test sums
    left to right like Python 3.11's ``sum``."""
    n = a.shape[0]
    c = np.empty(n + 1)
    d = np.empty(n + 1)
    c[0] = 1.0
    for j in range(n):
        c[j + 1] = a[j] / radius ** float(j + 1)
    s = 0.0
    for j in range(n + 1):
        s += c[j]
    if not math.isfinite(s):
        return False
    m = n + 1
    while m > 1:
        k = c[m - 1] / c[0]
        if not abs(k) < 1.0:
            return False
        for i in range(m - 1):
            d[i] = c[i] - k * c[m - 1 - i]
        for i in range(m - 1):
            c[i] = d[i]
        m -= 1
    return True


@jit
def arx_refit(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain, a0, a1):
    """``WindowedARX._refit(range(a0, a1))`` on the current window: fit the axes, keep the
    previous model on a failed fit or (``stable_only``) an unstable one, update their forecast
    maps. Returns (and stores in ``istate[3]``) the refit event code."""
    w = ipar[I_WINDOW]
    na, nb, nk = ipar[I_NA], ipar[I_NB], ipar[I_NK]
    p, q, start = ipar[I_P], ipar[I_Q], ipar[I_START]
    n_par = na + nb
    i = istate[S_I]
    m = min(istate[S_N], w)
    rows = m - start
    if rows < n_par:
        istate[S_EVENT] = EV_FAILED
        return EV_FAILED
    Y = ybuf[i + 1 + w - m: i + 1 + w]
    U = ubuf[i + 1 + w - m: i + 1 + w]
    new = np.empty((3, n_par))
    for ax in range(a0, a1):
        theta, info = _gelsy_fit(Y, U, ax, na, nb, nk, start, fpar[0], lwork[rows])
        if info < 0:
            istate[S_EVENT] = EV_FAILED
            return EV_FAILED
        new[ax] = theta
    if ipar[I_STABLE] != 0:
        for ax in range(a0, a1):
            if not _roots_within(new[ax, :na], fpar[1]):
                istate[S_EVENT] = EV_UNSTABLE
                return EV_UNSTABLE
    if istate[S_HAVE] == 0 and (a0 != 0 or a1 != 3):
        istate[S_EVENT] = EV_FAILED      # unreachable: the first fit is of all three axes
        return EV_FAILED
    H = ipar[I_HORIZON]
    for ax in range(a0, a1):
        model[ax] = new[ax]
        _gain_row(model[ax, :na], model[ax, na:], nk, p, q, H, gain[ax])
    istate[S_HAVE] = 1
    istate[S_EVENT] = EV_ACCEPTED
    return EV_ACCEPTED


@jit
def arx_step(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain, x, f, x_hat):
    """One sample of ``WindowedARX.step(x, f)``: measured position ``x`` (3,) [m] and force
    ``f`` (3,) [N] -> the prediction of the position ``horizon`` samples ahead written into
    ``x_hat`` (3,). Mutates ``istate``, ``ybuf``, ``ubuf``, ``model``, ``gain``. Returns the
    status code (0 ok, 1 non-finite input: nothing changed)."""
    # OnlinePredictor.step / _vec3: one float sum per vector is finite iff every element is
    if not math.isfinite(x[0] + x[1] + x[2]):
        return 1
    if not math.isfinite(f[0] + f[1] + f[2]):
        return 1
    w = ipar[I_WINDOW]
    i = (istate[S_I] + 1) % w
    istate[S_I] = i
    for c in range(3):
        ybuf[i, c] = x[c]
        ybuf[i + w, c] = x[c]
        ubuf[i, c] = f[c]
        ubuf[i + w, c] = f[c]
    n = istate[S_N] + 1
    istate[S_N] = n
    istate[S_EVENT] = EV_NONE
    if n >= ipar[I_THRESH]:
        refit = ipar[I_REFIT]
        if istate[S_HAVE] == 0:
            arx_refit(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain, 0, 3)
        elif ipar[I_STAGGER] != 0:
            phase = n % refit
            if phase < 3:
                arx_refit(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain, phase, phase + 1)
        elif n % refit == 0:
            arx_refit(ipar, fpar, lwork, istate, ybuf, ubuf, model, gain, 0, 3)
    if istate[S_HAVE] == 0:
        for c in range(3):
            x_hat[c] = x[c]
        return 0
    # _forecast_apply: newest sample is ybuf[i + w]; x itself when any axis is not finite or
    # more than 10 m away from it
    p, q = ipar[I_P], ipar[I_Q]
    ok = True
    for c in range(3):
        g = gain[c]
        a = g[0] * ybuf[i + w, c]
        for k in range(1, p):
            a += g[k] * ybuf[i + w - k, c]
        b = g[p] * ubuf[i + w, c]
        for k in range(1, q):
            b += g[p + k] * ubuf[i + w - k, c]
        v = a + b + g[p + q] * f[c]
        x_hat[c] = v
        if not (abs(v - x[c]) <= 10.0):
            ok = False
    if not ok:
        for c in range(3):
            x_hat[c] = x[c]
    return 0


@jit
def arx_reset(ipar, istate, ybuf, ubuf, model, gain, x0):
    """``WindowedARX._reset(x0)`` on packed arrays: the window filled with ``x0`` (3,) and zero
    force, no model. Returns 0, or 1 (nothing changed) when ``x0`` is not finite (the Python
    ``reset`` raises)."""
    if not math.isfinite(x0[0] + x0[1] + x0[2]):
        return 1
    w = ipar[I_WINDOW]
    for r in range(2 * w):
        for c in range(3):
            ybuf[r, c] = x0[c]
            ubuf[r, c] = 0.0
    model[:, :] = 0.0
    gain[:, :] = 0.0
    istate[S_I] = w - 1
    istate[S_N] = 0
    istate[S_HAVE] = 0
    istate[S_EVENT] = EV_NONE
    return 0


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`arx_step`, :func:`arx_refit` and
    :func:`arx_reset` for C-contiguous float64 / int64 arrays, outside a timed loop."""
    p = WindowedARX(5, window=40, refit=3, stagger=True)
    x = np.zeros(3)
    p.reset(x)
    st = pack_arx(p)
    xh = np.empty(3)
    for k in range(30):
        arx_step(*st, x + 1e-3 * k, x + 1e-2 * (k % 3), xh)
    arx_reset(st[0], *st[3:], x)
