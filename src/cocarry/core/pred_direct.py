"""``direct`` and ``mix``: a direct H-step regression and an online mixture of experts.

**direct.** Per axis ``a`` (the same coefficients for x, y and z), from block averages of the
past velocity and force over the windows ``edges = (e_0 = 0, e_1, …, e_m)`` samples back::

    v_j = (x(t − e_j) − x(t − e_{j+1})) / ((e_{j+1} − e_j) dt)        [m/s]
    g_j = mean of (f(k) − f0), k = t − e_{j+1} + 1 … t − e_j          [N]
    x̂(t + H | t) = x(t) + Σ_j c_j v_j + Σ_j d_j g_j

(``f0`` the first sample's force when ``zero_force``, else 0: a sensor offset must not read
as a push). No intercept; the coefficients ``(c, d)`` for each horizon are a ridge fit of the
displacement ``x(t + H) − x(t)`` (``cocarry.intention.direct.fit_direct``). The history is a
ring of ``e_m + 1`` positions and running force sums: O(m) per sample, flat in the history.
Before ``e_m`` samples exist the missing positions are the start position and the missing
forces zero.

**mix.** Experts ``hold``, ``cv`` (last increment), ``damped`` (the last increment with a
per-sample decay ``phi``: ``x + Δx Σ_{k=1..H} phi^k``) and, with a model, ``direct`` and
``cv+direct``, the average of the two (their errors are partly independent, while the
exponential weights alone would concentrate on one expert); ``active`` chooses which of them
take part (:data:`EXPERT_SETS` in ``cocarry.intention.direct``). Every
prediction is kept until its target arrives ``H`` samples later (delayed feedback: strictly
causal); then each expert's squared 3-D error enters its exponentially forgotten sums
``S_i ← lam S_i + e_i²``, ``N ← lam N + 1``, which start from a prior of ``n0`` pseudo-samples
at the expert's training error (``prior``). Weights ``w_i ∝ exp(−eta (m_i / min_j m_j − 1))``,
``m_i = S_i / N`` (uniform while ``N = 0``); the output is ``Σ w_i x̂_i``.

Functions :func:`direct_features_run` and :func:`mix_run_errors` run the same per-sample code
over whole recordings (training features, training errors of the experts).
"""

from __future__ import annotations

import math

import numpy as np

from .entry import PRED_RESET, PRED_STEP, centry, vec
from .jit import jit
from .layout import Layout, dyn1, dyn2, dyn3, dynamic
from .pred_common import HEADER, OUT

__all__ = ["DIRECT_PARAMS", "DIRECT_STATE", "EXPERTS", "MIX_PARAMS", "MIX_STATE",
           "direct_entries", "direct_features_run", "direct_reset", "direct_step", "mix_entries",
           "mix_reset", "mix_run", "mix_step"]
_OUT_N = OUT.size

EXPERTS = ("hold", "cv", "damped", "direct", "cv+direct")
"""The mixture's experts, in the order of its weights."""
N_EXP = len(EXPERTS)

_DIRECT_FIELDS = dict(zero_force=1, edges=dynamic(1), coef=dynamic(1))
_DSTATE_FIELDS = dict(newest=1, started=1, f0=3, xring=dynamic(2), sring=dynamic(2),
                      feat=dynamic(2))

DIRECT_PARAMS = Layout("direct.params", base=HEADER, **_DIRECT_FIELDS)
"""``edges`` ``(m + 1,)`` window edges [samples], ``coef`` ``(2 m,)``: velocity then force."""
DIRECT_STATE = Layout("direct.state", **_DSTATE_FIELDS)
"""``xring`` / ``sring`` ``(e_m + 1, 3)``: positions and running sums of ``f − f0``; ``feat``
``(3, 2 m)`` scratch (the last features)."""

MIX_PARAMS = Layout("mix.params", base=HEADER, has_direct=1, eta=1, lam=1, n0=1, phi=1,
                    prior=N_EXP, active=N_EXP, **_DIRECT_FIELDS)
"""``active`` ``(N_EXP,)``: 1 for the experts in the mixture, 0 for those left out (weight 0;
``direct`` and ``cv+direct`` need ``has_direct``)."""
MIX_STATE = Layout("mix.state", x_prev=3, pnewest=1, count=1, N=1, S=N_EXP, weights=N_EXP,
                   pring=dynamic(3), **_DSTATE_FIELDS)
"""``pring`` ``(H, N_EXP, 3)``: every expert's predictions awaiting their target."""

_P = DIRECT_PARAMS.ix
_S = DIRECT_STATE.ix
_MP = MIX_PARAMS.ix
_MS = MIX_STATE.ix
_O = OUT.ix


# ------------------------------------------------------------------ direct (shared by mix)
@jit
def _d_reset(s, ix_newest, ix_started, xring, sring, x0):
    for k in range(xring.shape[0]):
        xring[k] = x0
        sring[k] = 0.0
    s[ix_newest] = xring.shape[0] - 1
    s[ix_started] = 0.0


@jit
def _d_push(zero_force, s, ix_newest, ix_started, f0, xring, sring, x, f):
    """Add one sample to the rings; returns the newest row."""
    if s[ix_started] == 0.0:
        s[ix_started] = 1.0
        for c in range(3):
            f0[c] = f[c] if zero_force != 0.0 else 0.0
    n = xring.shape[0]
    prev = int(s[ix_newest])
    i = (prev + 1) % n
    for c in range(3):
        xring[i, c] = x[c]
        sring[i, c] = sring[prev, c] + (f[c] - f0[c])
    s[ix_newest] = i
    return i


@jit
def _d_predict(edges, coef, dt, xring, sring, i, x, feat, xh):
    """The direct prediction from the rings (newest row ``i``) into ``xh``; ``feat`` (3, 2m)."""
    n = xring.shape[0]
    m = edges.shape[0] - 1
    for a in range(3):
        disp = 0.0
        for j in range(m):
            e0, e1 = int(edges[j]), int(edges[j + 1])
            r0, r1 = (i - e0) % n, (i - e1) % n
            w = e1 - e0
            v = (xring[r0, a] - xring[r1, a]) / (w * dt)
            g = (sring[r0, a] - sring[r1, a]) / w
            feat[a, j] = v
            feat[a, m + j] = g
            disp += coef[j] * v + coef[m + j] * g
        xh[a] = x[a] + disp


@jit
def direct_reset(p, s, x0):
    _d_reset(s, _S.newest, _S.started, dyn2(s, _S.xring), dyn2(s, _S.sring), x0)


@jit
def direct_step(p, s, x, f, out):
    xring, sring = dyn2(s, _S.xring), dyn2(s, _S.sring)
    i = _d_push(p[_P.zero_force], s, _S.newest, _S.started, s[_S.f0], xring, sring, x, f)
    _d_predict(dyn1(p, _P.edges), dyn1(p, _P.coef), p[_P.dt], xring, sring, i, x,
               dyn2(s, _S.feat), out[_O.x_hat])


@jit
def direct_features_run(p, s, X, F, feats):
    """Step ``direct`` through ``X``, ``F`` (n, 3) from :func:`direct_reset` at ``X[0]``; row
    ``k`` of ``feats`` (n, 3, 2m) gets the features of sample ``k`` (what fitting regresses
    on: the very code of the online step)."""
    direct_reset(p, s, X[0])
    out = np.zeros(_OUT_N)
    feat = dyn2(s, _S.feat)
    for k in range(X.shape[0]):
        direct_step(p, s, X[k], F[k], out)
        feats[k] = feat


# ------------------------------------------------------------------ mix
@jit
def mix_reset(p, s, x0):
    _d_reset(s, _MS.newest, _MS.started, dyn2(s, _MS.xring), dyn2(s, _MS.sring), x0)
    for c in range(3):
        s[_MS.x_prev][c] = x0[c]
    pr = dyn3(s, _MS.pring)
    pr[:] = 0.0
    s[_MS.pnewest] = pr.shape[0] - 1
    s[_MS.count] = 0.0
    n0 = p[_MP.n0]
    s[_MS.N] = n0
    S = s[_MS.S]
    for e in range(N_EXP):
        S[e] = n0 * p[_MP.prior][e]
    _weights(p, s)


@jit
def _weights(p, s):
    w = s[_MS.weights]
    act = p[_MP.active]
    n_act = 0.0
    for e in range(N_EXP):
        if act[e] != 0.0:
            n_act += 1.0
    N = s[_MS.N]
    if N <= 0.0:
        for e in range(N_EXP):
            w[e] = 1.0 / n_act if act[e] != 0.0 else 0.0
        return
    S = s[_MS.S]
    best = math.inf
    for e in range(N_EXP):
        if act[e] != 0.0:
            best = min(best, S[e] / N)
    best = max(best, 1e-30)
    eta = p[_MP.eta]
    tot = 0.0
    for e in range(N_EXP):
        if act[e] != 0.0:
            z = -eta * (S[e] / N / best - 1.0)
            w[e] = math.exp(z) if z > -60.0 else 0.0    # no denormals (slow arithmetic)
            tot += w[e]
        else:
            w[e] = 0.0
    for e in range(N_EXP):
        w[e] /= tot


@jit
def mix_step(p, s, x, f, out):
    H = int(p[_MP.horizon])
    pr = dyn3(s, _MS.pring)
    nr = pr.shape[0]
    j = (int(s[_MS.pnewest]) + 1) % nr      # holds the prediction made H samples ago
    # delayed feedback: the predictions made at t − H (slot j) meet their target x(t)
    lam = p[_MP.lam]
    S = s[_MS.S]
    if s[_MS.count] >= H:
        s[_MS.N] = lam * s[_MS.N] + 1.0
        for e in range(N_EXP):
            err = 0.0
            for c in range(3):
                d = x[c] - pr[j, e, c]
                err += d * d
            S[e] = lam * S[e] + err
        _weights(p, s)
    # the experts' predictions now
    xring, sring = dyn2(s, _MS.xring), dyn2(s, _MS.sring)
    i = _d_push(p[_MP.zero_force], s, _MS.newest, _MS.started, s[_MS.f0], xring, sring, x, f)
    xp = s[_MS.x_prev]
    phi = p[_MP.phi]
    damp = phi * (1.0 - phi ** H) / (1.0 - phi) if phi < 1.0 else float(H)
    slot = pr[j]
    for c in range(3):
        dx = x[c] - xp[c]
        slot[0, c] = x[c]
        slot[1, c] = x[c] + H * dx
        slot[2, c] = x[c] + damp * dx
        xp[c] = x[c]
    if p[_MP.has_direct] != 0.0:
        _d_predict(dyn1(p, _MP.edges), dyn1(p, _MP.coef), p[_MP.dt], xring, sring, i, x,
                   dyn2(s, _MS.feat), slot[3])
    else:
        for c in range(3):
            slot[3, c] = x[c]
    for c in range(3):
        slot[4, c] = 0.5 * (slot[1, c] + slot[3, c])
    s[_MS.pnewest] = j
    s[_MS.count] = s[_MS.count] + 1.0
    w = s[_MS.weights]
    xh = out[_O.x_hat]
    for c in range(3):
        acc = 0.0
        for e in range(N_EXP):
            acc += w[e] * slot[e, c]
        xh[c] = acc


@jit
def mix_run(p, s, X, F, out, weights):
    """Step ``mix`` through ``X``, ``F`` (n, 3) from :func:`mix_reset` at ``X[0]``: row ``k``
    of ``out`` (n, 3) the prediction and of ``weights`` (n, N_EXP) the weights after sample
    ``k``. With ``lam = 1`` and ``n0 = 0`` the final ``S / N`` are the experts' mean squared
    errors over the recording (the training prior)."""
    mix_reset(p, s, X[0])
    o = np.zeros(_OUT_N)
    for k in range(X.shape[0]):
        for c in range(_OUT_N):
            o[c] = 0.0
        mix_step(p, s, X[k], F[k], o)
        for c in range(3):
            out[k, c] = o[c]
        for e in range(N_EXP):
            weights[k, e] = s[_MS.weights][e]


_ENTRIES_DIRECT = []
_ENTRIES_MIX = []


def direct_entries():
    """``(step, reset)``: the C entry points of direct (:mod:`cocarry.core.entry`), compiled
    or loaded from the disk cache on first use."""
    if not _ENTRIES_DIRECT:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            direct_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            direct_reset(vec(p, n_p), vec(s, n_s), vec(x0, 3))
        _ENTRIES_DIRECT.extend((c_step, c_reset))
    return _ENTRIES_DIRECT[0], _ENTRIES_DIRECT[1]


def mix_entries():
    """``(step, reset)``: the C entry points of mix (:mod:`cocarry.core.entry`), compiled or
    loaded from the disk cache on first use."""
    if not _ENTRIES_MIX:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            mix_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            mix_reset(vec(p, n_p), vec(s, n_s), vec(x0, 3))
        _ENTRIES_MIX.extend((c_step, c_reset))
    return _ENTRIES_MIX[0], _ENTRIES_MIX[1]
