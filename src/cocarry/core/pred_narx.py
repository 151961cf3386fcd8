"""``narx``: the forward pass of the per-axis NARX network and its closed-loop rollouts.

The network (one per axis, shared by x, y, z; trained offline, ``cocarry.intention.narx``)::

    z = [u(t−1), u(t−2), d(t−1), d(t−2)]          (scaled force, scaled increments)
    Δd̂ = W2 · (tanh(W1 z + b1) − tanh(b1))       (:func:`narx_out`: 10 tanh units, linear out)
    d̂(t) = d(t−1) + (a_scale / d_scale) Δd̂,   ŷ(t) = y(t−1) + d_scale d̂(t)

:func:`narx_out` is the one forward pass: the online predictor's rollout, the closed-loop
simulation :func:`narx_simulate` (``NarxNet.simulate``, the thesis protocol's forecast) and the
open-loop evaluation :func:`narx_forward_rows` (training) all call it. ``h0 = tanh(b1)`` is
computed once (:func:`narx_h0`).

Online (``narx`` kind): the newest increment and force enter the two delay lines; the rollout
runs ``H`` steps with the force held at ``f(t)`` (the first step sees ``u(t), u(t−1)``, the
later ones the held force twice) and the prediction is ``x + d_scale Σ d̂``.
"""

from __future__ import annotations

import math

from .entry import PRED_RESET, PRED_STEP, centry, vec
from .jit import jit
from .layout import Layout, dyn1, dyn2, dynamic
from .pred_common import HEADER, OUT
from .small import put

__all__ = ["NARX_PARAMS", "NARX_STATE", "narx_forward_rows", "narx_h0", "narx_out",
           "narx_reset", "narx_simulate", "narx_step"]
_OUT_N = OUT.size

NARX_PARAMS = Layout("narx.params", base=HEADER, u_scale=1, d_scale=1, a_scale=1,
                     force_gain=1, W1=dynamic(2), b1=dynamic(1), W2=dynamic(1), h0=dynamic(1))
"""Weights ``W1`` ``(hidden, 4)``, ``b1``, ``W2`` ``(hidden,)`` and ``h0 = tanh(b1)``; scales
``u_scale`` [N], ``d_scale`` [m/sample], ``a_scale`` [m/sample²]; the measured force is
multiplied by ``force_gain`` before it enters the network."""

NARX_STATE = Layout("narx.state", x_prev=3, d1=3, d2=3, u1=3)
"""The last position, the scaled increments ``d(t)``, ``d(t−1)`` and the scaled force
``u(t)``."""

_P = NARX_PARAMS.ix
_S = NARX_STATE.ix
_O = OUT.ix


@jit
def narx_h0(b1, h0):
    """``h0 = tanh(b1)``: the hidden layer at rest (the output is zero there)."""
    for j in range(b1.shape[0]):
        h0[j] = math.tanh(b1[j])


@jit
def narx_out(W1, b1, h0, W2, z0, z1, z2, z3):
    """The network's (scaled) output ``W2 · (tanh(W1 z + b1) − h0)`` for one regressor."""
    acc = 0.0
    for j in range(W2.shape[0]):
        pre = W1[j, 0] * z0 + W1[j, 1] * z1 + W1[j, 2] * z2 + W1[j, 3] * z3 + b1[j]
        acc += W2[j] * (math.tanh(pre) - h0[j])
    return acc


@jit
def narx_forward_rows(W1, b1, h0, W2, Z, out):
    """Open loop: ``out[k]`` the network output of the scaled regressor row ``Z[k]`` (4,)."""
    for k in range(Z.shape[0]):
        out[k] = narx_out(W1, b1, h0, W2, Z[k, 0], Z[k, 1], Z[k, 2], Z[k, 3])


@jit
def narx_simulate(W1, b1, h0, W2, r, d_scale, us, u_before, d1, d2, y0, out):
    """Closed loop (parallel) over ``(n, k)`` scaled forces ``us`` (``us[t]`` the force of
    sample t; ``u_before`` (k,) the one before sample 0), from position ``y0`` (k,) [m] and the
    scaled increments ``d1 = d(0)``, ``d2 = d(−1)`` (k,): ``out[t]`` the position of sample t
    (``out[0] = y0``; row t uses forces up to t − 1). ``r = a_scale / d_scale``. ``d1``, ``d2``
    are overwritten."""
    n, k = us.shape
    if n == 0:
        return
    put(out[0], y0)
    for t in range(1, n):
        for c in range(k):
            u2 = us[t - 2, c] if t >= 2 else u_before[c]
            d = d1[c] + r * narx_out(W1, b1, h0, W2, us[t - 1, c], u2, d1[c], d2[c])
            out[t, c] = out[t - 1, c] + d * d_scale
            d2[c] = d1[c]
            d1[c] = d


@jit
def narx_reset(p, s, x0):
    put(s[_S.x_prev], x0)
    s[_S.d1] = 0.0
    s[_S.d2] = 0.0
    s[_S.u1] = 0.0


@jit
def narx_step(p, s, x, f, out):
    ds = p[_P.d_scale]
    W1, b1 = dyn2(p, _P.W1), dyn1(p, _P.b1)
    W2, h0 = dyn1(p, _P.W2), dyn1(p, _P.h0)
    r = p[_P.a_scale] / ds
    gain, us = p[_P.force_gain], p[_P.u_scale]
    xp, d1s, d2s, u1s = s[_S.x_prev], s[_S.d1], s[_S.d2], s[_S.u1]
    H = int(p[_P.horizon])
    xh = out[_O.x_hat]
    for c in range(3):
        d_new = (x[c] - xp[c]) / ds
        xp[c] = x[c]
        d2s[c] = d1s[c]
        d1s[c] = d_new
        u_now = f[c] * gain / us
        u_prev = u1s[c]
        u1s[c] = u_now
        d1, d2 = d1s[c], d2s[c]
        total = 0.0
        for k in range(H):      # first step: u(t), u(t − 1); then the held force twice
            d = d1 + r * narx_out(W1, b1, h0, W2, u_now, u_prev if k == 0 else u_now, d1, d2)
            total += d
            d2, d1 = d1, d
        xh[c] = x[c] + total * ds


_ENTRIES = []


def entries():
    """``(step, reset)``: the C entry points of narx
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            narx_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            narx_reset(vec(p, n_p), vec(s, n_s), vec(x0, 3))
        _ENTRIES.extend((c_step, c_reset))
    return _ENTRIES[0], _ENTRIES[1]
