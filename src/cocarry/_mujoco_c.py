"""MuJoCo's C functions (and numpy's BLAS ``dgemv``) callable from numba-compiled kernels.

The shared libraries are loaded into the process with ``llvmlite.binding.load_library_permanently``
and each function is declared as a ``numba.types.ExternalFunction`` by its C symbol name, so a
kernel calling them is an ordinary ``@jit`` function that numba can cache on disk (a ctypes
function pointer could not be cached). Calling convention inside a kernel:

* ``mjModel*`` / ``mjData*`` are passed as ``int64`` addresses (``model._address``,
  ``data._address`` of the Python objects; keep the Python objects alive while a kernel uses
  them);
* every ``mjtNum*`` argument is ``array.ctypes`` of a C-contiguous float64 numpy array (inside a
  kernel: ``arr.ctypes``; a row of a 2-D C array, ``a[i]``, points at that row);
* C ``int`` arguments are int32 (pass ``np.int32(v)`` or an int the kernel casts).

``dgemv`` is numpy's own BLAS entry point (found in the loaded numpy's OpenBLAS): numpy's ``A @ x``
for small matrices is a ``cblas_dgemv`` call whose rounding (fused multiply-adds in an order
chosen by OpenBLAS's kernel for this CPU) a hand-written loop does not reproduce; calling the
same function with the arguments numpy passes reproduces ``A @ x`` bit for bit on any machine
(:func:`numpy_gemv_args` gives them; a test checks it).

Functions (C prototypes in ``mujoco/include/mujoco/mujoco.h``)::

    mj_step(m, d)                        mj_forward(m, d)
    mj_step2(m, d)                       mju_isBad(x) -> int
    mj_objectVelocity(m, d, objtype, objid, res6, flg_local)
    mj_jac(m, d, jacp, jacr, point3, body)
    mj_rne(m, d, flg_acc, result)
    mju_mat2Quat(quat4, mat9)            mju_quat2Mat(mat9, quat4)
    mju_mulQuat(res4, a4, b4)
    dgemv(order, trans, M, N, alpha, A, lda, X, incX, beta, Y, incY)   (CBLAS, 64-bit ints)
    ddot(N, X, incX, Y, incY)

A caveat: MuJoCo reports fatal errors through ``mju_error``, which the Python bindings turn into a
C++ exception; inside a numba kernel that exception cannot be caught (the process aborts). The
kernels only call functions that do not raise for valid pointers (warnings, e.g. a diverged
simulation, are handled by MuJoCo itself without ``mju_error``).
"""

from __future__ import annotations

import ctypes
import glob
import os

import llvmlite.binding as llvm
import mujoco
import numpy as np
from numba import types

from .errors import CocarryError

__all__ = ["CBLAS_COL_MAJOR", "CBLAS_NO_TRANS", "CBLAS_ROW_MAJOR", "CBLAS_TRANS", "dgemv",
           "mj_forward", "mj_jac", "mj_objectVelocity", "mj_rne", "mj_step", "mj_step2",
           "mju_isBad", "mju_mat2Quat", "mju_quat2Mat", "numpy_gemv_args", "time_view",
           "disableflags_view"]

CBLAS_ROW_MAJOR, CBLAS_COL_MAJOR = 101, 102
CBLAS_NO_TRANS, CBLAS_TRANS = 111, 112


def _mujoco_library() -> str:
    pkg = os.path.dirname(mujoco.__file__)
    libs = sorted(glob.glob(os.path.join(pkg, "libmujoco.so*")))
    if not libs:
        raise CocarryError(f"no libmujoco.so* in {pkg} (needed by the compiled simulation)")
    return libs[-1]


def _numpy_blas() -> tuple[str, str]:
    """Path of the BLAS library numpy uses and its dgemv symbol: the wheel's bundled library
    (``numpy.libs``) first, else a BLAS library mapped into the process (/proc/self/maps)."""
    import numpy.linalg  # noqa: F401  (makes sure numpy's BLAS is loaded)

    names = ("scipy_cblas_dgemv64_", "cblas_dgemv64_", "cblas_dgemv")
    npdir = os.path.dirname(os.path.dirname(np.__file__))
    paths = sorted(glob.glob(os.path.join(npdir, "numpy.libs", "*blas*.so*")))
    try:
        with open("/proc/self/maps") as fh:
            for line in fh:
                p = line.split()[-1]
                if "blas" in os.path.basename(p).lower() and p not in paths:
                    paths.append(p)
    except OSError:
        pass
    for p in paths:
        try:
            lib = ctypes.CDLL(p)
        except OSError:
            continue
        for nm in names:
            if hasattr(lib, nm):
                return p, nm
    raise CocarryError("could not find numpy's BLAS library (cblas_dgemv) for the compiled "
                       "simulation")


llvm.load_library_permanently(_mujoco_library())
_BLAS_PATH, _DGEMV = _numpy_blas()
llvm.load_library_permanently(_BLAS_PATH)
# 64-bit-integer CBLAS (numpy's scipy-openblas64) vs the LP64 one
_BLASINT = types.int64 if "64" in _DGEMV else types.int32

# cached kernels refer to these symbols by name and to MuJoCo's structs: another numpy build or
# MuJoCo version must not load them (cocarry.core.jit adds this key to the cache stamp)
JIT_CACHE_KEY = f"mujoco {mujoco.__version__}, numpy {np.__version__}, {_BLAS_PATH}:{_DGEMV}"

_p, _i, _c = types.intp, types.int32, types.voidptr
mj_step = types.ExternalFunction("mj_step", types.void(_p, _p))
mj_forward = types.ExternalFunction("mj_forward", types.void(_p, _p))
mj_step2 = types.ExternalFunction("mj_step2", types.void(_p, _p))
mju_isBad = types.ExternalFunction("mju_isBad", types.int32(types.float64))
mj_objectVelocity = types.ExternalFunction("mj_objectVelocity",
                                           types.void(_p, _p, _i, _i, _c, _i))
mj_jac = types.ExternalFunction("mj_jac", types.void(_p, _p, _c, _c, _c, _i))
mj_rne = types.ExternalFunction("mj_rne", types.void(_p, _p, _i, _c))
mju_mat2Quat = types.ExternalFunction("mju_mat2Quat", types.void(_c, _c))
mju_quat2Mat = types.ExternalFunction("mju_quat2Mat", types.void(_c, _c))
mju_mulQuat = types.ExternalFunction("mju_mulQuat", types.void(_c, _c, _c))
_b = _BLASINT
dgemv = types.ExternalFunction(_DGEMV, types.void(_i, _i, _b, _b, types.float64, _c, _b, _c, _b,
                                                  types.float64, _c, _b))
# numpy's ``a @ b`` of two contiguous float64 vectors is this BLAS's ddot (same library)
ddot = types.ExternalFunction(_DGEMV.replace("dgemv", "ddot"),
                              types.float64(_b, _c, _b, _c, _b))


def numpy_gemv_args(a: np.ndarray) -> tuple[int, int, int, int, int]:
    """``(order, trans, M, N, lda)`` of the ``cblas_dgemv`` call numpy's ``a @ x`` makes for a
    2-D float64 ``a`` of shape ``(m, n)`` (C-contiguous, or the transpose of a C array with rows
    of stride ``lda``) and a contiguous vector ``x``; mirrors ``DOUBLE_gemv`` in numpy's
    ``umath/matmul.c.src``. Raises :class:`CocarryError` for other layouts."""
    m, n = a.shape
    s_m, s_n = a.strides
    sz = a.itemsize
    if s_n == sz and s_m % sz == 0 and s_m // sz >= n:      # C layout: column-major of a^T
        return CBLAS_COL_MAJOR, CBLAS_TRANS, n, m, s_m // sz
    if s_m == sz and s_n % sz == 0 and s_n // sz >= m:      # transposed C layout
        return CBLAS_ROW_MAJOR, CBLAS_TRANS, n, m, s_n // sz
    raise CocarryError(f"numpy_gemv_args: layout with strides {a.strides} is not a BLAS one")


def _field_view(addr: int, set_value, get_value, dtype, probes, what: str) -> np.ndarray:
    """A ``(1,)`` array of ``dtype`` aliasing a field of the C struct at ``addr``: the first
    position whose bytes equal each of ``probes`` after ``set_value(probe)``, scanned in small
    chunks from the start of the struct (so no read goes far past the field), then verified by
    writing through the view. The field's value is restored."""
    saved = get_value()
    item = np.dtype(dtype).itemsize
    chunk = 512
    offset = None
    try:
        off = 0
        while offset is None and off < 1 << 22:
            match = None
            for probe in probes:
                set_value(probe)
                buf = np.frombuffer((ctypes.c_char * chunk).from_address(addr + off), dtype=dtype)
                hit = buf == probe
                match = hit if match is None else match & hit
            idx = np.flatnonzero(match)
            if idx.size:
                offset = off + item * int(idx[0])
            off += chunk
        if offset is None:
            raise CocarryError(f"{what}: field not found in the MuJoCo struct")
        ct = ctypes.c_double if np.dtype(dtype) == np.float64 else ctypes.c_int32
        view = np.ctypeslib.as_array((ct * 1).from_address(addr + offset))
        view[0] = probes[0]
        if get_value() != probes[0]:
            raise CocarryError(f"{what}: field offset check failed")
    finally:
        set_value(saved)
    return view


def time_view(data: mujoco.MjData) -> np.ndarray:
    """A ``(1,)`` float64 array aliasing ``data.time`` (the ``mjData.time`` field)."""
    def set_t(v):
        data.time = v

    return _field_view(data._address, set_t, lambda: data.time, np.float64,
                       (1234.5678901234567, -8765.4321098765432), "time_view")


def disableflags_view(model: mujoco.MjModel) -> np.ndarray:
    """A ``(1,)`` int32 array aliasing ``model.opt.disableflags``."""
    def set_f(v):
        model.opt.disableflags = int(v)

    return _field_view(model._address, set_f, lambda: model.opt.disableflags, np.int32,
                       (0x15A5A5A5, 0x0A5A5A5A, 0x1234567), "disableflags_view")
