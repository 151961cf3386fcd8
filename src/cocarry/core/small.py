"""Small dense linear algebra written out as loops (3-vectors to ~10x10 matrices).

Why hand-written: in compiled code numba's ``@`` on float arrays calls BLAS, whose call overhead
(0.2–1 µs) is 10–100 times the arithmetic for the 3-vectors and 3x3 matrices of one control
cycle, and numba's LAPACK wrappers (``solve``, ``inv``, ``eigh``, ``lstsq``) cost seconds of
compile time each in every compiled entry point that reaches them and raise on a singular
matrix, while these compile in a fraction of a second and report failure with a return value
(the core raises no exceptions). ``put`` / ``fill`` replace slice assignments, whose
broadcasting checks numba compiles anew at every use. LU with partial pivoting (the algorithm
of LAPACK's ``dgetf2``/``dgetrs``), the cyclic Jacobi eigenvalue method for symmetric matrices,
one-sided Jacobi (Hestenes) SVD for least squares. Results equal numpy's to rounding (tested).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import jit

__all__ = ["cross3", "dot", "eye3", "fill", "inverse", "lstsq", "lu_factor", "lu_solve", "mm",
           "mtv", "mv", "norm", "put", "quad", "solve", "svd_jacobi", "sym_eig"]


@jit
def put(dst, src):
    """``dst[i] = src[i]`` for every ``i`` of the 1-D ``src`` (``dst`` at least as long)."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@jit
def fill(dst, value):
    """``dst[i] = value`` for every ``i`` of the 1-D ``dst``."""
    for i in range(dst.shape[0]):
        dst[i] = value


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
