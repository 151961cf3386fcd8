"""Causal IIR filtering one sample at a time: a cascade of second-order sections.

``sos`` is ``(n_sections, 6)`` rows ``[b0, b1, b2, a0, a1, a2]`` with ``a0 = 1`` (as designed by
``scipy.signal.butter(..., output="sos")``); the state ``z`` is ``(n_sections, 2, n_channels)``,
direct form II transposed (the structure of ``scipy.signal.sosfilt``, whose ``zi`` it shares:
``z[i, :, c] == zi[i, :, c]``). ``scipy.signal.sosfilt`` costs ~20 µs per call, too much for
one sample of a 500 Hz loop; these cost a few nanoseconds per channel and section.
"""

from __future__ import annotations

from .jit import jit

__all__ = ["sos_start", "sos_step"]


@jit
def sos_start(zi, u, z):
    """``z`` ← the steady state for the constant input ``u`` (``n_channels``): ``zi`` is
    ``scipy.signal.sosfilt_zi(sos)`` ``(n_sections, 2)``, the state for a unit step."""
    for i in range(z.shape[0]):
        for j in range(2):
            for c in range(z.shape[2]):
                z[i, j, c] = zi[i, j] * u[c]


@jit
def sos_step(sos, z, u, y):
    """Filter one sample ``u`` (``n_channels``) into ``y`` (may be ``u`` itself), advancing
    ``z``."""
    for c in range(z.shape[2]):
        v = u[c]
        for i in range(sos.shape[0]):
            o = sos[i, 0] * v + z[i, 0, c]
            z[i, 0, c] = sos[i, 1] * v - sos[i, 4] * o + z[i, 1, c]
            z[i, 1, c] = sos[i, 2] * v - sos[i, 5] * o
            v = o
        y[c] = v
