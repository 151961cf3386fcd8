"""ARX: the one least-squares fit (online window and offline batch) and the windowed predictor.

Sign convention (MATLAB's, thesis eq. 3.9/3.10)::

    A(q) y(t) = B(q) u(t − nk) + e(t)
    A(q) = 1 + a1 q⁻¹ + … + a_na q⁻ⁿᵃ,   B(q) = b1 + b2 q⁻¹ + … + b_nb q⁻ⁿᵇ⁺¹

**Fit** (:func:`arx_fit`): ``integrators`` known factors ``(1 − q⁻¹)`` are taken out of ``y`` by
differencing, the rows ``t = start … n−1`` of ``[−w(t−1) … −w(t−na), u(t−nk) … u(t−nk−nb+1)]``
(:func:`arx_regressors`) are solved for the coefficients, and the integrators are multiplied
back into ``A(q)``. Solvers: ``qr`` — LAPACK ``dgelsy`` (column-pivoted QR, what MATLAB's
backslash uses for rectangular systems) with ``rcond`` = machine epsilon and no scaling, the
numerics the thesis got; called as scipy's LAPACK through a registered external symbol
(cacheable: compiled code refers to it by name); ``svd`` — every column scaled to unit RMS
(an all-zero column gets a zero coefficient) and LAPACK ``dgelsd`` (``np.linalg.lstsq``,
truncated SVD with relative tolerance ``rcond``, minimum norm), scipy's too.

**Forecast.** :func:`arx_simulate` is MATLAB's ``forecast`` of a model with known future
input: the noise-free recursion from the last past outputs. The online predictor holds the
force over the horizon, so its ``H``-step forecast is linear in the last samples: with
``z = [y_t … y_{t−p+1}, u_t … u_{t−q+1}, f]`` one step is ``z' = T z`` and ``x̂(t + H) =
(T^H)[0] · z``; :func:`arx_gain_row` computes that first row once per refit.

**Windowed predictor** (``arx-window`` kind: ``arx-thesis``, ``arx``): the last ``window``
positions and forces in a ring stored twice (each sample at ``i`` and ``i + window``, so the
window is one contiguous slice); refitted every ``refit`` samples once ``thresh`` samples were
seen (the first fit: all three axes; with ``stagger`` axis ``k`` of later refits on the ``k``-th
sample after the refit instant, so no sample pays for three fits). A refit that fails, or (with
``stable_only``) whose ``A(q)`` has a root of modulus ``>= radius`` (Schur–Cohn,
:func:`roots_within`), is discarded and the previous model kept (``event`` says which). The
prediction is ``x`` itself before the first model and when the forecast is not finite or more
than 10 m away (an unstable refit must not send the robot away).

After the model's step the cv fallback (``guard``, ``gring``;
:func:`~cocarry.core.pred_common.guard_apply`) may replace its prediction by cv's.
"""

from __future__ import annotations

import ctypes

import llvmlite.binding
import numba
import numpy as np
import scipy
from numba import types as nbtypes
from numba.extending import get_cython_function_address

from .entry import PRED_RESET, PRED_STEP, centry, vec
from .jit import jit
from .layout import Layout, dyn1, dyn2, dynamic
from .pred_common import GUARD_FIELDS, HEADER, OUT, guard_apply, guard_reset
from .small import put

__all__ = ["ARX_PARAMS", "ARX_STATE", "EVENT", "FIT", "SOLVER", "arx_fit", "arx_gain_row",
           "arx_regressors", "arx_reset", "arx_simulate", "arx_step", "roots_within"]
_OUT_N = OUT.size



def _bind_lapack(name: str, n_args: int):
    """scipy's LAPACK routine ``name``, callable from compiled code. Compiled code calls the
    symbol by name (an address changes per process and could not be cached: it is no module
    global either, which the cache stamp would take for a constant); registered at every
    import, before any cached function is loaded. Plain Python (``NUMBA_DISABLE_JIT=1``): the
    same routine through ctypes."""
    address = get_cython_function_address("scipy.linalg.cython_lapack", name)
    symbol = f"cocarry_scipy_{name}"
    llvmlite.binding.add_symbol(symbol, address)
    if numba.config.DISABLE_JIT:
        return ctypes.CFUNCTYPE(None, *([ctypes.c_void_p] * n_args))(address)
    return nbtypes.ExternalFunction(symbol, nbtypes.void(*([nbtypes.voidptr] * n_args)))


_DGELSY = _bind_lapack("dgelsy", 13)
_DGELSD = _bind_lapack("dgelsd", 14)

JIT_CACHE_KEY = f"scipy {scipy.__version__}: dgelsy, dgelsd of scipy.linalg.cython_lapack"
"""Part of the disk-cache stamp (:mod:`.jit`): another scipy is another LAPACK."""

SOLVER = {"qr": 0, "svd": 1}
FIT = {"ok": 0, "too-few-rows": 1, "lapack": 2}
"""Return codes of :func:`arx_fit`."""
EVENT = {"none": 0, "accepted": 1, "failed": 2, "unstable": 3}
"""``state.event`` after a step: refit this sample, and what became of it."""

_EPS = float(np.finfo(np.float64).eps)
_QR = SOLVER["qr"]
_OK, _FEW, _LAPACK = FIT["ok"], FIT["too-few-rows"], FIT["lapack"]
_EV_NONE, _EV_OK, _EV_FAILED, _EV_UNSTABLE = (EVENT[k] for k in ("none", "accepted", "failed",
                                                                  "unstable"))

ARX_PARAMS = Layout("arx.params", base=HEADER, **GUARD_FIELDS, window=1, refit=1, na=1, nb=1, nk=1,
                    integrators=1, solver=1, rcond=1, stable_only=1, radius=1, stagger=1,
                    p=1, q=1, thresh=1)
"""``p = max(na + integrators, 1)`` y slots and ``q = max(nk + nb − 1, 1)`` u slots of the
forecast map; ``thresh`` samples before the first fit; ``radius`` the stability guard's root
modulus (``2^(1/H)``: a mode may at most double over the horizon)."""

ARX_STATE = Layout("arx.state", gring=dynamic(1), newest=1, n=1, have=1, event=1, ybuf=dynamic(2),
                   ubuf=dynamic(2), a=dynamic(2), b=dynamic(2), gain=dynamic(2),
                   new_a=dynamic(2), new_b=dynamic(2))
"""``ybuf``/``ubuf`` ``(2 window, 3)`` the rings (``newest`` the row of the last sample, ``n``
samples seen); ``a`` ``(3, na + integrators)`` the full ``A(q)`` and ``b`` ``(3, nb)`` per axis,
``have`` = 1 once fitted; ``gain`` ``(3, p + q + 1)`` each axis' first row of ``T^H``;
``new_a``/``new_b`` a refit's candidate."""

_P = ARX_PARAMS.ix
_S = ARX_STATE.ix
_O = OUT.ix


# ------------------------------------------------------------------------------ the fit
@jit
def arx_regressors(w, u, na, nb, nk):
    """The ARX regression of output ``w`` (n,) on input ``u`` (n,): ``XT`` ``(na + nb, rows)``
    (row ``j`` is regressor column ``j``: ``−w(t−1) … −w(t−na), u(t−nk) … u(t−nk−nb+1)``, for
    ``t = start … n−1``, ``start = max(na, nk + nb − 1)``) and the targets ``w(t)``. ``rows``
    may be 0 (too few samples)."""
    n = w.shape[0]
    start = max(na, nk + nb - 1)
    rows = max(n - start, 0)
    XT = np.empty((na + nb, rows))
    for j in range(1, na + 1):
        for r in range(rows):
            XT[j - 1, r] = -w[start - j + r]
    for j in range(nb):
        for r in range(rows):
            XT[na + j, r] = u[start - nk - j + r]
    t = np.empty(rows)
    for r in range(rows):
        t[r] = w[start + r]
    return XT, t


@jit
def _gelsy(XT, t, rcond, theta):
    """``dgelsy`` on the Fortran ``(rows, n_par)`` matrix stored as C ``XT`` ``(n_par, rows)``
    (overwritten, as ``t``); the solution into ``theta``. Returns LAPACK's ``info``."""
    n_par, rows = XT.shape
    iv = np.empty(7, np.int32)          # m, n, nrhs, lda, ldb, lwork, rank
    iv[0], iv[1], iv[2], iv[3], iv[4], iv[5], iv[6] = rows, n_par, 1, rows, rows, -1, 0
    info = np.zeros(1, np.int32)
    jpvt = np.zeros(n_par, np.int32)
    rc = np.array([rcond])
    query = np.zeros(1)
    # workspace query (lwork = -1), then the solve with the optimal work size
    _DGELSY(iv[0:].ctypes, iv[1:].ctypes, iv[2:].ctypes, XT.ctypes, iv[3:].ctypes, t.ctypes,
            iv[4:].ctypes, jpvt.ctypes, rc.ctypes, iv[6:].ctypes, query.ctypes, iv[5:].ctypes,
            info.ctypes)
    if info[0] != 0:
        return info[0]
    lwork = max(int(query[0]), 1)
    iv[5] = lwork
    work = np.empty(lwork)
    _DGELSY(iv[0:].ctypes, iv[1:].ctypes, iv[2:].ctypes, XT.ctypes, iv[3:].ctypes, t.ctypes,
            iv[4:].ctypes, jpvt.ctypes, rc.ctypes, iv[6:].ctypes, work.ctypes, iv[5:].ctypes,
            info.ctypes)
    for j in range(n_par):
        theta[j] = t[j]
    return info[0]


@jit
def _gelsd(A, t, rcond, x):
    """``dgelsd`` (SVD least squares, singular values below ``rcond`` times the largest
    dropped, minimum norm; what ``np.linalg.lstsq`` calls) on the Fortran ``(rows, k)`` matrix
    stored as C ``A`` ``(k, rows)`` (overwritten, as ``t``); the solution into ``x`` (k,).
    Returns LAPACK's ``info`` (> 0: no convergence)."""
    k, rows = A.shape
    iv = np.empty(7, np.int32)          # m, n, nrhs, lda, ldb, lwork, rank
    iv[0], iv[1], iv[2], iv[3], iv[4], iv[5], iv[6] = rows, k, 1, rows, max(rows, k), -1, 0
    info = np.zeros(1, np.int32)
    sv = np.empty(min(rows, k))
    rc = np.array([rcond])
    query = np.zeros(1)
    iquery = np.zeros(1, np.int32)
    b = np.zeros(max(rows, k))
    put(b, t)
    _DGELSD(iv[0:].ctypes, iv[1:].ctypes, iv[2:].ctypes, A.ctypes, iv[3:].ctypes, b.ctypes,
            iv[4:].ctypes, sv.ctypes, rc.ctypes, iv[6:].ctypes, query.ctypes, iv[5:].ctypes,
            iquery.ctypes, info.ctypes)
    if info[0] != 0:
        return info[0]
    iv[5] = max(int(query[0]), 1)
    work = np.empty(iv[5])
    iwork = np.empty(max(int(iquery[0]), 1), np.int32)
    _DGELSD(iv[0:].ctypes, iv[1:].ctypes, iv[2:].ctypes, A.ctypes, iv[3:].ctypes, b.ctypes,
            iv[4:].ctypes, sv.ctypes, rc.ctypes, iv[6:].ctypes, work.ctypes, iv[5:].ctypes,
            iwork.ctypes, info.ctypes)
    for j in range(k):
        x[j] = b[j]
    return info[0]


@jit
def _scaled_svd(XT, t, rcond, theta):
    """Unit-RMS column scaling and :func:`_gelsd`; all-zero columns get 0. Returns LAPACK's
    ``info``."""
    n_par, rows = XT.shape
    scale = np.zeros(n_par)
    k = 0
    for j in range(n_par):
        acc = 0.0
        for r in range(rows):
            acc += XT[j, r] * XT[j, r]
        scale[j] = np.sqrt(acc / rows)
        theta[j] = 0.0
        if scale[j] > 0.0:
            k += 1
    if k == 0:
        return 0
    A = np.empty((k, rows))
    c = 0
    for j in range(n_par):
        if scale[j] > 0.0:
            for r in range(rows):
                A[c, r] = XT[j, r] / scale[j]
            c += 1
    sol = np.empty(k)
    info = _gelsd(A, t, rcond, sol)
    if info != 0:
        return info
    c = 0
    for j in range(n_par):
        if scale[j] > 0.0:
            theta[j] = sol[c] / scale[j]
            c += 1
    return 0


@jit
def arx_fit(Y, U, col, na, nb, nk, integrators, solver, rcond, a_out, b_out):
    """Least-squares ARX fit of output ``Y[:, col]`` on input ``U[:, col]`` (``(n, k)``
    arrays, oldest first; module docstring). Writes the full ``A(q)`` (``na + integrators``
    coefficients, integrators multiplied in) to ``a_out`` and ``B(q)`` to ``b_out``; ``rcond``
    is the ``svd`` solver's (``qr`` always uses machine epsilon). Returns a :data:`FIT` code
    (``too-few-rows``: fewer regression rows than coefficients)."""
    n = Y.shape[0]
    m = n - integrators
    if m < 1:
        return _FEW
    w = np.empty(n)
    for r in range(n):
        w[r] = Y[r, col]
    for k in range(integrators):        # difference in place: w[0 .. n - 2 - k]
        for r in range(n - 1 - k):
            w[r] = w[r + 1] - w[r]
    w = w[:m].copy()
    uw = np.empty(m)
    for r in range(m):
        uw[r] = U[integrators + r, col]
    XT, t = arx_regressors(w, uw, na, nb, nk)
    n_par = na + nb
    if XT.shape[1] < n_par:
        return _FEW
    for r in range(t.shape[0]):     # overflowed data: LAPACK must not see inf or NaN
        if not np.isfinite(t[r]):
            return _LAPACK
        for j in range(n_par):
            if not np.isfinite(XT[j, r]):
                return _LAPACK
    theta = np.empty(n_par)
    if solver == _QR:
        info = _gelsy(XT, t, _EPS, theta)
    else:
        info = _scaled_svd(XT, t, rcond, theta)
    if info != 0:
        return _LAPACK
    # A(q) = (1 + a1 q⁻¹ + …) (1 − q⁻¹)^integrators
    poly = np.zeros(na + integrators + 1)
    poly[0] = 1.0
    for j in range(na):
        poly[j + 1] = theta[j]
    for r in range(integrators):
        top = na + r + 1
        for j in range(top, 0, -1):
            poly[j] = poly[j] - poly[j - 1]
    for j in range(na + integrators):
        a_out[j] = poly[j + 1]
    for j in range(nb):
        b_out[j] = theta[na + j]
    return _OK


@jit
def roots_within(a, radius):
    """True iff every root of ``z^n + a_1 z^(n−1) + … + a_n`` has ``|z| < radius``: the
    Schur–Cohn step-down test on ``A(radius w)`` (``n`` divisions instead of the eigenvalues of
    the companion matrix). False for non-finite coefficients."""
    n = a.shape[0]
    c = np.empty(n + 1)
    d = np.empty(n + 1)
    c[0] = 1.0
    s = 1.0
    for j in range(n):
        c[j + 1] = a[j] / radius ** (j + 1)
        s += c[j + 1]
    if not np.isfinite(s):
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


# ------------------------------------------------------------------------------ forecasts
@jit
def arx_simulate(a, b, nk, y_past, u, out):
    """MATLAB ``forecast``: ``out`` (K,) the noise-free recursion ``y(t) = −Σ a_i y(t−i) +
    Σ b_j u(t−nk−j+1)`` for the ``K`` samples after ``y_past`` (n,); ``u`` (n + K,) the inputs
    of the past and the forecast samples. Needs ``n >= len(a)``."""
    na, nb = a.shape[0], b.shape[0]
    n_past, n_fut = y_past.shape[0], out.shape[0]
    y = np.zeros(n_past + n_fut)
    put(y, y_past)
    for t in range(n_past, n_past + n_fut):
        acc = 0.0
        for i in range(na):
            acc -= a[i] * y[t - 1 - i]
        for j in range(nb):
            k = t - nk - j
            if k >= 0:
                acc += b[j] * u[k]
        y[t] = acc
        out[t - n_past] = acc


@jit
def arx_gain_row(a, b, nk, p, q, horizon, out):
    """First row of ``T^horizon`` (module docstring) for one axis with ``A(q)`` coefficients
    ``a`` (``len(a) <= p``, the missing y slots zero) and ``B(q)`` coefficients ``b``, into
    ``out`` (``p + q + 1``,): ``horizon`` row-vector products ``g ← g T`` (``T`` is a
    companion/shift matrix: cheaper than a matrix power)."""
    na = a.shape[0]
    nb = b.shape[0]
    n = p + q + 1
    T = np.zeros((n, n))
    g = np.zeros(n)
    h = np.empty(n)
    for j in range(na):
        T[0, j] = -a[j]
    for j in range(nb):
        d = nk + j - 1          # u(t + 1 − nk − j) is u slot d (d < 0: the held force)
        T[0, p + d if d >= 0 else n - 1] += b[j]
    for r in range(1, p):
        T[r, r - 1] = 1.0
    T[p, n - 1] = 1.0           # the next u is the held force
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
        put(g, h)
    put(out, g)


# ------------------------------------------------------------------------------ the predictor
@jit
def _arx_model_reset(p, s, x0):
    yb = dyn2(s, _S.ybuf)
    ub = dyn2(s, _S.ubuf)
    for r in range(yb.shape[0]):
        put(yb[r], x0)
        ub[r] = 0.0
    dyn2(s, _S.a)[:] = 0.0
    dyn2(s, _S.b)[:] = 0.0
    dyn2(s, _S.gain)[:] = 0.0
    s[_S.newest] = p[_P.window] - 1
    s[_S.n] = 0.0
    s[_S.have] = 0.0
    s[_S.event] = _EV_NONE


@jit
def _refit(p, s, a0, a1):
    """Refit axes ``a0 … a1 − 1`` on the current window; keep the previous model on a failed
    or (``stable_only``) unstable fit. Returns the :data:`EVENT` code."""
    w = int(p[_P.window])
    m = min(int(s[_S.n]), w)
    i = int(s[_S.newest])
    Y = dyn2(s, _S.ybuf)[i + 1 + w - m:i + 1 + w]
    U = dyn2(s, _S.ubuf)[i + 1 + w - m:i + 1 + w]
    na, nb, nk = int(p[_P.na]), int(p[_P.nb]), int(p[_P.nk])
    integ, solver, rcond = int(p[_P.integrators]), int(p[_P.solver]), p[_P.rcond]
    new_a = dyn2(s, _S.new_a)
    new_b = dyn2(s, _S.new_b)
    for ax in range(a0, a1):
        if arx_fit(Y, U, ax, na, nb, nk, integ, solver, rcond, new_a[ax], new_b[ax]) != _OK:
            return _EV_FAILED
    if p[_P.stable_only] != 0.0:
        for ax in range(a0, a1):
            if not roots_within(new_a[ax], p[_P.radius]):
                return _EV_UNSTABLE
    A = dyn2(s, _S.a)
    B = dyn2(s, _S.b)
    G = dyn2(s, _S.gain)
    pp, qq, H = int(p[_P.p]), int(p[_P.q]), int(p[_P.horizon])
    for ax in range(a0, a1):
        put(A[ax], new_a[ax])
        put(B[ax], new_b[ax])
        arx_gain_row(A[ax], B[ax], nk, pp, qq, H, G[ax])
    s[_S.have] = 1.0
    return _EV_OK


@jit
def _arx_model_step(p, s, x, f, out):
    w = int(p[_P.window])
    i = (int(s[_S.newest]) + 1) % w
    s[_S.newest] = i
    yb = dyn2(s, _S.ybuf)
    ub = dyn2(s, _S.ubuf)
    put(yb[i], x)
    put(yb[i + w], x)
    put(ub[i], f)
    put(ub[i + w], f)
    n = int(s[_S.n]) + 1
    s[_S.n] = n
    a0 = a1 = 0                 # the axes a0 … a1 − 1 to refit this sample
    if n >= p[_P.thresh]:
        refit = int(p[_P.refit])
        if s[_S.have] == 0.0:
            a1 = 3
        elif p[_P.stagger] != 0.0:
            phase = n % refit
            if phase < 3:
                a0, a1 = phase, phase + 1
        elif n % refit == 0:
            a1 = 3
    s[_S.event] = _refit(p, s, a0, a1) if a1 > a0 else _EV_NONE
    xh = out[_O.x_hat]
    if s[_S.have] == 0.0:
        put(xh, x)
        return
    G = dyn2(s, _S.gain)
    pp, qq = int(p[_P.p]), int(p[_P.q])
    new = i + w                 # the newest sample's row
    ok = True
    for c in range(3):
        g = G[c]
        a = g[0] * yb[new, c]
        for k in range(1, pp):
            a += g[k] * yb[new - k, c]
        b = g[pp] * ub[new, c]
        for k in range(1, qq):
            b += g[pp + k] * ub[new - k, c]
        v = a + b + g[pp + qq] * f[c]
        xh[c] = v
        if not abs(v - x[c]) <= 10.0:
            ok = False
    if not ok:
        put(xh, x)


@jit
def arx_reset(p, s, x0):
    _arx_model_reset(p, s, x0)
    guard_reset(dyn1(s, _S.gring), x0)


@jit
def arx_step(p, s, x, f, out):
    """One sample: the model's prediction, then the cv fallback
    (:func:`~cocarry.core.pred_common.guard_apply`, when ``guard`` is on)."""
    _arx_model_step(p, s, x, f, out)
    guard_apply(p[_P.guard], p[_P.guard_lam], dyn1(s, _S.gring), x, out[_O.x_hat])


_ENTRIES = []


def entries():
    """``(step, reset)``: the C entry points of the windowed ARX (arx-thesis, arx)
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            arx_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            arx_reset(vec(p, n_p), vec(s, n_s), vec(x0, 3))
        _ENTRIES.extend((c_step, c_reset))
    return _ENTRIES[0], _ENTRIES[1]
