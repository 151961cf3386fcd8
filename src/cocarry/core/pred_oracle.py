"""``oracle`` / ``oracle-freehand``: the simulated human's true intended motion, a table lookup.

Ground truth, never available on a real robot: the table holds, per sample ``j`` of the
intended motion (``j dt`` after it starts, ``delay`` samples after the run starts), the
intended TCP position, velocity and acceleration (computed by the caller: the intended path
itself, or the free-hand motion along which the human pushes nothing). At run sample ``k``,
``j = k − delay``; before the motion the first row and no rates, after the table's end the
last row and no rates. The prediction is ``x`` moved by the intended displacement over the
horizon, ``x + pos(j + H) − pos(j)``; the velocity and acceleration now are reported
(``rates`` = 1).
"""

from __future__ import annotations

from .entry import PRED_RESET, PRED_STEP, centry, vec
from .jit import jit
from .layout import Layout, dyn2, dynamic
from .pred_common import HEADER, OUT
from .small import put

__all__ = ["ORACLE_PARAMS", "ORACLE_STATE", "oracle_reset", "oracle_step"]
_OUT_N = OUT.size

ORACLE_PARAMS = Layout("oracle.params", base=HEADER, delay=1, table=dynamic(2))
"""``table`` ``(n, 9)``: position [m], velocity [m/s], acceleration [m/s²] per row; ``delay``
[samples] from the run's start to the motion's."""

ORACLE_STATE = Layout("oracle.state", k=1)
"""``k``: samples since the reset."""

_P = ORACLE_PARAMS.ix
_S = ORACLE_STATE.ix
_O = OUT.ix


@jit
def oracle_reset(p, s, x0):
    s[_S.k] = 0.0


@jit
def oracle_step(p, s, x, f, out):
    k = int(s[_S.k])
    s[_S.k] = k + 1
    j = k - int(p[_P.delay])
    tab = dyn2(p, _P.table)
    n = tab.shape[0]
    now = tab[min(max(j, 0), n - 1)]
    ahead = tab[min(max(j + int(p[_P.horizon]), 0), n - 1)]
    xh = out[_O.x_hat]
    for c in range(3):
        xh[c] = x[c] + ahead[c] - now[c]
    if 0 <= j < n:
        put(out[_O.velocity], now[3:6])
        put(out[_O.acceleration], now[6:9])
    out[_O.rates] = 1.0


_ENTRIES = []


def entries():
    """``(step, reset)``: the C entry points of the oracles
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            oracle_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            oracle_reset(vec(p, n_p), vec(s, n_s), vec(x0, 3))
        _ENTRIES.extend((c_step, c_reset))
    return _ENTRIES[0], _ENTRIES[1]
