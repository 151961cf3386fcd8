"""What every intention predictor of the core shares: its kinds, parameter header and output.

A predictor is a pair of float64 arrays, parameters ``p`` and state ``s`` (:mod:`.layout`),
stepped by :func:`cocarry.core.predictor.predictor_step`. Every predictor's parameter layout
starts with :data:`HEADER` (``kind`` selects the code in the dispatcher; ``horizon`` in samples,
``dt`` in s); every step writes :data:`OUT`.
"""

from __future__ import annotations

from .jit import jit
from .layout import Layout

__all__ = ["GUARD_FIELDS", "HEADER", "KIND", "OUT", "guard_apply", "guard_reset", "guard_size"]

KIND = {"hold": 1, "cv": 2, "arx-window": 3, "arx-rls": 4, "minjerk": 5, "narx": 6,
        "human-inverse": 7, "oracle": 8, "python": 9, "direct": 10, "mix": 11}
"""Dispatcher codes (``p[HEADER.ix.kind]``, the table in :mod:`.predictor`); ``python`` calls a
Python object back."""

HEADER = Layout("predictor", kind=1, horizon=1, dt=1)
"""The first fields of every predictor's parameter array."""

OUT = Layout("predictor.out", x_hat=3, velocity=3, acceleration=3, rates=1)
"""One step's output: ``x_hat`` the predicted TCP position ``horizon`` samples ahead [m, base
frame]; ``velocity`` / ``acceleration`` the predictor's own estimate of the intended motion *now*
[m/s, m/s², base frame] and ``rates`` = 1 when it reports them (minjerk-rates, the oracles),
else 0 (then they are 0)."""


GUARD_FIELDS = dict(guard=1, guard_lam=1)
"""Parameter fields of a guarded predictor: ``guard`` 1 = on, ``guard_lam`` the per-sample
forgetting of the error sums."""


def guard_size(horizon: int) -> int:
    """Length of a guard's state block (the ``guard`` dynamic field) for ``horizon``."""
    return 8 + 6 * int(horizon)


_JUMP = 9.0
"""The model may not depart from cv by more than 3 × cv's recent RMS error."""


@jit
def guard_reset(g, x0):
    """Start a guard block ``g`` (``guard_size(H)``) at position ``x0``."""
    g[:] = 0.0
    H = (g.shape[0] - 8) // 6
    g[0] = H - 1
    for c in range(3):
        g[4 + c] = x0[c]


@jit
def guard_apply(on, lam, g, x, xh):
    """The cv fallback of a model-based predictor, after its step wrote ``xh`` (3,).

    Block ``g``: ``[newest, count, Em, Ec, x_prev (3), N, ring (H, 6)]``: the model's and cv's
    (``x + H (x − x_prev)``) predictions of the last ``H`` samples. When a prediction's target
    ``x(t)`` arrives, its squared 3-D error enters the forgotten sums ``Em ← lam Em + e_m²``,
    ``Ec ← lam Ec + e_c²``. While ``Em > Ec`` (the model's own recent error exceeds cv's) the
    output is cv's prediction; so it is before the first target has arrived (no evidence for
    the model yet) and when the model departs from cv's prediction by more than 3 × cv's recent
    RMS error ``sqrt(Ec / N)``, ``N ← lam N + 1`` (a model that diverges within one horizon,
    before its errors can arrive, is not followed). Strictly causal; the model itself is not
    touched."""
    if on == 0.0:
        return
    H = (g.shape[0] - 8) // 6
    ring = g[8:].reshape((H, 6))
    j = (int(g[0]) + 1) % H
    if g[1] >= H:
        em = 0.0
        ec = 0.0
        for c in range(3):
            dm = x[c] - ring[j, c]
            dc = x[c] - ring[j, 3 + c]
            em += dm * dm
            ec += dc * dc
        g[2] = lam * g[2] + em
        g[3] = lam * g[3] + ec
        g[7] = lam * g[7] + 1.0
    for c in range(3):
        ring[j, c] = xh[c]
        ring[j, 3 + c] = x[c] + H * (x[c] - g[4 + c])
        g[4 + c] = x[c]
    g[0] = j
    g[1] += 1.0
    jump = 0.0
    for c in range(3):
        d = xh[c] - ring[j, 3 + c]
        jump += d * d
    if g[1] <= H or g[2] > g[3] or jump > _JUMP * g[3] / g[7]:
        for c in range(3):
            xh[c] = ring[j, 3 + c]
