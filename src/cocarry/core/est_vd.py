"""``variable-damping``: the user-intent damping law of Bitz et al. (thesis eqs. 3.31, 3.35).

Per axis: a causal low pass (second-order sections, :mod:`.filt`, started at the steady state
of the first sample) on the position, backward differences ``v = Δx_f / dt``, ``a = Δv / dt``,
the user intent ``p = v a``, the damping of eq. 3.31 (:func:`damping_law`, gains ``k_p > 0``,
``k_n > 0`` of the corrected eq. 3.32, computed by the Python class) and the critically damped
stiffness ``max(b, 0)² / (4 m)`` (eq. 3.35; none exists for ``b < 0``). The mass reported is
the configured admittance mass. The force is not used.
"""

from __future__ import annotations

import math

import numpy as np

from .entry import EST_RESET, EST_STEP, centry, vec
from .est_common import HEADER, OUT
from .filt import sos_start, sos_step
from .jit import jit
from .layout import Layout, dyn2, dyn3, dynamic

__all__ = ["VD_PARAMS", "VD_STATE", "damping_law", "damping_law_many", "vd_intents", "vd_reset",
           "vd_step"]
_OUT_N = OUT.size

VD_PARAMS = Layout("variable-damping.params", base=HEADER, b_ub=1, b_lb=1, b_c=1, k_p=3, k_n=3,
                   mass=3, sos=dynamic(2), zi=dynamic(2))
"""``k_p``, ``k_n``: per-axis gains of eq. 3.32; ``sos`` ``(n, 6)`` the low pass, ``zi`` ``(n, 2)``
its unit-step steady state (``scipy.signal.sosfilt_zi``)."""

VD_STATE = Layout("variable-damping.state", started=1, x_f=3, v=3, intent=3, z=dynamic(3))
"""``x_f``, ``v``: the last filtered position and velocity; ``intent`` the last ``ẋẍ``; ``z``
``(n, 2, 3)`` the filter state."""

_P = VD_PARAMS.ix
_S = VD_STATE.ix
_O = OUT.ix
_OUT_SIZE = OUT.size


@jit
def _expit(u):
    """The logistic ``1 / (1 + exp(-u))``, without overflow for any ``u``."""
    if u >= 0:
        return 1.0 / (1.0 + math.exp(-u))
    e = math.exp(u)
    return e / (1.0 + e)


@jit
def damping_law(p, b_ub, b_lb, b_c, k_p, k_n):
    """Eq. 3.31 for one intent ``p``: within ``[b_lb + b_c, b_ub + b_c]`` for every ``p``."""
    if p >= 0:
        return -b_lb + 2.0 * b_lb * _expit(k_p * p) + b_c
    return b_ub - 2.0 * b_ub * _expit(k_n * p) + b_c


@jit
def damping_law_many(p, b_ub, b_lb, b_c, k_p, k_n, out):
    """:func:`damping_law` element-wise over flat arrays ``p``, ``k_p``, ``k_n`` → ``out``."""
    for i in range(p.shape[0]):
        out[i] = damping_law(p[i], b_ub, b_lb, b_c, k_p[i], k_n[i])


@jit
def vd_reset(p, s):
    s[_S.started] = 0.0
    s[_S.intent] = 0.0


@jit
def vd_step(p, s, x, f, out):
    z = dyn3(s, _S.z)
    xf = s[_S.x_f]
    v_prev = s[_S.v]
    if s[_S.started] == 0.0:
        sos_start(dyn2(p, _P.zi), x, z)
        for c in range(3):
            xf[c] = x[c]
            v_prev[c] = 0.0
        s[_S.started] = 1.0
    y = np.empty(3)
    sos_step(dyn2(p, _P.sos), z, x, y)
    dt = p[_P.dt]
    b_ub, b_lb, b_c = p[_P.b_ub], p[_P.b_lb], p[_P.b_c]
    k_p, k_n, mass = p[_P.k_p], p[_P.k_n], p[_P.mass]
    intent = s[_S.intent]
    m_o, d_o, k_o = out[_O.mass], out[_O.damping], out[_O.stiffness]
    for c in range(3):
        v = (y[c] - xf[c]) / dt
        a = (v - v_prev[c]) / dt
        xf[c] = y[c]
        v_prev[c] = v
        intent[c] = v * a
        b = damping_law(v * a, b_ub, b_lb, b_c, k_p[c], k_n[c])
        m_o[c] = mass[c]
        d_o[c] = b
        k_o[c] = b * b / (4.0 * mass[c]) if b > 0 else 0.0
    out[_O.valid] = 1.0


@jit
def vd_intents(p, s, X, intent):
    """Step over positions ``X`` ``(n, 3)`` and write the intent ``ẋẍ`` of every sample into
    ``intent`` ``(n, 3)``."""
    o = np.empty(_OUT_SIZE)
    for k in range(X.shape[0]):
        vd_step(p, s, X[k], X[k], o)
        for c in range(3):
            intent[k, c] = s[_S.intent.start + c]


_ENTRIES = []


def entries():
    """``(step, reset)``: the C entry points of variable-damping
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES:
        @centry(EST_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            vd_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(EST_RESET)
        def c_reset(p, n_p, s, n_s):
            vd_reset(vec(p, n_p), vec(s, n_s))
        _ENTRIES.extend((c_step, c_reset))
    return _ENTRIES[0], _ENTRIES[1]
