"""``human-inverse``: the human's intended position from the arm model, inverted.

The human's force on the object is ``f_h = K_h (x_h − x) + D_h (ẋ_h − ẋ) − M_h ẍ`` (thesis
eq. 3.1). With the lag ``e = x_h − x`` this is the first-order system ``K_h e + D_h ė = f_h +
M_h ẍ``: ``e`` follows ``(f + m ẍ) / K_h`` through the low-pass ``1 / (1 + s D_h / K_h)``,
integrated exactly per sample (``c = 1 − exp(−K_h dt / D_h)``, the input held over the
sample). ``m`` (``acc_mass``) times the measured acceleration adds back the inertia the
flange force misses; the acceleration is the twice-differenced position through a first-order
low-pass (``beta = 1 − exp(−2π f_c dt)``). The prediction is ``x + e + (ẋ + ė) H dt``: the
position the human intends, ``H`` samples ahead along its current velocity.
"""

from __future__ import annotations

from .entry import PRED_RESET, PRED_STEP, centry, vec
from .jit import jit
from .layout import Layout
from .pred_common import HEADER, OUT
from .small import put

__all__ = ["HI_PARAMS", "HI_STATE", "human_inverse_reset", "human_inverse_step"]
_OUT_N = OUT.size

HI_PARAMS = Layout("human-inverse.params", base=HEADER, c=3, inv_k=3, acc_mass=1, beta=1)
"""Per axis the discretised lag's gain ``c`` and ``1 / K_h`` [m/N]; ``acc_mass`` [kg] and the
acceleration filter's ``beta``."""

HI_STATE = Layout("human-inverse.state", e=3, x1=3, v1=3, a=3)
"""The lag ``e`` [m], the last position, velocity and the filtered acceleration."""

_P = HI_PARAMS.ix
_S = HI_STATE.ix
_O = OUT.ix


@jit
def human_inverse_reset(p, s, x0):
    s[_S.e] = 0.0
    put(s[_S.x1], x0)
    s[_S.v1] = 0.0
    s[_S.a] = 0.0


@jit
def human_inverse_step(p, s, x, f, out):
    dt = p[_P.dt]
    inv = 1.0 / dt
    H = p[_P.horizon] * dt
    c, ik = p[_P.c], p[_P.inv_k]
    m, b = p[_P.acc_mass], p[_P.beta]
    e, x1, v1, a = s[_S.e], s[_S.x1], s[_S.v1], s[_S.a]
    xh = out[_O.x_hat]
    for i in range(3):
        v = (x[i] - x1[i]) * inv
        a[i] += b * ((v - v1[i]) * inv - a[i])
        x1[i] = x[i]
        v1[i] = v
        e_old = e[i]
        e[i] += c[i] * ((f[i] + m * a[i]) * ik[i] - e[i])
        xh[i] = x[i] + e[i] + (v + (e[i] - e_old) * inv) * H


_ENTRIES = []


def entries():
    """``(step, reset)``: the C entry points of human-inverse
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            human_inverse_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            human_inverse_reset(vec(p, n_p), vec(s, n_s), vec(x0, 3))
        _ENTRIES.extend((c_step, c_reset))
    return _ENTRIES[0], _ENTRIES[1]
