"""The naive baselines every predictor must beat: ``hold`` and ``cv`` (constant velocity).

``hold``: ``x̂(t + H | t) = x(t)``. ``cv``: ``x̂(t + H | t) = x(t) + H · (x(t) − x(t − w)) / w``,
the velocity from a ``window``-sample difference (``w = 1``: the last step; larger windows average
sensor noise). The history is a ring of the last ``w + 1`` positions.
"""

from __future__ import annotations

from .entry import PRED_RESET, PRED_STEP, centry, vec
from .jit import jit
from .layout import Layout, dyn2, dynamic
from .pred_common import HEADER, OUT

__all__ = ["CV_PARAMS", "CV_STATE", "HOLD_PARAMS", "HOLD_STATE", "cv_reset", "cv_step",
           "hold_step"]
_OUT_N = OUT.size

HOLD_PARAMS = Layout("hold.params", base=HEADER)
HOLD_STATE = Layout("hold.state", unused=1)

CV_PARAMS = Layout("cv.params", base=HEADER, window=1)
CV_STATE = Layout("cv.state", newest=1, hist=dynamic(2))
"""``hist`` ``(window + 1, 3)``: a ring of positions, ``newest`` the row of the last one."""

_P = CV_PARAMS.ix
_S = CV_STATE.ix
_O = OUT.ix


@jit
def hold_step(p, s, x, f, out):
    out[_O.x_hat] = x


@jit
def cv_reset(p, s, x0):
    hist = dyn2(s, _S.hist)
    for k in range(hist.shape[0]):
        hist[k] = x0
    s[_S.newest] = hist.shape[0] - 1


@jit
def cv_step(p, s, x, f, out):
    hist = dyn2(s, _S.hist)
    n = hist.shape[0]
    i = (int(s[_S.newest]) + 1) % n
    hist[i] = x
    s[_S.newest] = i
    w = int(p[_P.window])
    old = hist[(i - w) % n]
    h = p[_P.horizon]
    xh = out[_O.x_hat]
    for c in range(3):
        xh[c] = x[c] + h * (x[c] - old[c]) / w


_ENTRIES_HOLD = []


def hold_entries():
    """``(step, reset)``: the C entry points of hold
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES_HOLD:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            hold_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            pass
        _ENTRIES_HOLD.extend((c_step, c_reset))
    return _ENTRIES_HOLD[0], _ENTRIES_HOLD[1]


_ENTRIES_CV = []


def cv_entries():
    """``(step, reset)``: the C entry points of cv
    (:mod:`cocarry.core.entry`), compiled or loaded from the disk cache on first use."""
    if not _ENTRIES_CV:
        @centry(PRED_STEP)
        def c_step(p, n_p, s, n_s, x, f, out):
            cv_step(vec(p, n_p), vec(s, n_s), vec(x, 3), vec(f, 3), vec(out, _OUT_N))

        @centry(PRED_RESET)
        def c_reset(p, n_p, s, n_s, x0):
            cv_reset(vec(p, n_p), vec(s, n_s), vec(x0, 3))
        _ENTRIES_CV.extend((c_step, c_reset))
    return _ENTRIES_CV[0], _ENTRIES_CV[1]
