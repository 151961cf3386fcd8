"""Small dense linear algebra written out as loops.

Why hand-written: in compiled code numba's ``@`` on float arrays calls BLAS, whose call overhead
(0.2–1 µs) is 10–100 times the arithmetic for the 3-vectors and 3x3 matrices of one control
cycle; these loops cost nanoseconds. Results equal numpy's to rounding (tested).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import jit

__all__ = ["cross3", "dot", "eigh_sym", "eye3", "lstsq", "mm", "mtv", "mv", "norm", "quad",
           "svd_jacobi"]


@jit
def dot(a, b):
    """``a · b`` of two vectors of equal length."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@jit
def norm(a):
    """Euclidean norm of a vector."""
    return math.sqrt(dot(a, a))


@jit
def mv(A, x):
    """``A @ x`` for a 2-D ``A`` (r, c) and a vector ``x`` (c,)."""
    r, c = A.shape
    out = np.empty(r)
    for i in range(r):
        s = 0.0
        for j in range(c):
            s += A[i, j] * x[j]
        out[i] = s
    return out


@jit
def mtv(A, x):
    """``A.T @ x`` for a 2-D ``A`` (r, c) and a vector ``x`` (r,)."""
    r, c = A.shape
    out = np.zeros(c)
    for i in range(r):
        xi = x[i]
        for j in range(c):
            out[j] += A[i, j] * xi
    return out


@jit
def mm(A, B):
    """``A @ B`` for 2-D arrays."""
    r, k = A.shape
    c = B.shape[1]
    out = np.zeros((r, c))
    for i in range(r):
        for m in range(k):
            a = A[i, m]
            for j in range(c):
                out[i, j] += a * B[m, j]
    return out


@jit
def quad(K, x):
    """``x · (K x)``."""
    n = x.shape[0]
    s = 0.0
    for i in range(n):
        t = 0.0
        for j in range(n):
            t += K[i, j] * x[j]
        s += x[i] * t
    return s


@jit
def cross3(a, b):
    """``a × b`` of two 3-vectors."""
    out = np.empty(3)
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


@jit
def eye3():
    """The 3x3 identity."""
    out = np.zeros((3, 3))
    out[0, 0] = out[1, 1] = out[2, 2] = 1.0
    return out


# Jacobi methods for the small matrices of one cycle (3x3, 6x6). Hand-written because numba's
# np.linalg.lstsq / eigh wrap LAPACK through several kernels each, which costs seconds of
# compile time in every compiled entry point that reaches them, for a fallback path that runs
# rarely (a singular midpoint system, an exactly singular IK step, a non-diagonal passive
# damping projection). Jacobi rotations are accurate to rounding for such sizes.

@jit
def eigh_sym(A):
    """Eigenvalues (ascending) and eigenvectors (columns) of a symmetric matrix (cyclic
    Jacobi; ``A`` is not modified)."""
    n = A.shape[0]
    a = A.copy()
    V = np.zeros((n, n))
    for i in range(n):
        V[i, i] = 1.0
    for _sweep in range(60):
        off = 0.0
        for i in range(n):
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        scale = 0.0
        for i in range(n):
            scale += a[i, i] * a[i, i]
        if off <= 1e-32 * max(scale, 1e-300):
            break
        for p in range(n):
            for q in range(p + 1, n):
                if a[p, q] == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * a[p, q])
                t = (1.0 if theta >= 0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp, akq = a[k, p], a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(n):
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
    w = np.empty(n)
    for i in range(n):
        w[i] = a[i, i]
    order = np.argsort(w)
    return w[order], V[:, order].copy()


@jit
def svd_jacobi(A):
    """``U (m, n), s (n,), V (n, n)`` with ``A = U diag(s) V^T`` for ``m >= n`` (one-sided
    Jacobi, Hestenes; singular values not sorted)."""
    m, n = A.shape
    U = A.copy()
    V = np.zeros((n, n))
    for i in range(n):
        V[i, i] = 1.0
    for _sweep in range(60):
        rotated = False
        for p in range(n):
            for q in range(p + 1, n):
                alpha = beta = gamma = 0.0
                for k in range(m):
                    alpha += U[k, p] * U[k, p]
                    beta += U[k, q] * U[k, q]
                    gamma += U[k, p] * U[k, q]
                if abs(gamma) <= 1e-15 * math.sqrt(alpha * beta) or gamma == 0.0:
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for k in range(m):
                    ukp, ukq = U[k, p], U[k, q]
                    U[k, p] = c * ukp - s * ukq
                    U[k, q] = s * ukp + c * ukq
                for k in range(n):
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p] = c * vkp - s * vkq
                    V[k, q] = s * vkp + c * vkq
        if not rotated:
            break
    sv = np.empty(n)
    for j in range(n):
        acc = 0.0
        for k in range(m):
            acc += U[k, j] * U[k, j]
        sv[j] = math.sqrt(acc)
        if sv[j] > 0.0:
            for k in range(m):
                U[k, j] /= sv[j]
    return U, sv, V


@jit
def lstsq(A, b, rcond):
    """Minimum-norm least-squares solution of ``A x = b`` (square or tall ``A``), dropping
    singular values below ``rcond`` times the largest (as ``np.linalg.lstsq``)."""
    U, sv, V = svd_jacobi(A)
    n = sv.shape[0]
    cut = rcond * sv.max()
    x = np.zeros(n)
    for j in range(n):
        if sv[j] > cut:
            c = 0.0
            for k in range(U.shape[0]):
                c += U[k, j] * b[k]
            c /= sv[j]
            for i in range(n):
                x[i] += V[i, j] * c
    return x
