"""Small dense linear algebra for the estimators (3×3 to ~10×10 matrices).

Hand-written rather than ``np.linalg`` in compiled code: numba's LAPACK wrappers cost ~5 s of
compile time for ``solve``, ``inv`` and ``eigh``, and raise on a singular matrix, while these
compile in a fraction of a second and report failure with a return value (the core raises no
exceptions). LU with partial pivoting (the algorithm of LAPACK's ``dgetf2``/``dgetrs``) and the
cyclic Jacobi eigenvalue method for symmetric matrices.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import jit

__all__ = ["inverse", "lu_factor", "lu_solve", "solve", "sym_eig"]


@jit
def lu_factor(a, piv):
    """``a`` ← its LU factors in place (unit lower ``L`` below the diagonal, ``U`` on and above),
    ``piv[k]`` the row swapped with row ``k`` at step ``k``. False if a pivot is 0 or not finite
    (singular or non-finite matrix; ``a`` is then garbage)."""
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > big:
                big = abs(a[i, k])
                p = i
        piv[k] = p
        if not (big > 0.0) or not math.isfinite(big):
            return False
        if p != k:
            for j in range(n):
                t = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = t
        r = 1.0 / a[k, k]
        for i in range(k + 1, n):
            a[i, k] *= r
            m = a[i, k]
            if m != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= m * a[k, j]
    return True


@jit
def lu_solve(lu, piv, b):
    """Solve ``A x = b`` in place in ``b`` from :func:`lu_factor`'s ``lu``, ``piv``."""
    n = lu.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            t = b[k]
            b[k] = b[p]
            b[p] = t
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= lu[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= lu[i, j] * b[j]
        b[i] = acc / lu[i, i]


@jit
def _copy2(a):
    n, m = a.shape
    out = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            out[i, j] = a[i, j]
    return out


@jit
def solve(a, b, x):
    """``x`` ← ``a⁻¹ b`` (``a`` and ``b`` unchanged); False if ``a`` is singular."""
    n = a.shape[0]
    lu = _copy2(a)
    piv = np.empty(n, np.int64)
    if not lu_factor(lu, piv):
        return False
    for i in range(n):
        x[i] = b[i]
    lu_solve(lu, piv, x)
    return True


@jit
def inverse(a, out):
    """``out`` ← ``a⁻¹`` (``a`` unchanged, ``out`` may be ``a``); False if ``a`` is singular."""
    n = a.shape[0]
    lu = _copy2(a)
    piv = np.empty(n, np.int64)
    if not lu_factor(lu, piv):
        return False
    col = np.empty(n)
    for j in range(n):
        col[:] = 0.0
        col[j] = 1.0
        lu_solve(lu, piv, col)
        for i in range(n):
            out[i, j] = col[i]
    return True


@jit
def sym_eig(a, w, v):
    """Eigen-decomposition of the symmetric ``a`` (unchanged; only its upper triangle matters in
    the limit): ``a = v diag(w) vᵀ``, ``v`` orthonormal, eigenvalues in no particular order.
    Cyclic Jacobi rotations until the off-diagonal part is below rounding (at most 60 sweeps;
    a 3×3 matrix needs 3–5)."""
    n = a.shape[0]
    m = _copy2(a)
    v[:, :] = 0.0
    for i in range(n):
        v[i, i] = 1.0
    for _sweep in range(60):
        off = 0.0
        total = 0.0
        for i in range(n):
            total += m[i, i] * m[i, i]
            for j in range(i + 1, n):
                off += m[i, j] * m[i, j]
        total += 2.0 * off
        if not (off > 1e-32 * total):
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = m[p, q]
                if apq == 0.0:
                    continue
                theta = (m[q, q] - m[p, p]) / (2.0 * apq)
                if abs(theta) > 1e150:
                    t = 0.5 / theta
                else:
                    t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):          # m ← m J
                    mkp, mkq = m[k, p], m[k, q]
                    m[k, p] = c * mkp - s * mkq
                    m[k, q] = s * mkp + c * mkq
                for k in range(n):          # m ← Jᵀ m
                    mpk, mqk = m[p, k], m[q, k]
                    m[p, k] = c * mpk - s * mqk
                    m[q, k] = s * mpk + c * mqk
                for k in range(n):          # v ← v J
                    vkp, vkq = v[k, p], v[k, q]
                    v[k, p] = c * vkp - s * vkq
                    v[k, q] = s * vkp + c * vkq
    for i in range(n):
        w[i] = m[i, i]
