"""Compiled step of the minimum-jerk intention predictors (``minjerk``, ``minjerk-rates``).

Mirrors, and must stay equal to, the Python references
:class:`cocarry.intention.minjerk.MinJerkPredictor` (``src/cocarry/intention/minjerk.py``:
``_reset``, ``_step``, ``_refit``, ``minjerk_profile``) and ``MinJerkRates``
(``src/cocarry/system/components.py::_minjerk_rates_class``: ``_reset``, ``_step`` with the
fitted movement's velocity and acceleration), together with the input check of
:meth:`cocarry.intention._base.OnlinePredictor.step` and the :class:`~cocarry.intention._base.Ring`
history. The Python classes are the reference; the replay test
``tests/intention/test_minjerk_kernel.py`` drives both with the same inputs (a recorded closed-loop
run and synthetic sequences: at rest, point-to-point movements, the ``min_motion`` and ``tau >= 1``
edges, other window / points / refit settings) and asserts bit-identical predictions, rates, fits
and histories at every step.

Same arithmetic, not re-derived:

* the grid fit is the same compiled :func:`cocarry.intention.minjerk._refit_grid` the Python
  class calls, on the same subsampled window (a copy of the history rows, oldest first);
* ``np.linalg.norm(delta)`` is ``sqrt(delta.dot(delta))`` in numpy, and ``dot`` of two
  contiguous float64 vectors is its BLAS's ``ddot``: the kernel calls that same function
  (:data:`cocarry._mujoco_c.ddot`) and the correctly rounded ``sqrt``;
* numpy's float64-scalar ``t ** 3`` (``minjerk_profile``) and Python's float ``(1 - tau) ** 2``
  (the rates) are both C ``pow`` (libm); the kernel calls ``math.pow`` with the exponents taken
  from ``fpar`` at run time, so LLVM cannot rewrite them as multiplications (``t * t * t`` and
  ``u * u`` differ from ``pow`` in the last bit on some inputs);
* every other operation is the Python expression's, in its order.

Layout (all arrays C-contiguous; built by :func:`pack_minjerk`)::

    ipar   int64 (6,)    [n_win, points, refit, horizon, rates (0/1: minjerk-rates), p]
    fpar   float64 (4,)  [dt, min_motion, 3.0, 2.0]  (the last two: pow exponents)
    idx    int64 (p,)    the subsampled history rows (0 = oldest), ``predictor._idx``
    lag    float64 (p,)  their ages [s], ``predictor._lag``
    durations float64 (n_durations,), phases float64 (n_phases,): the coarse fit grid
    istate int64 (4,)    [ring index of the newest sample, samples seen k, have a fit (0/1),
                          refit this step (0/1)]
    hist   float64 (n_win, 3)   the Ring's buffer (``Ring.buf``)
    fit    float64 (5,)  [delta (3), T, tau_now] of the last fit (``predictor._fit``)
    rates  float64 (6,)  [velocity (3), acceleration (3)] (minjerk-rates; zeros for minjerk)

:func:`mj_reset` is ``predictor.reset(x0)`` on the packed arrays. Status codes of
:func:`mj_step` / :func:`mj_reset`: 0 ok; 1 ``x`` (or ``f``, ``x0``) not finite (the Python
``step`` / ``reset`` raises :class:`~cocarry.errors.CocarryError`); the state is then
unchanged and ``x_hat`` not written.
"""

from __future__ import annotations

import math

import numpy as np

from .._mujoco_c import ddot as _ddot
from ..core.jit import jit
from ..errors import CocarryError
from .minjerk import MinJerkPredictor, _refit_grid

__all__ = ["mj_reset", "mj_step", "pack_minjerk", "warm_up"]

# ipar indices
I_NWIN, I_POINTS, I_REFIT, I_HORIZON, I_RATES, I_P = 0, 1, 2, 3, 4, 5
# fpar indices
F_DT, F_MIN_MOTION, F_THREE, F_TWO = 0, 1, 2, 3
# istate indices
S_I, S_K, S_HAVE, S_REFIT = 0, 1, 2, 3


def _is_rates_class(cls) -> bool:
    """``cls`` is a ``MinJerkRates`` of :func:`cocarry.system.components._minjerk_rates_class`
    (a fresh class object per call, so recognised by its origin, not its identity)."""
    return (cls.__bases__ == (MinJerkPredictor,)
            and cls.__module__ == "cocarry.system.components"
            and cls.__qualname__ == "_minjerk_rates_class.<locals>.MinJerkRates")


def pack_minjerk(predictor):
    """Arrays ``(ipar, fpar, idx, lag, durations, phases, istate, hist, fit, rates)`` (layout in
    the module docstring) holding ``predictor``'s configuration and current state; normally
    called right after ``predictor.reset(x0)``, but any state of a started predictor is packed
    exactly.

    Raises :class:`CocarryError` for anything but a :class:`MinJerkPredictor` or the
    pipeline's ``MinJerkRates`` (no other subclass), or one not yet reset.
    """
    cls = type(predictor)
    rates = _is_rates_class(cls)
    if cls is not MinJerkPredictor and not rates:
        raise CocarryError(f"pack_minjerk: the compiled minimum-jerk step supports "
                           f"MinJerkPredictor (minjerk) and MinJerkRates (minjerk-rates) only, "
                           f"got {cls.__name__}")
    if not predictor._started:
        raise CocarryError("pack_minjerk: call predictor.reset(x0) before packing it")
    p = predictor
    idx = np.ascontiguousarray(p._idx, dtype=np.int64).copy()
    ipar = np.array([p.n_win, p.points, p.refit, p.horizon, int(rates), idx.shape[0]],
                    np.int64)
    fpar = np.array([p.dt, p.min_motion, 3.0, 2.0])
    lag = np.ascontiguousarray(p._lag, dtype=np.float64).copy()
    durations = np.ascontiguousarray(p.durations, dtype=np.float64).copy()
    phases = np.ascontiguousarray(p.phases, dtype=np.float64).copy()
    hist = np.ascontiguousarray(p._hist.buf, dtype=np.float64).copy()
    have = p._fit is not None
    istate = np.array([p._hist.i, p._k, int(have), 0], np.int64)
    fit = np.zeros(5)
    if have:
        delta, T, tau = p._fit
        fit[:3] = delta
        fit[3], fit[4] = T, tau
    r = np.zeros(6)
    if rates:
        r[:3] = p.velocity
        r[3:] = p.acceleration
    return ipar, fpar, idx, lag, durations, phases, istate, hist, fit, r


@jit
def _profile_pow(t, three):
    """``minjerk_profile`` of a scalar: ``np.clip`` then ``t**3 * (10 + t (-15 + 6 t))`` with
    numpy's scalar ``**`` (libm ``pow``)."""
    t = min(max(t, 0.0), 1.0)
    return math.pow(t, three) * (10.0 + t * (-15.0 + 6.0 * t))


@jit
def mj_step(ipar, fpar, idx, lag, durations, phases, istate, hist, fit, rates, x, f, x_hat):
    """One sample of ``MinJerkPredictor.step(x, f)`` (``MinJerkRates.step`` when
    ``ipar[I_RATES]``): measured position ``x`` (3,) [m] and force ``f`` (3,) [N] -> the
    predicted position ``horizon`` samples ahead written into ``x_hat`` (3,); for
    minjerk-rates also the velocity / acceleration into ``rates``. Mutates ``istate``,
    ``hist``, ``fit``, ``rates``. Returns the status code (0 ok, 1 non-finite input: nothing
    changed)."""
    # OnlinePredictor.step / _vec3: one float sum per vector is finite iff every element is
    if not math.isfinite(x[0] + x[1] + x[2]):
        return 1
    if not math.isfinite(f[0] + f[1] + f[2]):
        return 1
    nw = ipar[I_NWIN]
    # Ring.push
    i = (istate[S_I] + 1) % nw
    istate[S_I] = i
    for c in range(3):
        hist[i, c] = x[c]
    k = istate[S_K] + 1
    istate[S_K] = k
    refit = ipar[I_REFIT]
    istate[S_REFIT] = 0
    if k >= ipar[I_POINTS] and k % refit == 0:
        # _refit: Ring.ordered()[idx] (oldest first), the compiled grid fit
        p = ipar[I_P]
        X = np.empty((p, 3))
        for j in range(p):
            r = (i + 1 + idx[j]) % nw
            for c in range(3):
                X[j, c] = hist[r, c]
        delta = np.empty(3)
        T, tau = _refit_grid(X, lag, durations, phases, delta)
        for c in range(3):
            fit[c] = delta[c]
        fit[3] = T
        fit[4] = tau
        istate[S_HAVE] = 1
        istate[S_REFIT] = 1
    rated = ipar[I_RATES] != 0
    if rated:
        for c in range(6):
            rates[c] = 0.0
    if istate[S_HAVE] == 0:
        for c in range(3):
            x_hat[c] = x[c]
        return 0
    dt = fpar[F_DT]
    T = fit[3]
    tau = fit[4] + ((k % refit) * dt) / T
    # np.linalg.norm(delta) = sqrt(delta.dot(delta)), dot = BLAS ddot
    nrm = math.sqrt(_ddot(3, fit.ctypes, 1, fit.ctypes, 1))
    min_motion = fpar[F_MIN_MOTION]
    if nrm < min_motion or tau >= 1.0:
        for c in range(3):
            x_hat[c] = x[c]
    else:
        three = fpar[F_THREE]
        ds = (_profile_pow(tau + (ipar[I_HORIZON] * dt) / T, three)
              - _profile_pow(tau, three))
        for c in range(3):
            x_hat[c] = x[c] + fit[c] * ds
    if rated and nrm >= min_motion and 0.0 <= tau < 1.0:
        # MinJerkRates: s'(tau) / T and s''(tau) / T^2 (Python floats; ** 2 is libm pow)
        u = 1.0 - tau
        s1 = 30.0 * tau * tau * math.pow(u, fpar[F_TWO])
        s2 = 60.0 * tau * u * (1.0 - 2.0 * tau)
        a1 = s1 / T
        a2 = s2 / (T * T)
        for c in range(3):
            rates[c] = fit[c] * a1
            rates[3 + c] = fit[c] * a2
    return 0


@jit
def mj_reset(ipar, istate, hist, fit, rates, x0):
    """``predictor.reset(x0)`` on packed arrays: the history filled with ``x0`` (3,), no fit,
    zero rates. Returns 0, or 1 (nothing changed) when ``x0`` is not finite (the Python
    ``reset`` raises)."""
    if not math.isfinite(x0[0] + x0[1] + x0[2]):
        return 1
    nw = ipar[I_NWIN]
    for r in range(nw):
        for c in range(3):
            hist[r, c] = x0[c]
    istate[S_I] = nw - 1
    istate[S_K] = 0
    istate[S_HAVE] = 0
    istate[S_REFIT] = 0
    fit[:] = 0.0
    rates[:] = 0.0
    return 0


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`mj_step` and :func:`mj_reset` for
    C-contiguous float64 / int64 arrays, outside a timed loop."""
    p = MinJerkPredictor(5, window=0.02, points=4, refit=2)
    x = np.zeros(3)
    p.reset(x)
    st = pack_minjerk(p)
    xh = np.empty(3)
    for k in range(12):
        mj_step(*st, x + 1e-3 * k, x, xh)
    mj_reset(st[0], st[6], st[7], st[8], st[9], x)
