"""``arx-online``: recursive least squares with forgetting on the velocity increment.

Model per axis, on the scaled increment ``d(t) = (x(t) − x(t−1)) / d_scale`` and the scaled
force ``u = f / f_scale``::

    d(t) = a1 d(t−1) + … + a_na d(t−na) + b1 u(t−nk) + … + b_nb u(t−nk−nb+1) [+ c]

(``coupled``: every force tap is a row of three coefficients, one per force component). One
sample: build the regressor ``φ`` from the rings of past increments and forces, update ``θ``
and ``P`` by exponentially-weighted RLS (forgetting ``lam``; ``P`` symmetrised and its trace
capped at ``p_max · n_par``), skipped on an axis whose regressor and target are all within
``dead_zone`` (no information: forgetting would wind ``P`` up). The prediction iterates the
model ``H`` samples with the force held at ``f(t)`` — the recursion ``d(k) = Σ a_i d(k−i) +
g(k)`` started from the newest measured increments, ``g(k)`` the bias and the force taps (past
forces while the tap still reaches back before ``t``) — and sums the increments, clipped to
``max_speed · H · dt``; an axis that did not update (at rest, no force) predicts no motion.

After the model's step the cv fallback (``guard``, ``gring``;
:func:`~cocarry.core.pred_common.guard_apply`) may replace its prediction by cv's.
"""

from __future__ import annotations

import numpy as np

from .entry import PRED_RESET, PRED_STEP, centry, vec
from .jit import jit
from .layout import Layout, dyn1, dyn2, dyn3, dynamic
from .pred_common import GUARD_FIELDS, HEADER, OUT, guard_apply, guard_reset
from .small import put

__all__ = ["RLS_PARAMS", "RLS_STATE", "rls_reset", "rls_step"]
_OUT_N = OUT.size

RLS_PARAMS = Layout("arx-online.params", base=HEADER, **GUARD_FIELDS, na=1, nb=1, nk=1, bias=1,
                    coupled=1,
                    n_par=1, lam=1, p0=1, p_max=1, d_scale=1, f_scale=1, dead_zone=1,
                    max_speed=1)

RLS_STATE = Layout("arx-online.state", gring=dynamic(1), x_prev=3, d_newest=1, f_newest=1, active=3,
                   theta=dynamic(2), P=dynamic(3), d_ring=dynamic(2), f_ring=dynamic(2),
                   phi=dynamic(2), Pphi=dynamic(1), hist=dynamic(1))
"""``theta`` ``(3, n_par)``, ``P`` ``(3, n_par, n_par)``; ``d_ring`` ``(max(na, 1) + 1, 3)``
scaled increments and ``f_ring`` ``(nk + nb + 1, 3)`` scaled forces (``*_newest`` the row of
the newest); ``active`` per axis whether the last sample updated it; ``phi``, ``Pphi``,
``hist`` scratch."""

_P = RLS_PARAMS.ix
_S = RLS_STATE.ix
_O = OUT.ix


@jit
def _rls_model_reset(p, s, x0):
    n = int(p[_P.n_par])
    th = dyn2(s, _S.theta)
    P = dyn3(s, _S.P)
    th[:] = 0.0
    P[:] = 0.0
    for a in range(3):
        for i in range(n):
            P[a, i, i] = p[_P.p0]
    put(s[_S.x_prev], x0)
    dr = dyn2(s, _S.d_ring)
    fr = dyn2(s, _S.f_ring)
    dr[:] = 0.0
    fr[:] = 0.0
    s[_S.d_newest] = dr.shape[0] - 1
    s[_S.f_newest] = fr.shape[0] - 1
    s[_S.active] = 0.0


@jit
def _update(p, s, phi, y):
    """One RLS update of every axis with information (``active``)."""
    n = int(p[_P.n_par])
    n_reg = n - int(p[_P.bias])
    dz = p[_P.dead_zone]
    act = s[_S.active]
    for a in range(3):
        energy = 0.0
        for i in range(n_reg):
            energy = max(energy, abs(phi[a, i]))
        act[a] = 1.0 if (energy > dz or abs(y[a]) > dz) else 0.0
    th = dyn2(s, _S.theta)
    P = dyn3(s, _S.P)
    Pphi = dyn1(s, _S.Pphi)
    lam = p[_P.lam]
    cap = p[_P.p_max] * n
    for a in range(3):
        if act[a] == 0.0:
            continue
        Pa = P[a]
        ph = phi[a]
        denom = lam
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += Pa[i, j] * ph[j]
            Pphi[i] = acc
            denom += ph[i] * acc
        err = y[a]
        for i in range(n):
            err -= th[a, i] * ph[i]
        for i in range(n):
            th[a, i] += Pphi[i] / denom * err
        # P ← (P − K Pφᵀ) / λ with K = Pφ / denom, symmetrised, trace capped
        tr = 0.0
        for i in range(n):
            for j in range(i, n):
                vij = (Pa[i, j] - Pphi[i] / denom * Pphi[j]) / lam
                vji = (Pa[j, i] - Pphi[j] / denom * Pphi[i]) / lam
                v = 0.5 * (vij + vji)
                Pa[i, j] = v
                Pa[j, i] = v
            tr += Pa[i, i]
        if tr > cap:
            r = cap / tr
            for i in range(n):
                for j in range(n):
                    Pa[i, j] *= r


@jit
def _rls_model_step(p, s, x, f, out):
    na, nb, nk = int(p[_P.na]), int(p[_P.nb]), int(p[_P.nk])
    coupled = p[_P.coupled] != 0.0
    n = int(p[_P.n_par])
    ds, fs = p[_P.d_scale], p[_P.f_scale]
    xp = s[_S.x_prev]
    y = np.empty(3)                 # the new increment d(t)
    for c in range(3):
        y[c] = (x[c] - xp[c]) / ds
        xp[c] = x[c]
    fr = dyn2(s, _S.f_ring)
    nf = fr.shape[0]
    fi = (int(s[_S.f_newest]) + 1) % nf
    s[_S.f_newest] = fi
    for c in range(3):
        fr[fi, c] = f[c] / fs
    dr = dyn2(s, _S.d_ring)
    nd = dr.shape[0]
    di = int(s[_S.d_newest])        # d_ring row (di − i) is d(t − 1 − i)
    phi = dyn2(s, _S.phi)
    for a in range(3):
        for i in range(na):
            phi[a, i] = dr[(di - i) % nd, a]
        for j in range(nb):
            row = fr[(fi - nk - j) % nf]
            if coupled:
                for c in range(3):
                    phi[a, na + 3 * j + c] = row[c]
            else:
                phi[a, na + j] = row[a]
        if p[_P.bias] != 0.0:
            phi[a, n - 1] = 1.0
    _update(p, s, phi, y)
    di = (di + 1) % nd
    put(dr[di], y)
    s[_S.d_newest] = di
    # the H-step forecast, force held at f(t)
    H = int(p[_P.horizon])
    th = dyn2(s, _S.theta)
    act = s[_S.active]
    hist = dyn1(s, _S.hist)         # newest first: d(k − 1), d(k − 2), …
    dmax = p[_P.max_speed] * p[_P.dt] / ds * H
    xh = out[_O.x_hat]
    for a in range(3):
        if act[a] == 0.0:
            xh[a] = x[a]
            continue
        for i in range(na):
            hist[i] = dr[(di - i) % nd, a]
        total = 0.0
        for k in range(1, H + 1):
            g = th[a, n - 1] if p[_P.bias] != 0.0 else 0.0
            for j in range(nb):
                lag = nk + j - 1    # u(t + k − nk − j): a past force while k − 1 < lag
                if k - 1 < lag:
                    row = fr[(fi - (lag - k + 1)) % nf]
                else:
                    row = fr[fi]
                if coupled:
                    for c in range(3):
                        g += th[a, na + 3 * j + c] * row[c]
                else:
                    g += th[a, na + j] * row[a]
            d = g
            for i in range(na):
                d += th[a, i] * hist[i]
            for i in range(na - 1, 0, -1):
                hist[i] = hist[i - 1]
            if na > 0:
                hist[0] = d
            total += d
        total = min(max(total, -dmax), dmax)
        xh[a] = x[a] + total * ds


@jit
def rls_reset(p, s, x0):
    _rls_model_reset(p, s, x0)
    guard_reset(dyn1(s, _S.gring), x0)


@jit
def rls_step(p, s, x, f, out):
    """One sample: the model's prediction, then the cv fallback
    (:func:`~cocarry.core.pred_common.guard_apply`, when ``guard`` is on)."""
    _rls_model_step(p, s, x, f, out)
    guard_apply(p[_P.guard], p[_P.guard_lam], dyn1(s, _S.gring), x, out[_O.x_hat])


_ENTRIES = []


def entries():
    """``(step, reset)``: the C entry points of arx-online (RLS)
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            rls_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            rls_reset(vec(p, n_p), vec(s, n_s), vec(x0, 3))
        _ENTRIES.extend((c_step, c_reset))
    return _ENTRIES[0], _ENTRIES[1]
