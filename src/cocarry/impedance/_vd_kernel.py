"""Compiled step of the ``variable-damping`` impedance law, for the numba driver.

Mirrors, and must stay equal to, the Python reference
:meth:`cocarry.impedance.variable_damping.VariableDamping.step`
(``src/cocarry/impedance/variable_damping.py``: the plain-float path — the second-order-section
low pass in direct form II transposed, initialised with ``scipy.signal.sosfilt_zi`` times the
first sample, the backward-difference differentiator, the user intent ``p = v a``, eq. 3.31 with
``_expit`` and the stiffness ``k = max(d, 0)^2 / 4m`` of eq. 3.35), including the input check of
``check_xf_step``. The Python class is the reference; the replay test
``tests/impedance/test_vd_kernel.py`` drives both with the same inputs and asserts bit-identical
outputs at every step (the same float operations in the same order; ``math.exp`` is libm's
``exp`` in both).

Layout (all arrays C-contiguous; built by :func:`pack_vd`)::

    vpar   float64 (13,)  constants: [dt, b_ub, b_lb, b_c, k_p (3), k_n (3), mass (3)]
    sos    float64 (n_sections, 6)  the Butterworth sections [b0, b1, b2, a0, a1, a2]
    zi     float64 (n_sections, 2)  sosfilt_zi(sos): filter state per unit constant input
    vstate float64 (7,)   [started (0/1), last filtered x (3), last velocity (3)]
    zf     float64 (n_sections, 2, 3)   filter state per section, delay, axis

:func:`vd_reset` is ``estimator.reset()`` on the packed arrays. Outputs of :func:`vd_step`
go to ``out`` float64 (4, 3): rows mass, damping, stiffness, intent (``ẋẍ``) per axis.
Status codes: 0 ok; 1 ``x`` or ``f`` not finite (the Python step raises
:class:`~cocarry.errors.CocarryError`): state unchanged, ``out`` not written.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal

from ..core.jit import jit
from ..errors import CocarryError
from .variable_damping import VariableDamping

__all__ = ["pack_vd", "vd_reset", "vd_step", "warm_up"]


def pack_vd(estimator):
    """Arrays ``(vpar, sos, zi, vstate, zf)`` (layout in the module docstring) holding a
    :class:`VariableDamping`'s constants and state; normally called right after
    ``estimator.reset()``, but any state of its ``step`` is packed exactly. Raises
    :class:`CocarryError` for any other estimator."""
    if type(estimator) is not VariableDamping:
        raise CocarryError(f"pack_vd: the compiled step supports VariableDamping "
                           f"(variable-damping) only, got {type(estimator).__name__}")
    k_p, k_n = estimator._k_f
    vpar = np.array([estimator.dt, estimator.b_ub, estimator.b_lb, estimator.b_c, *k_p, *k_n,
                     *np.asarray(estimator.mass, float).tolist()], np.float64)
    sos = np.ascontiguousarray(estimator._sos, dtype=np.float64).copy()
    zi = np.ascontiguousarray(signal.sosfilt_zi(estimator._sos), dtype=np.float64)
    ns = sos.shape[0]
    vstate = np.zeros(7)
    zf = np.zeros((ns, 2, 3))
    if estimator._fast is not None:
        state, x_prev, v_prev, sos_list = estimator._fast
        if not np.array_equal(np.array(sos_list), sos):
            raise CocarryError("pack_vd: the estimator's running filter differs from its sos")
        vstate[0] = 1.0
        vstate[1:4] = x_prev
        vstate[4:7] = v_prev
        zf[:] = np.array(state, float)
    return vpar, sos, zi, vstate, zf


@jit
def _expit(u):
    """``variable_damping._expit``: logistic 1 / (1 + exp(-u)) without overflow."""
    if u >= 0:
        return 1.0 / (1.0 + math.exp(-u))
    e = math.exp(u)
    return e / (1.0 + e)


@jit
def vd_step(vpar, sos, zi, vstate, zf, x, f, out):
    """One sample of ``VariableDamping.step(x, f)`` (the force is only checked): writes mass,
    damping, stiffness and intent into ``out`` (4, 3); returns the status code."""
    # check_xf_step: one left-to-right float sum of x and f
    if not math.isfinite(x[0] + x[1] + x[2] + f[0] + f[1] + f[2]):
        return 1
    ns = sos.shape[0]
    if vstate[0] == 0.0:
        for s in range(ns):
            for j in range(2):
                for c in range(3):
                    zf[s, j, c] = zi[s, j] * x[c]
        for c in range(3):
            vstate[1 + c] = x[c]
            vstate[4 + c] = 0.0
        vstate[0] = 1.0
    dt, b_ub, b_lb, b_c = vpar[0], vpar[1], vpar[2], vpar[3]
    for c in range(3):
        y = x[c]
        for s in range(ns):                 # direct form II transposed
            b0, b1, b2, a1, a2 = sos[s, 0], sos[s, 1], sos[s, 2], sos[s, 4], sos[s, 5]
            o = b0 * y + zf[s, 0, c]
            zf[s, 0, c] = b1 * y - a1 * o + zf[s, 1, c]
            zf[s, 1, c] = b2 * y - a2 * o
            y = o
        v = (y - vstate[1 + c]) / dt
        p = v * (v - vstate[4 + c]) / dt
        vstate[1 + c] = y
        vstate[4 + c] = v
        out[3, c] = p
        if p >= 0:
            b = -b_lb + 2.0 * b_lb * _expit(vpar[4 + c] * p) + b_c
        else:
            b = b_ub - 2.0 * b_ub * _expit(vpar[7 + c] * p) + b_c
        m = vpar[10 + c]
        out[0, c] = m
        out[1, c] = b
        out[2, c] = b * b / (4.0 * m) if b > 0 else 0.0
    return 0


@jit
def vd_reset(vstate, zf):
    """``VariableDamping.reset()`` on packed arrays: the next sample starts the filter."""
    vstate[:] = 0.0
    zf[:, :, :] = 0.0


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`vd_step` and :func:`vd_reset` outside a
    timed loop."""
    st = pack_vd(VariableDamping())
    out = np.empty((4, 3))
    vd_step(*st, np.zeros(3), np.zeros(3), out)
    vd_reset(st[3], st[4])
