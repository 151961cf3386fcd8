"""MuJoCo's C functions, callable from the core's compiled code (and from plain Python).

The stages of the core that touch the physics (the simulated robot, the simulated human) call
MuJoCo's own C library on the ``mjModel``/``mjData`` of the Python bindings. The library is loaded
into the process with ``llvmlite.binding.load_library_permanently`` and each function is declared
as a ``numba.types.ExternalFunction`` by its C symbol name, so code calling them is an ordinary
``@jit`` function that numba can cache on disk (a ctypes function pointer could not be cached).
With ``NUMBA_DISABLE_JIT=1`` (the core run as plain Python, for reading and debugging) the same
names are ctypes functions of the same library, called with the same arguments.

Calling convention:

* ``mjModel*`` / ``mjData*`` are passed as ``int64`` addresses (``model._address``,
  ``data._address`` of the Python objects; keep the Python objects alive while code uses them);
* every ``mjtNum*`` argument is ``array.ctypes`` of a C-contiguous float64 numpy array (a row of a
  2-D C array, ``a[i]``, points at that row);
* C ``int`` arguments are int32 (pass ``np.int32(v)``).

Functions (C prototypes in ``mujoco/include/mujoco/mujoco.h``)::

    mj_step(m, d)                        mj_forward(m, d)
    mj_step2(m, d)                       mju_isBad(x) -> int
    mj_objectVelocity(m, d, objtype, objid, res6, flg_local)
    mj_jac(m, d, jacp, jacr, point3, body)
    mj_rne(m, d, flg_acc, result)
    mj_kinematics(m, d)    mj_comPos(m, d)    mj_crb(m, d)
    mj_fullM(m, d, dst)                  (dense joint-space inertia after mj_crb)
    mju_mat2Quat(quat4, mat9)            mju_quat2Mat(mat9, quat4)

A caveat: MuJoCo reports fatal errors through ``mju_error``, which the Python bindings turn into a
C++ exception; inside compiled code that exception cannot be caught (the process aborts). The core
only calls functions that do not raise for valid pointers (warnings, e.g. a diverged simulation,
are handled by MuJoCo itself without ``mju_error``).
"""

from __future__ import annotations

import ctypes
import glob
import os

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from numba import types

__all__ = ["disableflags_view", "mj_comPos", "mj_crb", "mj_forward", "mj_fullM", "mj_jac",
           "mj_kinematics", "mj_objectVelocity", "mj_rne", "mj_step", "mj_step2", "mju_isBad",
           "mju_mat2Quat", "mju_quat2Mat", "time_view"]


def _mujoco_library() -> str:
    pkg = os.path.dirname(mujoco.__file__)
    libs = sorted(glob.glob(os.path.join(pkg, "libmujoco.so*")))
    if not libs:
        raise OSError(f"no libmujoco.so* in {pkg} (needed by the simulation core)")
    return libs[-1]


llvm.load_library_permanently(_mujoco_library())
# cached kernels refer to these symbols by name and to MuJoCo's structs: another numpy build or
# MuJoCo version must not load them (cocarry.core.jit adds this key to the cache stamp)
JIT_CACHE_KEY = f"mujoco {mujoco.__version__}, numpy {np.__version__}"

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
mj_fullM = types.ExternalFunction("mj_fullM", types.void(_p, _p, _c))
mj_kinematics = types.ExternalFunction("mj_kinematics", types.void(_p, _p))
mj_comPos = types.ExternalFunction("mj_comPos", types.void(_p, _p))
mj_crb = types.ExternalFunction("mj_crb", types.void(_p, _p))

if numba.config.DISABLE_JIT:
    # plain Python: the same functions through ctypes (numpy's ``arr.ctypes`` and int
    # addresses are valid ctypes arguments)
    _lib = ctypes.CDLL(_mujoco_library())
    _P, _I, _C, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_double

    def _fn(name, restype, *argtypes):
        f = getattr(_lib, name)
        f.restype, f.argtypes = restype, list(argtypes)
        return f

    mj_step = _fn("mj_step", None, _P, _P)
    mj_forward = _fn("mj_forward", None, _P, _P)
    mj_step2 = _fn("mj_step2", None, _P, _P)
    mju_isBad = _fn("mju_isBad", ctypes.c_int, _D)
    mj_objectVelocity = _fn("mj_objectVelocity", None, _P, _P, _I, _I, _C, _I)
    mj_jac = _fn("mj_jac", None, _P, _P, _C, _C, _C, _I)
    mj_rne = _fn("mj_rne", None, _P, _P, _I, _C)
    mju_mat2Quat = _fn("mju_mat2Quat", None, _C, _C)
    mju_quat2Mat = _fn("mju_quat2Mat", None, _C, _C)
    mj_fullM = _fn("mj_fullM", None, _P, _P, _C)
    mj_kinematics = _fn("mj_kinematics", None, _P, _P)
    mj_comPos = _fn("mj_comPos", None, _P, _P)
    mj_crb = _fn("mj_crb", None, _P, _P)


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
            raise OSError(f"{what}: field not found in the MuJoCo struct")
        ct = ctypes.c_double if np.dtype(dtype) == np.float64 else ctypes.c_int32
        view = np.ctypeslib.as_array((ct * 1).from_address(addr + offset))
        view[0] = probes[0]
        if get_value() != probes[0]:
            raise OSError(f"{what}: field offset check failed")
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
