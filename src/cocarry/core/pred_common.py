"""What every intention predictor of the core shares: its kinds, parameter header and output.

A predictor is a pair of float64 arrays, parameters ``p`` and state ``s`` (:mod:`.layout`),
stepped by :func:`cocarry.core.predictor.predictor_step`. Every predictor's parameter layout
starts with :data:`HEADER` (``kind`` selects the code in the dispatcher; ``horizon`` in samples,
``dt`` in s); every step writes :data:`OUT`.
"""

from __future__ import annotations

from .layout import Layout

__all__ = ["HEADER", "KIND", "OUT"]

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
