"""``online``: exponentially weighted RLS on band-passed signals, with change detection.

Per axis the regression ``y = φᵀθ`` at sample ``k − 2``: ``y = −B f``, ``φ = [B x, B ẋ, B ẍ] ·
scale`` (``B`` the band-pass, ẋ and ẍ five-point central differences of ``B x``; ``scale =
[w0², w0, 1]`` makes the columns of one size at the band centre ``w0``) and ``θ = [K, D, M] /
scale`` (the Python class :class:`cocarry.impedance.online.OnlineRLS` documents the
method and designs ``B``, the zero-input responses ``psi`` and the noise correlation factor
``kappa``). Rows ``0..2`` of ``theta``/``P`` are the reported slow bank (x, y, z), rows ``3..5``
the fast bank (``rows`` = 6; 3 when it is disabled).

Per sample: the band-pass (:mod:`.filt`), the differences, an RLS update of every bank whose
axis has band-passed motion (with the covariance bounded at ten times the prior variance), the
two change tests (Mahalanobis or marginal distance between the banks, and the slow bank's short
vs long prediction error), and on a confirmed change the refit of the slow bank on the data since
the maximum-likelihood change time (:func:`_refit`) or a restart / covariance inflation. The
standard deviations (:func:`online_std`) combine the data's information with the prior in
absolute units; the step reports them refreshed every ``std_every`` samples.
"""

from __future__ import annotations

import math

import numpy as np

from .entry import EST_RESET, EST_STEP, centry, vec
from .est_common import HEADER, OUT
from .filt import sos_step
from .jit import jit
from .layout import Layout, dyn1, dyn2, dyn3, dynamic
from .small import inverse, solve, sym_eig

__all__ = ["ONLINE_PARAMS", "ONLINE_STATE", "online_estimate", "online_reset", "online_std",
           "online_step"]
_OUT_N = OUT.size

ONLINE_PARAMS = Layout(
    "online.params", base=HEADER, rows=1, lam=6, scale=3, theta0=3, p0=3, kappa=1,
    min_excitation=1, threshold=1, confirm_n=1, residual_ratio=1, lr=1, wl_min=1, marginal=1,
    inflate=1, inflation=1, carry_mass=1, nbuf=1, blk=1, std_every=1, sos=dynamic(2),
    psi=dynamic(2), decay=dynamic(1))
"""``rows`` 3 or 6 (with the fast bank); ``lam`` the forgetting factor of every row; ``theta0``,
``p0`` the prior mean and variance in scaled units; ``kappa`` the variance factor of the
band-passed noise's correlation; ``lr`` the residual test's short forgetting factor,
``wl_min`` the long weight it needs; ``marginal`` = 1: per-parameter test (0: Mahalanobis);
``inflate`` = 1: a change inflates the covariance (0: restart / refit); ``nbuf`` the change-point
buffer in samples (0: no refit), ``blk`` its block; ``sos`` the band-pass ``(n, 6)``; ``psi``
``(nbuf + 8, n_psi)`` its normalised zero-input responses; ``decay[j] = exp(−j dt / tau)`` the
refit's weight of the sample ``j`` samples old (the slow bank's forgetting)."""

ONLINE_STATE = Layout(
    "online.state", started=1, offset=6, hist=(5, 6), n=1, theta=(6, 3), P=(6, 3, 3), s2=6,
    wsum=6, exc=3, over=3, e2s=3, ws=3, e2l=3, wl=3, changes=1, delay=1, std_ok=1, std=(6, 3),
    have_last=1, std_last=(3, 3), std_age=1, bi=1, bfill=1, z=dynamic(3), bphi=dynamic(3),
    by=dynamic(2), bact=dynamic(2))
"""``offset`` the first sample (subtracted); ``hist`` band-passed ``[x, f]`` at ``k … k−4``;
``s2``/``wsum`` each row's residual variance (EWMA) and weight; ``exc`` the band-passed motion
power; ``over`` samples the banks have disagreed; ``e2s``/``ws``, ``e2l``/``wl`` the slow bank's
short and long squared prediction error; ``changes`` detected changes, ``delay`` the last
refit's detection delay [s] (NaN: none); ``std`` the current std of every row (valid when
``std_ok``), ``std_last`` the reported one (``have_last``) and its age; ``bphi``/``by``/``bact``
the change-point ring buffer ``(nbuf, 3, 3)``/``(nbuf, 3)``/``(nbuf, 3)`` of the slow bank's
regressors, force and activity, ``bi`` its next row, ``bfill`` its fill."""

_P = ONLINE_PARAMS.ix
_S = ONLINE_STATE.ix
_O = OUT.ix
ONLINE_STATE_SIZE = ONLINE_STATE.size


_HEADERS = tuple((ONLINE_STATE.offsets[k], 1 + v.ndim) for k, v in ONLINE_STATE.shapes.items()
                 if not isinstance(v, tuple))
"""``(start, width)`` of the dynamic fields' headers: :func:`online_reset` keeps them."""


@jit
def online_reset(p, s):
    keep = np.empty(ONLINE_STATE_SIZE)
    for i in range(ONLINE_STATE_SIZE):
        keep[i] = s[i]
    s[:] = 0.0
    for h, width in _HEADERS:
        for i in range(h, h + width):
            s[i] = keep[i]
    theta = s[_S.theta].reshape((6, 3))
    P = s[_S.P].reshape((6, 3, 3))
    th0, p0 = p[_P.theta0], p[_P.p0]
    for r in range(6):
        for i in range(3):
            theta[r, i] = th0[i]
            P[r, i, i] = p0[i]
    s[_S.delay] = np.nan


@jit
def online_step(p, s, x, f, out):
    u = np.empty(6)
    for c in range(3):
        u[c] = x[c]
        u[3 + c] = f[c]
    off = s[_S.offset]
    if s[_S.started] == 0.0:
        for c in range(6):
            off[c] = u[c]
        s[_S.started] = 1.0
    for c in range(6):
        u[c] -= off[c]
    sos_step(dyn2(p, _P.sos), dyn3(s, _S.z), u, u)
    h = s[_S.hist].reshape((5, 6))
    for r in range(4, 0, -1):
        for c in range(6):
            h[r, c] = h[r - 1, c]
    for c in range(6):
        h[0, c] = u[c]
    s[_S.n] += 1.0
    if s[_S.n] >= 5.0:
        # five-point central differences at k−2 (the three-point ones under-estimate the
        # acceleration by (ω dt)²/12: ~90 N/m of stiffness for a 2.5 kg arm at 15-20 Hz); the
        # force is delayed by two samples to line up
        dt = p[_P.dt]
        sc = p[_P.scale]
        phi = np.empty((3, 3))
        y = np.empty(3)
        xc = np.empty(3)
        for a in range(3):
            x0, x1, x2, x3, x4 = h[0, a], h[1, a], h[2, a], h[3, a], h[4, a]
            v = (-x0 + 8 * x1 - 8 * x3 + x4) / (12 * dt)
            acc = (-x0 + 16 * x1 - 30 * x2 + 16 * x3 - x4) / (12 * (dt * dt))
            phi[a, 0] = x2 * sc[0]
            phi[a, 1] = v * sc[1]
            phi[a, 2] = acc * sc[2]
            y[a] = -h[2, 3 + a]
            xc[a] = x2
        if _update(p, s, phi, y, xc):
            _disagree(p, s)
            over = s[_S.over]
            refit_on = p[_P.inflate] == 0.0 and p[_P.nbuf] > 0
            for a in range(3):
                if over[a] < p[_P.confirm_n]:
                    continue
                # a change: refit the slow bank on the data since the estimated change time, or
                # restart it from the fast one
                if not (refit_on and _refit(p, s, a)):
                    _restart(p, s, a)
                s[_S.e2l][a], s[_S.wl][a] = s[_S.e2s][a], s[_S.ws][a]
                over[a] = 0.0
                s[_S.changes] += 1.0
                s[_S.std_ok] = 0.0
                s[_S.have_last] = 0.0
    online_estimate(p, s, out, False)


@jit
def _update(p, s, phi, y, xb):
    """The RLS update of every bank whose axis moves in the band; True if the change tests are
    due (a fast bank was updated)."""
    rows = int(p[_P.rows])
    lam = p[_P.lam]
    lf = lam[rows - 1]
    exc = s[_S.exc]
    active = np.empty(3)                # 1.0: the axis moves in the band
    anyone = False
    for a in range(3):
        exc[a] = lf * exc[a] + (1 - lf) * (xb[a] * xb[a])
        on = math.sqrt(exc[a]) >= p[_P.min_excitation]
        active[a] = 1.0 if on else 0.0
        anyone = anyone or on
    if not anyone:
        return False
    s[_S.std_ok] = 0.0
    nbuf = int(p[_P.nbuf])
    if nbuf > 0:
        i = int(s[_S.bi])
        bphi, by, bact = dyn3(s, _S.bphi), dyn2(s, _S.by), dyn2(s, _S.bact)
        for a in range(3):
            for j in range(3):
                bphi[i, a, j] = phi[a, j]
            by[i, a] = y[a]
            bact[i, a] = active[a]
        s[_S.bi] = (i + 1) % nbuf
        s[_S.bfill] = min(s[_S.bfill] + 1.0, float(nbuf))
    theta = s[_S.theta].reshape((6, 3))
    P = s[_S.P].reshape((6, 3, 3))
    s2, wsum = s[_S.s2], s[_S.wsum]
    pmax = 10.0 * p[_P.p0]
    e2 = np.empty(3)
    Pphi = np.empty(3)
    newP = np.empty((3, 3))
    d = np.empty(3)
    shrink = np.empty(3)
    for r in range(rows):
        a = r % 3
        if active[a] == 0.0:
            continue
        lr_ = lam[r]
        ph = phi[a]
        Pr = P[r]
        th = theta[r]
        quad = 0.0
        pred = 0.0
        for i in range(3):
            acc = 0.0
            for j in range(3):
                acc += Pr[i, j] * ph[j]
            Pphi[i] = acc
            quad += ph[i] * acc
            pred += ph[i] * th[i]
        denom = lr_ + quad
        err = y[a] - pred
        for i in range(3):
            gi = Pphi[i] / denom
            for j in range(3):
                newP[i, j] = (Pr[i, j] - gi * Pphi[j]) / lr_
            th[i] += gi * err
        for i in range(3):
            for j in range(i + 1, 3):
                m = 0.5 * (newP[i, j] + newP[j, i])
                newP[i, j] = m
                newP[j, i] = m
        # bound the covariance (anti-windup) at ten times the prior variance, per parameter; a
        # diagonal that rounding made non-positive is reset to a tiny positive value
        for i in range(3):
            di = newP[i, i]
            d[i] = di if di > 0 else 1e-12 * pmax[i]
        for i in range(3):
            shrink[i] = math.sqrt(min(1.0, pmax[i] / d[i]))
        for i in range(3):
            for j in range(3):
                Pr[i, j] = newP[i, j] * (shrink[i] * shrink[j])
            Pr[i, i] = min(d[i], pmax[i])
        s2[r] = lr_ * s2[r] + (1 - lr_) * (err * err) * lr_ / denom
        wsum[r] = lr_ * wsum[r] + (1 - lr_)
        if r < 3:
            e2[r] = err * err
    if rows == 6:
        lr, ll = p[_P.lr], lam[0]
        e2s, ws, e2l, wl = s[_S.e2s], s[_S.ws], s[_S.e2l], s[_S.wl]
        for a in range(3):
            if active[a] != 0.0:
                e2s[a] = lr * e2s[a] + (1 - lr) * e2[a]
                ws[a] = lr * ws[a] + (1 - lr)
                e2l[a] = ll * e2l[a] + (1 - ll) * e2[a]
                wl[a] = ll * wl[a] + (1 - ll)
        return True
    return False


@jit
def online_std(p, s):
    """``s.std`` ← the standard deviation of every row's (K, D, M) (cached until the next
    update). RLS carries the prior in σ²-normalised units (P⁻¹ = P0⁻¹ + Σφφᵀ), so σ² P would
    shrink the prior too; for the slow bank the data's information I = P⁻¹ − P0⁻¹ (clipped at
    0) is combined with the prior in absolute units, C = (I/σ̃² + P0⁻¹)⁻¹: the same as σ̃² P
    where the data dominate, the prior's variance where they are silent. The fast bank keeps
    σ̃² P; a row without data (weight ≤ 0.05) reports the prior's."""
    if s[_S.std_ok] != 0.0:
        return
    rows = int(p[_P.rows])
    sc, p0 = p[_P.scale], p[_P.p0]
    P = s[_S.P].reshape((6, 3, 3))
    std = s[_S.std].reshape((6, 3))
    s2, wsum, lam, kappa = s[_S.s2], s[_S.wsum], p[_P.lam], p[_P.kappa]
    var = np.empty(3)
    Pinv = np.empty((3, 3))
    C = np.empty((3, 3))
    w = np.empty(3)
    V = np.empty((3, 3))
    for r in range(rows):
        # residual variance × kappa / (1 + λ): the variance factor of θ
        s2k = max(s2[r] / max(wsum[r], 1e-12) * kappa / (1 + lam[r]), 1e-300)
        for i in range(3):
            var[i] = max(P[r, i, i], 0.0) * (sc[i] * sc[i])
            std[r, i] = math.sqrt(var[i] * s2k)
        if r < 3 and inverse(P[r], Pinv):
            for i in range(3):
                Pinv[i, i] -= 1.0 / p0[i]
            for i in range(3):
                for j in range(i + 1, 3):
                    m = 0.5 * (Pinv[i, j] + Pinv[j, i])
                    Pinv[i, j] = m
                    Pinv[j, i] = m
            sym_eig(Pinv, w, V)
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc += V[i, k] * max(w[k], 0.0) * V[j, k]
                    C[i, j] = acc / s2k
                C[i, i] += 1.0 / p0[i]
            if inverse(C, C):
                for i in range(3):
                    std[r, i] = math.sqrt(max(C[i, i], 0.0)) * sc[i]
        if not s[_S.wsum][r] > 0.05:
            for i in range(3):
                std[r, i] = math.sqrt(var[i])
    s[_S.std_ok] = 1.0


@jit
def _disagree(p, s):
    """The change tests of the last update: ``over[a]`` counts the consecutive samples the banks
    of axis ``a`` have disagreed."""
    theta = s[_S.theta].reshape((6, 3))
    P = s[_S.P].reshape((6, 3, 3))
    thr = p[_P.threshold]
    s2, wsum, lam, kappa = s[_S.s2], s[_S.wsum], p[_P.lam], p[_P.kappa]
    bad = np.empty(3)                   # 1.0: the banks disagree
    if p[_P.marginal] == 0.0:
        # d² = Δθᵀ (C_fast + C_slow)⁻¹ Δθ in scaled coordinates, C = P σ² κ / (1 + λ): the
        # whole vector, so a change hidden in the K–M correlation of one bank still counts
        C = np.empty((3, 3))
        d = np.empty(3)
        sol = np.empty(3)
        for a in range(3):
            ss = s2[a] / max(wsum[a], 1e-12) * kappa / (1 + lam[a])
            sf = s2[a + 3] / max(wsum[a + 3], 1e-12) * kappa / (1 + lam[a + 3])
            for i in range(3):
                d[i] = theta[a + 3, i] - theta[a, i]
                for j in range(3):
                    C[i, j] = P[a + 3, i, j] * sf + P[a, i, j] * ss
            d2 = 0.0
            if solve(C, d, sol):
                for i in range(3):
                    d2 += d[i] * sol[i]
            bad[a] = 1.0 if d2 > thr * thr else 0.0
    else:
        online_std(p, s)
        std = s[_S.std].reshape((6, 3))
        sc = p[_P.scale]
        for a in range(3):
            zmax = 0.0
            for i in range(3):
                z = abs(theta[a + 3, i] * sc[i] - theta[a, i] * sc[i]) / math.sqrt(
                    std[a + 3, i] * std[a + 3, i] + std[a, i] * std[a, i] + 1e-30)
                zmax = max(zmax, z)
            bad[a] = 1.0 if zmax > thr else 0.0
    e2s, ws, e2l, wl = s[_S.e2s], s[_S.ws], s[_S.e2l], s[_S.wl]
    over = s[_S.over]
    for a in range(3):
        # the fast bank is trusted only once its own window has filled; the residual test once
        # the long-run residual has about a second of data
        b = bad[a] != 0.0 and wsum[a + 3] > 0.9
        ratio = (e2s[a] / max(ws[a], 1e-12)) / max(e2l[a] / max(wl[a], 1e-12), 1e-30)
        b = b or (ratio > p[_P.residual_ratio] and wl[a] > p[_P.wl_min])
        over[a] = over[a] + 1.0 if b else 0.0


@jit
def _restart(p, s, a):
    """No refit: restart the slow bank of axis ``a`` from the fast one (mean, prior covariance,
    residual variance), or with ``inflate`` widen its covariance along θ_fast − θ_slow only
    (what it knows in other directions is kept, which matters when the probe excites one
    frequency at a time and the fast bank is ill-conditioned)."""
    theta = s[_S.theta].reshape((6, 3))
    P = s[_S.P].reshape((6, 3, 3))
    if p[_P.inflate] == 0.0:
        p0 = p[_P.p0]
        for i in range(3):
            theta[a, i] = theta[a + 3, i]
            for j in range(3):
                P[a, i, j] = p0[i] if i == j else 0.0
    else:
        k = p[_P.inflation]
        for i in range(3):
            di = theta[a + 3, i] - theta[a, i]
            for j in range(3):
                P[a, i, j] = P[a, i, j] + k * (di * (theta[a + 3, j] - theta[a, j]))
    s[_S.s2][a] = s[_S.s2][a + 3]
    s[_S.wsum][a] = s[_S.wsum][a + 3]


@jit
def _refit(p, s, a):
    """Slow bank of axis ``a`` ← least squares on the buffered data since the estimated change.

    With ``f = θ(t)ᵀu`` and θ stepping from θ₁ to θ₂ at τ, linearity of the band-pass gives for
    t ≥ τ ``B f = θ₂ᵀ B u + ψ(t − τ) c`` exactly (ψ: the filter's zero-input responses, ``psi``;
    ``c`` unknown nuisance coefficients). τ is the block boundary minimising the total squared
    error of a fit before it (θ) plus a fit after it — the maximum-likelihood change point for
    Gaussian errors. The slow bank gets the post-τ fit of θ and c (forgetting-weighted,
    regularised by the prior covariance around the fast estimate, the mass carried over from
    before the change when ``carry_mass``), θ's marginal covariance and its residual variance.
    Returns False with too little data (fewer than six blocks) or a singular system."""
    n = int(s[_S.bfill])
    blk = int(p[_P.blk])
    if n < 6 * blk:
        return False
    nbuf = int(p[_P.nbuf])
    bi = int(s[_S.bi])
    bphi, by, bact = dyn3(s, _S.bphi), dyn2(s, _S.by), dyn2(s, _S.bact)
    Phi = np.empty((n, 3))
    Y = np.empty(n)
    act = np.empty(n)
    for k in range(n):                                   # oldest → newest
        j = (bi - n + k + nbuf) % nbuf
        act[k] = bact[j, a]
        for i in range(3):
            Phi[k, i] = bphi[j, a, i] * act[k]
        Y[k] = by[j, a] * act[k]
    cA = np.empty((n, 9))                                # Σ φφᵀ up to each row, row-major
    cb = np.empty((n, 3))
    cc = np.empty(n)
    for k in range(n):
        for i in range(3):
            for j in range(3):
                prev = cA[k - 1, 3 * i + j] if k > 0 else 0.0
                cA[k, 3 * i + j] = prev + Phi[k, i] * Phi[k, j]
            cb[k, i] = (cb[k - 1, i] if k > 0 else 0.0) + Phi[k, i] * Y[k]
        cc[k] = (cc[k - 1] if k > 0 else 0.0) + Y[k] * Y[k]
    ridge = 1e-9 * (cA[n - 1, 0] + cA[n - 1, 4] + cA[n - 1, 8]) + 1e-300
    A = np.empty((3, 3))
    b = np.empty(3)
    th = np.empty(3)
    best, k_best = np.inf, -1
    for k in range(2 * blk, n - 2 * blk + 1, blk):       # τ = buffer index k
        for i in range(3):
            for j in range(3):
                A[i, j] = cA[k - 1, 3 * i + j]
            A[i, i] += ridge
        if not solve(A, cb[k - 1], th):
            continue
        pre = cc[k - 1] - (cb[k - 1, 0] * th[0] + cb[k - 1, 1] * th[1] + cb[k - 1, 2] * th[2])
        for i in range(3):
            for j in range(3):
                A[i, j] = cA[n - 1, 3 * i + j] - cA[k - 1, 3 * i + j]
            A[i, i] += ridge
            b[i] = cb[n - 1, i] - cb[k - 1, i]
        if not solve(A, b, th):
            continue
        post = (cc[n - 1] - cc[k - 1]) - (b[0] * th[0] + b[1] * th[1] + b[2] * th[2])
        if pre + post < best:
            best, k_best = pre + post, k
    if k_best < 0:
        return False
    m = n - k_best
    psi = dyn2(p, _P.psi)
    decay = dyn1(p, _P.decay)
    npsi = psi.shape[1]
    nr = 3 + npsi
    R = np.empty((m, nr))
    w = np.empty(m)
    for k in range(m):
        for i in range(3):
            R[k, i] = Phi[k_best + k, i]
        for i in range(npsi):
            R[k, 3 + i] = psi[k, i]
        w[k] = decay[m - 1 - k]                          # the slow bank's forgetting
    G = np.empty((nr, nr))
    rhs = np.empty(nr)
    G[:, :] = 0.0
    rhs[:] = 0.0
    for k in range(m):
        wy = w[k] * Y[k_best + k]
        for i in range(nr):
            ri = R[k, i]
            for j in range(nr):
                G[i, j] += ri * (R[k, j] * w[k])
            rhs[i] += ri * wy
    # prior of the refit: the fast bank's K and D with the prior's (wide) variance, but the mass
    # carried over from before the change with four times the slow bank's own variance — the
    # limb's mass does not change when the human co-contracts (K, D are neural)
    theta = s[_S.theta].reshape((6, 3))
    P = s[_S.P].reshape((6, 3, 3))
    th0 = np.empty(3)
    p0 = np.empty(3)
    prior_var = p[_P.p0]
    for i in range(3):
        th0[i] = theta[a + 3, i]
        p0[i] = prior_var[i]
    if p[_P.carry_mass] != 0.0:
        th0[2] = theta[a, 2]
        p0[2] = min(p0[2], 4.0 * P[a, 2, 2])
    for i in range(3):
        G[i, i] += 1.0 / p0[i]
        rhs[i] += 1.0 / p0[i] * th0[i]
    tr = 0.0
    for i in range(npsi):
        tr += G[3 + i, 3 + i]
    for i in range(npsi):
        G[3 + i, 3 + i] += 1e-9 * tr / npsi + 1e-300
    Ginv = np.empty((nr, nr))
    if not inverse(G, Ginv):
        return False
    sol = np.empty(nr)
    for i in range(nr):
        sol[i] = 0.0
        for j in range(nr):
            sol[i] += Ginv[i, j] * rhs[j]
    rss, wtot, cnt = 0.0, 0.0, 0.0
    for k in range(m):
        fit = 0.0
        for i in range(nr):
            fit += R[k, i] * sol[i]
        res = Y[k_best + k] - fit
        rss += w[k] * (res * res)
        wtot += w[k]
        cnt += act[k_best + k]
    for i in range(3):
        theta[a, i] = sol[i]
        for j in range(3):
            P[a, i, j] = 0.5 * (Ginv[i, j] + Ginv[j, i])
    lam = p[_P.lam][a]
    wsum = 1 - lam**cnt
    s[_S.s2][a] = rss / max(wtot, 1.0) * wsum
    s[_S.wsum][a] = wsum
    s[_S.delay] = m * p[_P.dt]
    return True


@jit
def online_estimate(p, s, out, fresh):
    """The slow bank's estimate, clipped at zero, into ``out``, with its std (refreshed every
    ``std_every`` calls, at once after a detected change or with ``fresh``)."""
    if fresh:
        s[_S.have_last] = 0.0
    last = s[_S.std_last].reshape((3, 3))
    if s[_S.have_last] == 0.0 or s[_S.std_age] >= p[_P.std_every]:
        online_std(p, s)
        std = s[_S.std].reshape((6, 3))
        for a in range(3):
            for i in range(3):
                last[a, i] = std[a, i]
        s[_S.std_age] = 0.0
        s[_S.have_last] = 1.0
    s[_S.std_age] += 1.0
    theta = s[_S.theta].reshape((6, 3))
    sc = p[_P.scale]
    k, d, m = out[_O.stiffness], out[_O.damping], out[_O.mass]
    k_sd, d_sd, m_sd = out[_O.stiffness_std], out[_O.damping_std], out[_O.mass_std]
    for a in range(3):
        k[a] = max(theta[a, 0] * sc[0], 0.0)
        d[a] = max(theta[a, 1] * sc[1], 0.0)
        m[a] = max(theta[a, 2] * sc[2], 0.0)
        k_sd[a] = last[a, 0]
        d_sd[a] = last[a, 1]
        m_sd[a] = last[a, 2]
    out[_O.valid] = 1.0
    out[_O.has_std] = 1.0


_ENTRIES = []


def entries():
    """``(step, reset)``: the C entry points of the online estimator
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES:
        @centry(EST_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            online_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(EST_RESET)
        def c_reset(p, n_p, s, n_s):
            online_reset(vec(p, n_p), vec(s, n_s))
        _ENTRIES.extend((c_step, c_reset))
    return _ENTRIES[0], _ENTRIES[1]
