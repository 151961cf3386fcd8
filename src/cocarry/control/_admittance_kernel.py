"""Compiled (numba) admittance step as the pipeline uses it: hand-over + controller step.

Mirrors, operation for operation (the Python code is the reference):

* ``Pipeline._update_impedance`` (``src/cocarry/system/pipeline.py``): the estimate's per-axis
  damping / stiffness / mass are sent to the controller only when they moved by more than
  0.25 N s/m (damping), 1 % (stiffness: ``0.01 (1 + max|k|)``, mass: ``0.01 max|m|``); the
  stiffness and mass only with the pipeline's ``use_stiffness`` / ``use_mass`` flags;
* ``AdmittanceController.set_parameters`` (diagonal path) and ``AdmittanceController.step``
  (``src/cocarry/control/admittance.py``): input checks and ``_hold``, the requested -> used
  parameter hand-over with the ``pending`` set, ``SafetyLimits.reach_force`` /
  ``singular_damping_gain`` (``control/safety.py``), ``_trial`` (the existing compiled
  :func:`cocarry.control._kernels.midpoint_velocities`), the energy tank ``_exchange`` /
  ``EnergyTank.can_pay`` / passive fallback with ``passive_projection`` / ``EnergyTank.update``
  (``control/tank.py``), the implicit-midpoint integration, ``SafetyLimits.limit_translation``
  / ``limit_rotation`` with the desired-velocity corrections, the non-finite checks and the
  tank restore.

Kept equal by ``tests/control/test_admittance_kernel.py``: inputs recorded from a
``thesis_ch6`` run and synthetic sequences (tank fallback, speed / acceleration / workspace /
reach limits, reach force, singular damping, input faults) are replayed through the Python
controller (+ ``Pipeline._update_impedance``) and this kernel side by side; every output and
the whole state are compared bit for bit at every step.

Bit-exactness notes (why some arithmetic looks odd):

* Python's ``x ** 2`` on floats is libm ``pow(x, 2.0)``, which differs from ``x * x`` in the
  last bit for ~0.1 % of inputs; the kernel calls ``math.pow`` with an exponent read from
  ``cfg`` at run time (a literal 2.0 would be folded into ``x * x`` by LLVM).
* ``quat_mul`` is MuJoCo's ``mju_mulQuat`` (libmujoco 4.0.1 associates the sums differently
  from the textbook formula): :func:`_mj_mulquat` calls that C function itself.
* ``x @ M @ x`` (the tank's energy terms for changed mass / stiffness) is numpy -> BLAS:
  ``x @ M`` is exact for diagonal ``M`` and the 3-element ``ddot`` is numpy's own BLAS
  function (fused multiply-adds on this machine's OpenBLAS), called by :func:`_blas_quad`.

Array layout (all float64 C-contiguous unless noted), built by :func:`pack_admittance`:

* ``cfg`` (``N_CFG``,): constants, indices ``C_*`` below (``C_HAS_*`` flags 1.0 / 0.0 mean a
  ``None`` in Python).
* ``state`` (``N_STATE``,): ``S_DP`` dp (3), ``S_DV`` dv (3), ``S_QCD`` q_cd (4), ``S_DW`` dw
  (3), ``S_PC`` p_c (3), ``S_QC`` q_c (4), ``S_VC`` v_c (3), ``S_WC`` w_c (3), ``S_PDP``
  previous p_d (3), ``S_QDP`` previous q_d (4), ``S_T`` t, ``S_LEVEL`` tank level.
* ``istate`` int64 (``N_ISTATE``,): ``I_HAS_PC``, ``I_HAS_QC``, ``I_HAS_PDP``, ``I_HAS_QDP``
  (0 = ``None`` in Python), ``I_PENDING + k`` (k in parameter order ``PARAMS``),
  ``I_PASSIVE``, ``I_NFALL`` (tank.n_fallback), ``I_NFAULTS``, ``I_NSTEPS``, ``I_FAULT``
  (fault code of the last step), ``I_LAST_FAULT``, ``I_ACTIVE`` (limits.active as bits
  ``A_*``).
* ``req``, ``used`` (6, 3): requested / used parameter diagonals, rows in ``PARAMS`` order
  (mass, damping, stiffness, rot_mass, rot_damping, rot_stiffness).
* ``sent`` (3, 3): the pipeline's last sent diagonals (``Pipeline._sent_f``), rows
  ``P_MASS, P_DAMPING, P_STIFFNESS`` (= 0, 1, 2).
* ``mats`` (6, 3, 3): scratch, the parameter matrices of the step (off-diagonals stay 0).

Step outputs ``out`` (``N_OUT``,): ``O_PC`` p_c (3), ``O_QC`` q_c (4), ``O_MASS`` /
``O_DAMPING`` / ``O_STIFFNESS`` used diagonals (3 each, what ``CycleOutput.mass`` / ``damping``
/ ``stiffness`` log), ``O_TANK`` tank level (nan without tank), ``O_SPEED_LIMITED`` (1.0 when
``limits.active`` has "speed" or "acceleration"), ``O_VC`` ctrl.v_c (3), ``O_WC`` ctrl.w_c
(3), ``O_ACTIVE`` limits.active bits (as a float).

Return codes of :func:`admittance_step` (and ``istate[I_FAULT]``): 0 = ok; ``F_*`` > 0 = the
controller held its last command with that ``ctrl.fault`` (text: :func:`fault_text`; the
pipeline's message is ``"admittance fault: " + fault_text(code, ...)``); < 0 = the Python code
raises at that point (the state is then the Python objects' state at the raise, except that for
``E_BAD_*`` nothing is changed, while ``set_parameters`` may have taken the parameters before
the bad one; so for these a driver can ``unpack_admittance`` and call
``Pipeline._update_impedance`` for Python's exact exception): ``-F_*`` ("step: <fault> before
any valid command (nothing to hold)", CocarryError), ``E_BAD_DAMPING`` / ``E_BAD_STIFFNESS`` /
``E_BAD_MASS`` (``set_parameters`` rejects the estimate, CocarryError), ``E_ARITH`` (a Python
float operation raises: ``x ** 2`` overflow or ``math.sin(inf)`` on absurd values). ``out`` is
written only for codes >= 0. Codes: 1 "non-finite wrench", 2 "wrench out of range (|f| <
{max_force:g} N, |tau| < {max_torque:g} N m)", 3 "non-finite desired position", 4 "invalid
desired quaternion", 5 "non-finite admittance state (numerical fault)", 6 "non-finite command
(numerical fault)"; -1 .. -6 the same fault before any valid command; -11 / -12 / -13 bad
damping / stiffness / mass estimate; -20 arithmetic error.

Driver recipe (one ``Pipeline.step``): after ``pipeline.reset(state)``, ``arrs =
pack_admittance(pipeline.ctrl, pipeline)`` (it raises CocarryError for an unsupported
configuration: use the Python loop then); each cycle, with the filtered ``f``, ``tau``, the
cycle's ``p_d``, ``pipeline.q_d`` and the estimate (``has_estimate = est is not None``; pass
zeros for a ``None`` stiffness / mass the flags do not use; a ``None`` damping, or one the
flags need, is a TypeError in Python), ``code = admittance_step(*arrs, f, tau, p_d, q_d,
d, k, m, has_estimate, np.inf, out)``; ``code > 0`` gives ``fault = fault or "admittance
fault: " + fault_text(code, cfg[C_MAX_F], cfg[C_MAX_T])``; ``code < 0``: raise.
"""

from __future__ import annotations

import math

import numpy as np

from .._mujoco_c import ddot, mju_mulQuat
from ..core.jit import jit
from ..errors import CocarryError
from ._kernels import midpoint_velocities

__all__ = ["PARAMS", "admittance_step", "fault_code", "fault_text", "pack_admittance",
           "unpack_admittance", "warm_up"]

PARAMS = ("mass", "damping", "stiffness", "rot_mass", "rot_damping", "rot_stiffness")
P_MASS, P_DAMPING, P_STIFFNESS, P_ROT_MASS, P_ROT_DAMPING, P_ROT_STIFFNESS = range(6)

# --- cfg indices ----------------------------------------------------------------------------
C_DT, C_MAX_F, C_MAX_T, C_TWO = 0, 1, 2, 3
C_HAS_TANK, C_T_MIN, C_T_MAX, C_T_ENABLE, C_FILL, C_PASS_D, C_PASS_RD = 4, 5, 6, 7, 8, 9, 10
C_HAS_LIM = 11
C_HAS_VMAX, C_VMAX, C_HAS_WMAX, C_WMAX = 12, 13, 14, 15
C_HAS_AMAX, C_AMAX, C_HAS_AWMAX, C_AWMAX = 16, 17, 18, 19
C_HAS_WS, C_WS_MIN, C_WS_MAX = 20, 21, 24            # workspace box (3 + 3)
C_CENTER = 27                                         # reach centre (3)
C_HAS_RS, C_RS, C_RMAX, C_KMIN, C_KMAX, C_BEXP = 30, 31, 32, 33, 34, 35
C_HAS_INNER, C_INNER_START, C_INNER_MIN = 36, 37, 38
C_HAS_WTH, C_WTH, C_SD, C_SRD = 39, 40, 41, 42
C_HAS_PIPE, C_USE_K, C_USE_M = 43, 44, 45
N_CFG = 46

# --- state indices --------------------------------------------------------------------------
S_DP, S_DV, S_QCD, S_DW, S_PC, S_QC, S_VC, S_WC, S_PDP, S_QDP = 0, 3, 6, 10, 13, 16, 20, 23, \
    26, 29
S_T, S_LEVEL = 33, 34
N_STATE = 35

I_HAS_PC, I_HAS_QC, I_HAS_PDP, I_HAS_QDP, I_PENDING = 0, 1, 2, 3, 4      # pending: 4..9
I_PASSIVE, I_NFALL, I_NFAULTS, I_NSTEPS, I_FAULT, I_LAST_FAULT, I_ACTIVE = 10, 11, 12, 13, 14, \
    15, 16
N_ISTATE = 17

# --- outputs --------------------------------------------------------------------------------
O_PC, O_QC, O_MASS, O_DAMPING, O_STIFFNESS, O_TANK, O_SPEED_LIMITED, O_VC, O_WC, O_ACTIVE = \
    0, 3, 7, 10, 13, 16, 17, 18, 21, 24
N_OUT = 25

# --- limits.active bits ---------------------------------------------------------------------
ACTIVE_BITS = {"reach": 1, "reach_inner": 2, "singularity": 4, "acceleration": 8, "speed": 16,
               "workspace": 32, "reach_clamp": 64, "reach_inner_clamp": 128,
               "angular_acceleration": 256, "angular_speed": 512}
A_REACH, A_INNER, A_SING, A_ACC, A_SPEED, A_WS, A_RCLAMP, A_ICLAMP, A_AACC, A_ASPEED = (
    1, 2, 4, 8, 16, 32, 64, 128, 256, 512)

# --- fault / error codes --------------------------------------------------------------------
F_NONE, F_NONFINITE_WRENCH, F_WRENCH_RANGE, F_NONFINITE_PD, F_BAD_QD, F_STATE, F_COMMAND = \
    0, 1, 2, 3, 4, 5, 6
E_BAD_DAMPING, E_BAD_STIFFNESS, E_BAD_MASS, E_ARITH = -11, -12, -13, -20

_FAULT_TEXT = {
    F_NONFINITE_WRENCH: "non-finite wrench",
    F_WRENCH_RANGE: "wrench out of range (|f| < {fm:g} N, |tau| < {tm:g} N m)",
    F_NONFINITE_PD: "non-finite desired position",
    F_BAD_QD: "invalid desired quaternion",
    F_STATE: "non-finite admittance state (numerical fault)",
    F_COMMAND: "non-finite command (numerical fault)",
}


def fault_text(code: int, max_force: float, max_torque: float) -> str | None:
    """``ctrl.fault`` of a step that returned ``code`` (None for 0); ``max_force`` /
    ``max_torque`` are the controller's (``cfg[C_MAX_F]``, ``cfg[C_MAX_T]``)."""
    if code == F_NONE:
        return None
    if code not in _FAULT_TEXT:
        raise CocarryError(f"fault_text: {code} is not a fault code (negative codes mean the "
                           "Python code raises)")
    return _FAULT_TEXT[code].format(fm=max_force, tm=max_torque)


def fault_code(text: str | None, max_force: float, max_torque: float) -> int:
    """Inverse of :func:`fault_text` (raises CocarryError for an unknown text)."""
    if text is None:
        return F_NONE
    for code in _FAULT_TEXT:
        if fault_text(code, max_force, max_torque) == text:
            return code
    raise CocarryError(f"fault_code: unknown admittance fault {text!r}")


# --- small exact helpers ----------------------------------------------------------------------
@jit
def _pymax2(a, b):
    """Python's ``max(a, b)`` (keeps ``a`` unless ``b > a``: NaN order matters)."""
    return b if b > a else a


@jit
def _pymin2(a, b):
    """Python's ``min(a, b)``."""
    return b if b < a else a


@jit
def _pymax3(a, b, c):
    return _pymax2(_pymax2(a, b), c)


@jit
def _pysq(x, two):
    """Python's ``x ** 2`` on a float: libm pow(|x|, 2.0) (``two`` is 2.0 read at run time)."""
    return math.pow(abs(x), two)


@jit
def _sq_overflows(x, r):
    """Python's ``x ** 2`` raises OverflowError when a finite ``x`` gives inf."""
    return math.isinf(r) and math.isfinite(x)


@jit
def _finite3(a, b, c):
    return math.isfinite(a) and math.isfinite(b) and math.isfinite(c)


@jit
def _qmul(aw, ax, ay, az, bw, bx, by, bz):
    """``_math.qmul_f`` (plain Python float arithmetic)."""
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


@jit
def _mj_mulquat(a0, a1, a2, a3, b0, b1, b2, b3):
    """``_math.quat_mul``: MuJoCo's own ``mju_mulQuat`` (the library's rounding, whatever its
    compiler made of the sums)."""
    a = np.empty(4)
    b = np.empty(4)
    r = np.empty(4)
    a[0], a[1], a[2], a[3] = a0, a1, a2, a3
    b[0], b[1], b[2], b[3] = b0, b1, b2, b3
    mju_mulQuat(r.ctypes, a.ctypes, b.ctypes)
    return r[0], r[1], r[2], r[3]


@jit
def _qexp(w0, w1, w2, dt):
    """``_math.qexp_f``; the flag is False where Python's ``math.sin`` raises (inf)."""
    rx, ry, rz = 0.5 * dt * w0, 0.5 * dt * w1, 0.5 * dt * w2
    n = math.sqrt(rx * rx + ry * ry + rz * rz)
    if n < 1e-12:
        return 1.0, rx, ry, rz, True
    if math.isinf(n):
        return 1.0, rx, ry, rz, False
    s = math.sin(n) / n
    return math.cos(n), rx * s, ry * s, rz * s, True


@jit
def _rotvec(w, x, y, z):
    """``_math.rotvec_f``."""
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return 2.0 * x, 2.0 * y, 2.0 * z
    g = 2.0 * math.atan2(s, w) / s
    return x * g, y * g, z * g


@jit
def _blas_quad(x0, x1, x2, d0, d1, d2):
    """numpy's ``x @ diag(d) @ x``: ``x @ M`` is exact for a diagonal ``M`` (one product per
    element, the rest exact zeros), then numpy's BLAS ``ddot`` itself (its rounding: on this
    machine's OpenBLAS fused multiply-adds)."""
    u = np.empty(3)
    x = np.empty(3)
    u[0], u[1], u[2] = x0 * d0, x1 * d1, x2 * d2
    x[0], x[1], x[2] = x0, x1, x2
    return ddot(3, u.ctypes, 1, x.ctypes, 1)


# --- SafetyLimits -----------------------------------------------------------------------------
@jit
def _profile(cfg, x):
    """``SafetyLimits._stiffness_profile``."""
    x = _pymin2(1.0, x)
    b = cfg[C_BEXP]
    return cfg[C_KMIN] + (cfg[C_KMAX] - cfg[C_KMIN]) * (math.expm1(b * x) / math.expm1(b))


@jit
def _reach_force(cfg, istate, x, y, z):
    """``SafetyLimits.reach_force``: (fx, fy, fz, active)."""
    fx = fy = fz = 0.0
    active = False
    if cfg[C_HAS_RS] != 0.0:
        dx, dy, dz = x - cfg[C_CENTER], y - cfg[C_CENTER + 1], z - cfg[C_CENTER + 2]
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        rs = cfg[C_RS]
        if r > rs:
            istate[I_ACTIVE] |= A_REACH
            k = _profile(cfg, (r - rs) / (cfg[C_RMAX] - rs))
            g = -k * (r - rs) / r
            fx, fy, fz = dx * g, dy * g, dz * g
            active = True
    if cfg[C_HAS_INNER] != 0.0:
        rho = math.sqrt(x * x + y * y)
        ist = cfg[C_INNER_START]
        if rho < ist:
            istate[I_ACTIVE] |= A_INNER
            k = _profile(cfg, (ist - rho) / (ist - cfg[C_INNER_MIN]))
            g = k * (ist - rho) / _pymax2(rho, 1e-9)
            fx += x * g
            fy += y * g
            active = True
    return fx, fy, fz, active


@jit
def _singular_gain(cfg, istate, w):
    """``SafetyLimits.singular_damping_gain`` at manipulability ``w``."""
    if cfg[C_HAS_WTH] == 0.0 or not w < cfg[C_WTH]:
        return 0.0
    istate[I_ACTIVE] |= A_SING
    s = 1.0 - _pymax2(w, 0.0) / cfg[C_WTH]
    return s * s


@jit
def _clamp_rate(istate, vx, vy, vz, ux, uy, uz, dt, has_acc, max_acc, has_speed, max_speed,
                acc_bit, speed_bit):
    """``SafetyLimits._clamp_rate``."""
    limited = False
    if has_acc:
        dx, dy, dz = vx - ux, vy - uy, vz - uz
        n = math.sqrt(dx * dx + dy * dy + dz * dz)
        amax = max_acc * dt
        if n > amax:
            g = amax / n
            vx, vy, vz = ux + dx * g, uy + dy * g, uz + dz * g
            limited = True
            istate[I_ACTIVE] |= acc_bit
    if has_speed:
        n = math.sqrt(vx * vx + vy * vy + vz * vz)
        if n > max_speed:
            g = max_speed / n
            vx, vy, vz = vx * g, vy * g, vz * g
            limited = True
            istate[I_ACTIVE] |= speed_bit
    return vx, vy, vz, limited


@jit
def _limit_translation(cfg, istate, px, py, pz, ox, oy, oz, ux, uy, uz, dt):
    """``SafetyLimits.limit_translation``: (px, py, pz, vx, vy, vz, limited)."""
    inv = 1.0 / dt
    vx, vy, vz, limited = _clamp_rate(
        istate, (px - ox) * inv, (py - oy) * inv, (pz - oz) * inv, ux, uy, uz, dt,
        cfg[C_HAS_AMAX] != 0.0, cfg[C_AMAX], cfg[C_HAS_VMAX] != 0.0, cfg[C_VMAX], A_ACC,
        A_SPEED)
    if limited:
        px, py, pz = ox + vx * dt, oy + vy * dt, oz + vz * dt
    if cfg[C_HAS_WS] != 0.0:
        cx = _pymin2(_pymax2(px, cfg[C_WS_MIN]), cfg[C_WS_MAX])
        cy = _pymin2(_pymax2(py, cfg[C_WS_MIN + 1]), cfg[C_WS_MAX + 1])
        cz = _pymin2(_pymax2(pz, cfg[C_WS_MIN + 2]), cfg[C_WS_MAX + 2])
        if cx != px or cy != py or cz != pz:
            istate[I_ACTIVE] |= A_WS
            limited = True
            px, py, pz = cx, cy, cz
            vx, vy, vz = (px - ox) * inv, (py - oy) * inv, (pz - oz) * inv
    if cfg[C_HAS_RS] != 0.0:
        c0, c1, c2 = cfg[C_CENTER], cfg[C_CENTER + 1], cfg[C_CENTER + 2]
        dx, dy, dz = px - c0, py - c1, pz - c2
        r = math.sqrt(dx * dx + dy * dy + dz * dz)
        if r > cfg[C_RMAX]:
            istate[I_ACTIVE] |= A_RCLAMP
            limited = True
            g = cfg[C_RMAX] / r
            px, py, pz = c0 + dx * g, c1 + dy * g, c2 + dz * g
            vx, vy, vz = (px - ox) * inv, (py - oy) * inv, (pz - oz) * inv
    if cfg[C_HAS_INNER] != 0.0:
        rho = math.sqrt(px * px + py * py)
        imin = cfg[C_INNER_MIN]
        if rho < imin:
            istate[I_ACTIVE] |= A_ICLAMP
            limited = True
            if rho < 1e-9:
                px, py = imin, 0.0
            else:
                g = imin / rho
                px, py = px * g, py * g
            vx, vy, vz = (px - ox) * inv, (py - oy) * inv, (pz - oz) * inv
    return px, py, pz, vx, vy, vz, limited


@jit
def _limit_rotation(cfg, istate, q0, q1, q2, q3, o0, o1, o2, o3, ux, uy, uz, dt):
    """``SafetyLimits.limit_rotation``: (q0..q3, wx, wy, wz, limited)."""
    a, b, c = _rotvec(*_qmul(q0, q1, q2, q3, o0, -o1, -o2, -o3))
    wx, wy, wz = a / dt, b / dt, c / dt
    has_w, has_aw = cfg[C_HAS_WMAX] != 0.0, cfg[C_HAS_AWMAX] != 0.0
    if not has_w and not has_aw:
        return q0, q1, q2, q3, wx, wy, wz, False
    wx, wy, wz, limited = _clamp_rate(istate, wx, wy, wz, ux, uy, uz, dt, has_aw, cfg[C_AWMAX],
                                      has_w, cfg[C_WMAX], A_AACC, A_ASPEED)
    if not limited:
        return q0, q1, q2, q3, wx, wy, wz, False
    e0, e1, e2, e3, _ = _qexp(wx, wy, wz, dt)
    r0, r1, r2, r3 = _qmul(e0, e1, e2, e3, o0, o1, o2, o3)
    n = 1.0 / math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    return r0 * n, r1 * n, r2 * n, r3 * n, wx, wy, wz, True


# --- the controller ---------------------------------------------------------------------------
@jit
def _sum_finite(a, i0, n):
    """``_finite`` (Python's sequential ``sum``) of ``a[i0:i0 + n]``, accumulated from 0."""
    s = 0.0
    for i in range(i0, i0 + n):
        s += a[i]
    return s


@jit
def _sum_dp_qcd(state):
    """Sequential sum of ``dp.tolist() + q_cd.tolist()``."""
    s = 0.0
    for i in range(3):
        s += state[S_DP + i]
    for i in range(4):
        s += state[S_QCD + i]
    return s


@jit
def _hold(cfg, state, istate, fault, p0, p1, p2, q0, q1, q2, q3, pd_ok, qd_ok):
    """``AdmittanceController._hold``; returns ``fault`` or ``-fault`` (Python raises)."""
    istate[I_FAULT] = fault
    istate[I_LAST_FAULT] = fault
    istate[I_NFAULTS] += 1
    # p_c and q_c are adjacent in `state`: one sequential sum of p_c.tolist() + q_c.tolist()
    if istate[I_HAS_PC] == 0 or istate[I_HAS_QC] == 0 or not math.isfinite(
            _sum_finite(state, S_PC, 7)):
        if not (pd_ok and qd_ok):
            return -fault
        state[S_PC], state[S_PC + 1], state[S_PC + 2] = p0, p1, p2
        state[S_QC], state[S_QC + 1], state[S_QC + 2], state[S_QC + 3] = q0, q1, q2, q3
        istate[I_HAS_PC] = 1
        istate[I_HAS_QC] = 1
    for i in range(3):
        state[S_DV + i] = 0.0
        state[S_DW + i] = 0.0
        state[S_VC + i] = 0.0
        state[S_WC + i] = 0.0
    if pd_ok:
        state[S_DP] = state[S_PC] - p0
        state[S_DP + 1] = state[S_PC + 1] - p1
        state[S_DP + 2] = state[S_PC + 2] - p2
    if qd_ok:
        r = _mj_mulquat(state[S_QC], state[S_QC + 1], state[S_QC + 2], state[S_QC + 3],
                        q0, -q1, -q2, -q3)
        for i in range(4):
            state[S_QCD + i] = r[i]
    if not math.isfinite(_sum_dp_qcd(state)):       # corrupted offsets
        for i in range(3):
            state[S_DP + i] = 0.0
        state[S_QCD] = 1.0
        state[S_QCD + 1] = 0.0
        state[S_QCD + 2] = 0.0
        state[S_QCD + 3] = 0.0
    state[S_T] = state[S_T] + cfg[C_DT]
    return fault


@jit
def _set_mats(mats, src, k):
    for i in range(3):
        mats[k, i, i] = src[k, i]


@jit
def _trial(cfg, state, mats, f0, f1, f2, t0, t1, t2, sd):
    """``AdmittanceController._trial`` (the same compiled midpoint kernel)."""
    if sd != 0.0:
        sdt, sdr = sd * cfg[C_SD], sd * cfg[C_SRD]
    else:
        sdt, sdr = 0.0, 0.0
    return midpoint_velocities(mats[0], mats[1], mats[2], mats[3], mats[4], mats[5],
                               f0, f1, f2, t0, t1, t2, sdt, sdr, state[S_DP:S_DP + 3],
                               state[S_DV:S_DV + 3], state[S_QCD:S_QCD + 4],
                               state[S_DW:S_DW + 3], cfg[C_DT])


@jit
def _exchange(cfg, mats, used, vm0, vm1, vm2, wm0, wm1, wm2, sd, par_is_used, chg_m, chg_k,
              chg_rm, chg_rk, st):
    """``AdmittanceController._exchange`` (diagonal parameters). ``chg_*``: the parameter is
    not the used object (its energy term is booked). ``st``: dp, dv, q_cd, dw (13 floats)
    before the step. Returns (e, ok); ok False where Python's ``x ** 2`` overflows."""
    two = cfg[C_TWO]
    h = cfg[C_DT]
    e = (mats[1, 0, 0] * vm0 * vm0 + mats[1, 1, 1] * vm1 * vm1) + mats[1, 2, 2] * vm2 * vm2
    e += (mats[4, 0, 0] * wm0 * wm0 + mats[4, 1, 1] * wm1 * wm1) + mats[4, 2, 2] * wm2 * wm2
    if sd != 0.0:
        a0, a1, a2 = _pysq(vm0, two), _pysq(vm1, two), _pysq(vm2, two)
        b0, b1, b2 = _pysq(wm0, two), _pysq(wm1, two), _pysq(wm2, two)
        if (_sq_overflows(vm0, a0) or _sq_overflows(vm1, a1) or _sq_overflows(vm2, a2)
                or _sq_overflows(wm0, b0) or _sq_overflows(wm1, b1) or _sq_overflows(wm2, b2)):
            return 0.0, False
        e += sd * (cfg[C_SD] * ((a0 + a1) + a2) + cfg[C_SRD] * ((b0 + b1) + b2))
    e *= h
    if par_is_used:
        return e, True
    if chg_m:
        e -= 0.5 * _blas_quad(st[3], st[4], st[5], mats[0, 0, 0] - used[0, 0],
                              mats[0, 1, 1] - used[0, 1], mats[0, 2, 2] - used[0, 2])
    if chg_k:
        e -= 0.5 * _blas_quad(st[0], st[1], st[2], mats[2, 0, 0] - used[2, 0],
                              mats[2, 1, 1] - used[2, 1], mats[2, 2, 2] - used[2, 2])
    if chg_rm:
        e -= 0.5 * _blas_quad(st[10], st[11], st[12], mats[3, 0, 0] - used[3, 0],
                              mats[3, 1, 1] - used[3, 1], mats[3, 2, 2] - used[3, 2])
    if chg_rk:
        e -= 2.0 * _blas_quad(st[7], st[8], st[9], mats[5, 0, 0] - used[5, 0],
                              mats[5, 1, 1] - used[5, 1], mats[5, 2, 2] - used[5, 2])
    return e, True


@jit
def _np_maximum(x, floor):
    """``np.maximum(x, floor)`` for one element (x first: NaN and ties keep x)."""
    return x if (x >= floor or x != x) else floor


@jit
def _desired_velocity(cfg, state, istate, p0, p1, p2):
    """``AdmittanceController._desired_velocity``: (v0, v1, v2, ok)."""
    if istate[I_HAS_PDP] == 0:
        return 0.0, 0.0, 0.0, True
    inv = 1.0 / cfg[C_DT]
    v0 = (p0 - state[S_PDP]) * inv
    v1 = (p1 - state[S_PDP + 1]) * inv
    v2 = (p2 - state[S_PDP + 2]) * inv
    if cfg[C_HAS_VMAX] != 0.0:
        two = cfg[C_TWO]
        a0, a1, a2 = _pysq(v0, two), _pysq(v1, two), _pysq(v2, two)
        if _sq_overflows(v0, a0) or _sq_overflows(v1, a1) or _sq_overflows(v2, a2):
            return 0.0, 0.0, 0.0, False
        n = math.sqrt(a0 + a1 + a2)
        vmax = cfg[C_VMAX]
        if n > vmax:
            v0, v1, v2 = v0 * (vmax / n), v1 * (vmax / n), v2 * (vmax / n)
    return v0, v1, v2, True


@jit
def _desired_angular_velocity(cfg, state, istate, q0, q1, q2, q3):
    """``AdmittanceController._desired_angular_velocity``."""
    if istate[I_HAS_QDP] == 0:
        return 0.0, 0.0, 0.0
    dt = cfg[C_DT]
    a, b, c = _rotvec(*_qmul(q0, q1, q2, q3, state[S_QDP], -state[S_QDP + 1],
                             -state[S_QDP + 2], -state[S_QDP + 3]))
    w0, w1, w2 = a / dt, b / dt, c / dt
    if cfg[C_HAS_WMAX] != 0.0:
        two = cfg[C_TWO]
        n = math.sqrt(_pysq(w0, two) + _pysq(w1, two) + _pysq(w2, two))
        wmax = cfg[C_WMAX]
        if n > wmax:
            w0, w1, w2 = w0 * (wmax / n), w1 * (wmax / n), w2 * (wmax / n)
    return w0, w1, w2


@jit
def _controller_step(cfg, state, istate, req, used, mats, force, torque, p_d, q_d, manip):
    """``AdmittanceController.step`` (see the module docstring for the codes)."""
    h = cfg[C_DT]
    two = cfg[C_TWO]
    fm, tm = cfg[C_MAX_F], cfg[C_MAX_T]
    f0, f1, f2 = force[0], force[1], force[2]
    t0, t1, t2 = torque[0], torque[1], torque[2]
    p0, p1, p2 = p_d[0], p_d[1], p_d[2]
    q0, q1, q2, q3 = q_d[0], q_d[1], q_d[2], q_d[3]
    # _check_input
    fault = F_NONE
    if not ((-fm < f0 < fm) and (-fm < f1 < fm) and (-fm < f2 < fm)) or not (
            (-tm < t0 < tm) and (-tm < t1 < tm) and (-tm < t2 < tm)):
        if _finite3(f0, f1, f2) and _finite3(t0, t1, t2):
            fault = F_WRENCH_RANGE
        else:
            fault = F_NONFINITE_WRENCH
    pd_ok = _finite3(p0, p1, p2)
    n2 = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3
    qd_ok = 0.25 < n2 < 2.25
    if fault == F_NONE and not pd_ok:
        fault = F_NONFINITE_PD
    if fault == F_NONE and not qd_ok:
        fault = F_BAD_QD
    if qd_ok and n2 != 1.0:
        g = 1.0 / math.sqrt(n2)
        q0, q1, q2, q3 = q0 * g, q1 * g, q2 * g, q3 * g
    if fault != F_NONE:
        return _hold(cfg, state, istate, fault, p0, p1, p2, q0, q1, q2, q3, pd_ok, qd_ok)

    istate[I_FAULT] = F_NONE
    has_lim = cfg[C_HAS_LIM] != 0.0
    if has_lim:
        istate[I_ACTIVE] = 0
    if istate[I_HAS_PC] == 0:
        state[S_PC] = p0 + state[S_DP]
        state[S_PC + 1] = p1 + state[S_DP + 1]
        state[S_PC + 2] = p2 + state[S_DP + 2]
        istate[I_HAS_PC] = 1
    if istate[I_HAS_QC] == 0:
        r = _mj_mulquat(state[S_QCD], state[S_QCD + 1], state[S_QCD + 2], state[S_QCD + 3],
                        q0, q1, q2, q3)
        for i in range(4):
            state[S_QC + i] = r[i]
        istate[I_HAS_QC] = 1

    # parameters: requested (pending) or used, into the scratch matrices
    pend_any = False
    for k in range(6):
        if istate[I_PENDING + k] != 0:
            pend_any = True
            _set_mats(mats, req, k)
        else:
            _set_mats(mats, used, k)
    par_is_used = not pend_any
    o0, o1, o2 = state[S_PC], state[S_PC + 1], state[S_PC + 2]       # pc_prev
    fe0, fe1, fe2 = f0, f1, f2
    sd = 0.0
    if has_lim:
        ex, ey, ez, act = _reach_force(cfg, istate, o0, o1, o2)
        if act:
            fe0, fe1, fe2 = f0 + ex, f1 + ey, f2 + ez
        sd = _singular_gain(cfg, istate, manip)
    st = (state[S_DP], state[S_DP + 1], state[S_DP + 2], state[S_DV], state[S_DV + 1],
          state[S_DV + 2], state[S_QCD], state[S_QCD + 1], state[S_QCD + 2], state[S_QCD + 3],
          state[S_DW], state[S_DW + 1], state[S_DW + 2])

    vm0, vm1, vm2, wm0, wm1, wm2 = _trial(cfg, state, mats, fe0, fe1, fe2, t0, t1, t2, sd)
    if not math.isfinite(vm0 + vm1 + vm2 + wm0 + wm1 + wm2):
        return _hold(cfg, state, istate, F_STATE, p0, p1, p2, q0, q1, q2, q3, True, True)
    has_tank = cfg[C_HAS_TANK] != 0.0
    fallback = False
    lvl_b, pas_b, nf_b = state[S_LEVEL], istate[I_PASSIVE], istate[I_NFALL]
    if has_tank:
        e, ok = _exchange(cfg, mats, used, vm0, vm1, vm2, wm0, wm1, wm2, sd, par_is_used,
                          istate[I_PENDING + P_MASS] != 0, istate[I_PENDING + P_STIFFNESS] != 0,
                          istate[I_PENDING + P_ROT_MASS] != 0,
                          istate[I_PENDING + P_ROT_STIFFNESS] != 0, st)
        if not ok:
            return E_ARITH
        # EnergyTank.can_pay
        if istate[I_PASSIVE] != 0:
            can = e >= 0.0
        else:
            can = state[S_LEVEL] + e >= cfg[C_T_MIN]
        if not can:
            fallback = True
            for k in range(6):
                _set_mats(mats, used, k)
            src = req if istate[I_PENDING + P_DAMPING] != 0 else used
            for i in range(3):
                mats[1, i, i] = _np_maximum(src[1, i], cfg[C_PASS_D])
            src = req if istate[I_PENDING + P_ROT_DAMPING] != 0 else used
            for i in range(3):
                mats[4, i, i] = _np_maximum(src[4, i], cfg[C_PASS_RD])
            vm0, vm1, vm2, wm0, wm1, wm2 = _trial(cfg, state, mats, fe0, fe1, fe2, t0, t1, t2,
                                                  sd)
            e, ok = _exchange(cfg, mats, used, vm0, vm1, vm2, wm0, wm1, wm2, sd, False,
                              False, False, False, False, st)
            if not ok:
                return E_ARITH
        # EnergyTank.update
        if e > 0:
            e *= cfg[C_FILL]
        state[S_LEVEL] = _pymin2(cfg[C_T_MAX], state[S_LEVEL] + e)
        if fallback:
            istate[I_NFALL] += 1
            istate[I_PASSIVE] = 1
        if istate[I_PASSIVE] != 0 and state[S_LEVEL] >= cfg[C_T_ENABLE]:
            istate[I_PASSIVE] = 0
    if pend_any or fallback:            # `par is not used`: par becomes the used set
        for k in range(6):
            for i in range(3):
                used[k, i] = mats[k, i, i]
        for k in range(6):
            if istate[I_PENDING + k] != 0 or fallback:
                if used[k, 0] == req[k, 0] and used[k, 1] == req[k, 1] and \
                        used[k, 2] == req[k, 2]:
                    for i in range(3):
                        used[k, i] = req[k, i]
                    istate[I_PENDING + k] = 0
                else:
                    istate[I_PENDING + k] = 1

    # integrate (implicit midpoint; exponential map for the orientation offset)
    dp0, dp1, dp2 = st[0] + h * vm0, st[1] + h * vm1, st[2] + h * vm2
    dv0, dv1, dv2 = 2.0 * vm0 - st[3], 2.0 * vm1 - st[4], 2.0 * vm2 - st[5]
    e0, e1, e2, e3, ok = _qexp(wm0, wm1, wm2, h)
    if not ok:
        return E_ARITH
    n0, n1, n2_, n3 = _qmul(e0, e1, e2, e3, st[6], st[7], st[8], st[9])
    n = 1.0 / math.sqrt(_pysq(n0, two) + _pysq(n1, two) + _pysq(n2_, two) + _pysq(n3, two))
    n0, n1, n2_, n3 = n0 * n, n1 * n, n2_ * n, n3 * n
    dw0, dw1, dw2 = 2.0 * wm0 - st[10], 2.0 * wm1 - st[11], 2.0 * wm2 - st[12]

    c0, c1, c2 = p0 + dp0, p1 + dp1, p2 + dp2
    r0, r1, r2, r3 = _qmul(n0, n1, n2_, n3, q0, q1, q2, q3)
    u0, u1, u2, u3 = state[S_QC], state[S_QC + 1], state[S_QC + 2], state[S_QC + 3]  # q_prev
    if r0 * u0 + r1 * u1 + r2 * u2 + r3 * u3 < 0:
        r0, r1, r2, r3 = -r0, -r1, -r2, -r3
    if has_lim:
        lx, ly, lz, vc0, vc1, vc2, lim_t = _limit_translation(
            cfg, istate, c0, c1, c2, o0, o1, o2, state[S_VC], state[S_VC + 1],
            state[S_VC + 2], h)
        l0, l1, l2, l3, wc0, wc1, wc2, lim_r = _limit_rotation(
            cfg, istate, r0, r1, r2, r3, u0, u1, u2, u3, state[S_WC], state[S_WC + 1],
            state[S_WC + 2], h)
        if lim_t:
            vd0, vd1, vd2, ok = _desired_velocity(cfg, state, istate, p0, p1, p2)
            if not ok:
                return E_ARITH
            c0, c1, c2 = lx, ly, lz
            dp0, dp1, dp2 = c0 - p0, c1 - p1, c2 - p2
            dv0, dv1, dv2 = vc0 - vd0, vc1 - vd1, vc2 - vd2
        if lim_r:
            wd0, wd1, wd2 = _desired_angular_velocity(cfg, state, istate, q0, q1, q2, q3)
            r0, r1, r2, r3 = l0, l1, l2, l3
            n0, n1, n2_, n3 = _qmul(r0, r1, r2, r3, q0, -q1, -q2, -q3)
            dw0, dw1, dw2 = wc0 - wd0, wc1 - wd1, wc2 - wd2
    else:
        inv = 1.0 / h
        vc0, vc1, vc2 = (c0 - o0) * inv, (c1 - o1) * inv, (c2 - o2) * inv
        a, b, c = _rotvec(*_qmul(r0, r1, r2, r3, u0, -u1, -u2, -u3))
        wc0, wc1, wc2 = a * inv, b * inv, c * inv
    s = 0.0
    for x in (c0, c1, c2, r0, r1, r2, r3, dv0, dv1, dv2, dw0, dw1, dw2, n0, n1, n2_, n3,
              vc0, vc1, vc2, wc0, wc1, wc2):
        s += x
    if not math.isfinite(s):
        if has_tank:                    # the step did not happen
            state[S_LEVEL], istate[I_PASSIVE], istate[I_NFALL] = lvl_b, pas_b, nf_b
        return _hold(cfg, state, istate, F_COMMAND, p0, p1, p2, q0, q1, q2, q3, True, True)
    state[S_DP], state[S_DP + 1], state[S_DP + 2] = dp0, dp1, dp2
    state[S_DV], state[S_DV + 1], state[S_DV + 2] = dv0, dv1, dv2
    state[S_QCD], state[S_QCD + 1], state[S_QCD + 2], state[S_QCD + 3] = n0, n1, n2_, n3
    state[S_DW], state[S_DW + 1], state[S_DW + 2] = dw0, dw1, dw2
    state[S_PC], state[S_PC + 1], state[S_PC + 2] = c0, c1, c2
    state[S_QC], state[S_QC + 1], state[S_QC + 2], state[S_QC + 3] = r0, r1, r2, r3
    state[S_VC], state[S_VC + 1], state[S_VC + 2] = vc0, vc1, vc2
    state[S_WC], state[S_WC + 1], state[S_WC + 2] = wc0, wc1, wc2
    state[S_PDP], state[S_PDP + 1], state[S_PDP + 2] = p0, p1, p2
    state[S_QDP], state[S_QDP + 1], state[S_QDP + 2], state[S_QDP + 3] = q0, q1, q2, q3
    istate[I_HAS_PDP] = 1
    istate[I_HAS_QDP] = 1
    state[S_T] = state[S_T] + h
    istate[I_NSTEPS] += 1
    return F_NONE


@jit
def _hand_over(cfg, istate, req, sent, est_d, est_k, est_m):
    """``Pipeline._update_impedance`` + ``set_parameters`` (diagonal path); 0 or E_BAD_*."""
    d0, d1, d2 = est_d[0], est_d[1], est_d[2]
    upd_d = _pymax3(abs(d0 - sent[P_DAMPING, 0]), abs(d1 - sent[P_DAMPING, 1]),
                    abs(d2 - sent[P_DAMPING, 2])) > 0.25
    upd_k = False
    k0 = k1 = k2 = 0.0
    if cfg[C_USE_K] != 0.0:
        k0, k1, k2 = est_k[0], est_k[1], est_k[2]
        tol = 0.01 * (1.0 + _pymax3(abs(k0), abs(k1), abs(k2)))
        upd_k = _pymax3(abs(k0 - sent[P_STIFFNESS, 0]), abs(k1 - sent[P_STIFFNESS, 1]),
                        abs(k2 - sent[P_STIFFNESS, 2])) > tol
    upd_m = False
    m0 = m1 = m2 = 0.0
    if cfg[C_USE_M] != 0.0:
        m0, m1, m2 = est_m[0], est_m[1], est_m[2]
        tol = 0.01 * _pymax3(abs(m0), abs(m1), abs(m2))
        upd_m = _pymax3(abs(m0 - sent[P_MASS, 0]), abs(m1 - sent[P_MASS, 1]),
                        abs(m2 - sent[P_MASS, 2])) > tol
    # set_parameters validates in the order damping, stiffness, mass (then raises)
    if upd_d and not _finite3(d0, d1, d2):
        return E_BAD_DAMPING
    if upd_k and not (_finite3(k0, k1, k2) and k0 >= 0.0 and k1 >= 0.0 and k2 >= 0.0):
        return E_BAD_STIFFNESS
    if upd_m and not (_finite3(m0, m1, m2) and m0 > 0.0 and m1 > 0.0 and m2 > 0.0):
        return E_BAD_MASS
    if upd_d:
        req[P_DAMPING, 0], req[P_DAMPING, 1], req[P_DAMPING, 2] = d0, d1, d2
        sent[P_DAMPING, 0], sent[P_DAMPING, 1], sent[P_DAMPING, 2] = d0, d1, d2
        istate[I_PENDING + P_DAMPING] = 1
    if upd_k:
        req[P_STIFFNESS, 0], req[P_STIFFNESS, 1], req[P_STIFFNESS, 2] = k0, k1, k2
        sent[P_STIFFNESS, 0], sent[P_STIFFNESS, 1], sent[P_STIFFNESS, 2] = k0, k1, k2
        istate[I_PENDING + P_STIFFNESS] = 1
    if upd_m:
        req[P_MASS, 0], req[P_MASS, 1], req[P_MASS, 2] = m0, m1, m2
        sent[P_MASS, 0], sent[P_MASS, 1], sent[P_MASS, 2] = m0, m1, m2
        istate[I_PENDING + P_MASS] = 1
    return 0


@jit
def admittance_step(cfg, state, istate, req, used, sent, mats, force, torque, p_d, q_d,
                    est_damping, est_stiffness, est_mass, has_estimate, manipulability, out):
    """One pipeline admittance cycle: ``Pipeline._update_impedance(est)`` (when the pack had
    a pipeline and ``has_estimate``) then ``AdmittanceController.step(force, torque, p_d,
    q_d)``.

    Arguments: the seven arrays of :func:`pack_admittance` (mutated in place); ``force``,
    ``torque``, ``p_d`` (3,), ``q_d`` (4,) float64 [N], [N m], [m], [w, x, y, z];
    ``est_damping``, ``est_stiffness``, ``est_mass`` (3,) the estimate's diagonals (stiffness /
    mass are read only with the pipeline's use_stiffness / use_mass); ``has_estimate`` bool
    (``est is not None``); ``manipulability`` float (``limits.manipulability``, inf in the
    pipeline); ``out`` (``N_OUT``,) float64, written (layout in the module docstring).

    Returns the code (0 ok, ``F_*`` > 0 held with that fault, < 0 Python raises).
    """
    if has_estimate and cfg[C_HAS_PIPE] != 0.0:
        code = _hand_over(cfg, istate, req, sent, est_damping, est_stiffness, est_mass)
        if code != 0:
            return code
    code = _controller_step(cfg, state, istate, req, used, mats, force, torque, p_d, q_d,
                            manipulability)
    if code < 0:
        return code
    for i in range(3):
        out[O_PC + i] = state[S_PC + i]
        out[O_VC + i] = state[S_VC + i]
        out[O_WC + i] = state[S_WC + i]
        out[O_MASS + i] = used[P_MASS, i]
        out[O_DAMPING + i] = used[P_DAMPING, i]
        out[O_STIFFNESS + i] = used[P_STIFFNESS, i]
    for i in range(4):
        out[O_QC + i] = state[S_QC + i]
    out[O_TANK] = state[S_LEVEL] if cfg[C_HAS_TANK] != 0.0 else np.nan
    act = istate[I_ACTIVE]
    out[O_SPEED_LIMITED] = 1.0 if (act & (A_SPEED | A_ACC)) != 0 else 0.0
    out[O_ACTIVE] = float(act)
    return code


# --- packing ----------------------------------------------------------------------------------
def _diag_of(M, what: str) -> list[float]:
    M = np.asarray(M)
    if M.shape != (3, 3) or M.dtype != np.float64:
        raise CocarryError(f"pack_admittance: {what} is not a (3, 3) float matrix")
    if not (M[0, 1] == 0.0 and M[0, 2] == 0.0 and M[1, 2] == 0.0 and M[1, 0] == 0.0
            and M[2, 0] == 0.0 and M[2, 1] == 0.0):
        raise CocarryError(f"pack_admittance: {what} is not diagonal (the compiled step "
                           "supports diagonal parameters only)")
    return [float(M[0, 0]), float(M[1, 1]), float(M[2, 2])]


def pack_admittance(ctrl, pipeline=None):
    """Arrays ``(cfg, state, istate, req, used, sent, mats)`` of :func:`admittance_step` for
    ``ctrl`` (an :class:`~cocarry.control.AdmittanceController`, e.g. ``pipeline.ctrl`` right
    after ``Pipeline.reset``; any later state is packed too). With ``pipeline`` (the
    :class:`~cocarry.system.pipeline.Pipeline` owning ``ctrl``) the step also does its
    parameter hand-over; without, the estimate arguments are ignored.

    Raises :class:`~cocarry.errors.CocarryError` for what the kernel does not support: a
    subclass of the controller / tank / limits, a rate limiter, non-diagonal parameters,
    unknown fault texts or active-limit names.
    """
    from .admittance import AdmittanceController
    from .safety import SafetyLimits
    from .tank import EnergyTank

    if type(ctrl) is not AdmittanceController:
        raise CocarryError(f"pack_admittance: expected an AdmittanceController, got "
                           f"{type(ctrl).__name__}")
    if ctrl.rate_limiter is not None:
        raise CocarryError("pack_admittance: a rate limiter is not supported by the compiled "
                           "step")
    tank, lim = ctrl.tank, ctrl.limits
    if tank is not None and type(tank) is not EnergyTank:
        raise CocarryError(f"pack_admittance: tank of type {type(tank).__name__} is not "
                           "supported (EnergyTank or None)")
    if lim is not None and type(lim) is not SafetyLimits:
        raise CocarryError(f"pack_admittance: limits of type {type(lim).__name__} are not "
                           "supported (SafetyLimits or None)")
    extra = sorted(set(ctrl._req) ^ set(PARAMS)) + sorted(set(ctrl._used) ^ set(PARAMS))
    if extra or not set(ctrl._pending) <= set(PARAMS):
        raise CocarryError(f"pack_admittance: unexpected parameter names {extra}")
    req = np.array([_diag_of(ctrl._req[k], f"requested {k}") for k in PARAMS])
    used = np.array([_diag_of(ctrl._used[k], f"used {k}") for k in PARAMS])
    mats = np.zeros((6, 3, 3))

    cfg = np.zeros(N_CFG)
    cfg[C_DT], cfg[C_MAX_F], cfg[C_MAX_T], cfg[C_TWO] = ctrl.dt, ctrl.max_force, \
        ctrl.max_torque, 2.0
    if tank is not None:
        cfg[C_HAS_TANK] = 1.0
        cfg[C_T_MIN], cfg[C_T_MAX], cfg[C_T_ENABLE] = tank.t_min, tank.t_max, tank.t_enable
        cfg[C_FILL] = tank.fill_fraction
        cfg[C_PASS_D], cfg[C_PASS_RD] = tank.passive_damping, tank.passive_rot_damping
    if lim is not None:
        cfg[C_HAS_LIM] = 1.0
        for flag, idx, v in ((C_HAS_VMAX, C_VMAX, lim.max_speed),
                             (C_HAS_WMAX, C_WMAX, lim.max_angular_speed),
                             (C_HAS_AMAX, C_AMAX, lim.max_acceleration),
                             (C_HAS_AWMAX, C_AWMAX, lim.max_angular_acceleration),
                             (C_HAS_RS, C_RS, lim.reach_start),
                             (C_HAS_INNER, C_INNER_START, lim.inner_start),
                             (C_HAS_WTH, C_WTH, lim.w_threshold)):
            if v is not None:
                cfg[flag], cfg[idx] = 1.0, float(v)
        if lim.workspace_min is not None:
            cfg[C_HAS_WS] = 1.0
            cfg[C_WS_MIN:C_WS_MIN + 3] = lim._wmin
            cfg[C_WS_MAX:C_WS_MAX + 3] = lim._wmax
        cfg[C_CENTER:C_CENTER + 3] = lim._center
        cfg[C_RMAX], cfg[C_KMIN], cfg[C_KMAX] = lim.reach_max, lim.reach_stiffness_min, \
            lim.reach_stiffness_max
        cfg[C_BEXP], cfg[C_INNER_MIN] = lim.reach_exponent, lim.inner_min
        cfg[C_SD], cfg[C_SRD] = lim.singular_damping, lim.singular_rot_damping
        try:
            math.expm1(lim.reach_exponent)
        except OverflowError:
            raise CocarryError("pack_admittance: reach_exponent too large (math.expm1 "
                               "overflows)") from None
        bad = sorted(set(lim.active) - set(ACTIVE_BITS))
        if bad:
            raise CocarryError(f"pack_admittance: unknown active limits {bad}")
    if pipeline is not None:
        if pipeline.ctrl is not ctrl:
            raise CocarryError("pack_admittance: pipeline.ctrl is not the controller given")
        cfg[C_HAS_PIPE] = 1.0
        cfg[C_USE_K] = 1.0 if pipeline._use_k else 0.0
        cfg[C_USE_M] = 1.0 if pipeline._use_m else 0.0
        sent = np.array([pipeline._sent_f[k] for k in ("mass", "damping", "stiffness")],
                        dtype=float)
        if sent.shape != (3, 3):
            raise CocarryError("pack_admittance: pipeline sent parameters are not (3,) each")
    else:
        sent = np.zeros((3, 3))

    state = np.zeros(N_STATE)
    istate = np.zeros(N_ISTATE, dtype=np.int64)
    state[S_DP:S_DP + 3] = ctrl.dp
    state[S_DV:S_DV + 3] = ctrl.dv
    state[S_QCD:S_QCD + 4] = ctrl.q_cd
    state[S_DW:S_DW + 3] = ctrl.dw
    if ctrl.p_c is not None:
        state[S_PC:S_PC + 3] = ctrl.p_c
        istate[I_HAS_PC] = 1
    if ctrl.q_c is not None:
        state[S_QC:S_QC + 4] = ctrl.q_c
        istate[I_HAS_QC] = 1
    state[S_VC:S_VC + 3] = ctrl.v_c
    state[S_WC:S_WC + 3] = ctrl.w_c
    if ctrl._p_d_prev is not None:
        state[S_PDP:S_PDP + 3] = ctrl._p_d_prev
        istate[I_HAS_PDP] = 1
    if ctrl._q_d_prev is not None:
        state[S_QDP:S_QDP + 4] = ctrl._q_d_prev
        istate[I_HAS_QDP] = 1
    state[S_T] = ctrl.t
    for k, name in enumerate(PARAMS):
        istate[I_PENDING + k] = 1 if name in ctrl._pending else 0
    if tank is not None:
        state[S_LEVEL] = tank.level
        istate[I_PASSIVE] = 1 if tank.passive else 0
        istate[I_NFALL] = tank.n_fallback
    else:
        state[S_LEVEL] = np.nan
    istate[I_NFAULTS] = ctrl.n_faults
    istate[I_NSTEPS] = ctrl.n_steps
    istate[I_FAULT] = fault_code(ctrl.fault, ctrl.max_force, ctrl.max_torque)
    istate[I_LAST_FAULT] = fault_code(ctrl.last_fault, ctrl.max_force, ctrl.max_torque)
    if lim is not None:
        istate[I_ACTIVE] = sum(ACTIVE_BITS[a] for a in lim.active)
    return cfg, state, istate, req, used, sent, mats


def unpack_admittance(arrs, ctrl, pipeline=None) -> None:
    """Write the kernel state ``arrs`` (of :func:`pack_admittance`) back into ``ctrl`` (and the
    ``pipeline``'s sent estimate), e.g. after a compiled run, so that the Python objects
    continue from where the kernel stopped (tested: stepping on both sides stays identical)."""
    cfg, state, istate, req, used, sent, _ = arrs

    def mat(d):
        d = [float(x) for x in d]
        return np.array(((d[0], 0.0, 0.0), (0.0, d[1], 0.0), (0.0, 0.0, d[2])))

    d = ctrl.__dict__
    d["dp"], d["dv"] = state[S_DP:S_DP + 3].copy(), state[S_DV:S_DV + 3].copy()
    d["q_cd"], d["dw"] = state[S_QCD:S_QCD + 4].copy(), state[S_DW:S_DW + 3].copy()
    d["p_c"] = state[S_PC:S_PC + 3].copy() if istate[I_HAS_PC] else None
    d["q_c"] = state[S_QC:S_QC + 4].copy() if istate[I_HAS_QC] else None
    d["v_c"], d["w_c"] = state[S_VC:S_VC + 3].copy(), state[S_WC:S_WC + 3].copy()
    d["_p_d_prev"] = state[S_PDP:S_PDP + 3].tolist() if istate[I_HAS_PDP] else None
    d["_q_d_prev"] = state[S_QDP:S_QDP + 4].tolist() if istate[I_HAS_QDP] else None
    d["t"] = float(state[S_T])
    d["n_steps"], d["n_faults"] = int(istate[I_NSTEPS]), int(istate[I_NFAULTS])
    d["fault"] = fault_text(int(istate[I_FAULT]), cfg[C_MAX_F], cfg[C_MAX_T])
    d["last_fault"] = fault_text(int(istate[I_LAST_FAULT]), cfg[C_MAX_F], cfg[C_MAX_T])
    pending = {name for k, name in enumerate(PARAMS) if istate[I_PENDING + k]}
    new_req = {name: mat(req[k]) for k, name in enumerate(PARAMS)}
    # keep the controller's invariant: a parameter is pending iff used is not requested
    new_used = {name: (mat(used[k]) if name in pending else new_req[name])
                for k, name in enumerate(PARAMS)}
    ctrl._req.clear()
    ctrl._req.update(new_req)
    d["_used"] = new_used
    ctrl._pending.clear()
    ctrl._pending.update(pending)
    ctrl._dg.clear()
    if ctrl.tank is not None:
        ctrl.tank.level = float(state[S_LEVEL])
        ctrl.tank.passive = bool(istate[I_PASSIVE])
        ctrl.tank.n_fallback = int(istate[I_NFALL])
    if ctrl.limits is not None:
        ctrl.limits.active.clear()
        ctrl.limits.active.update(a for a, bit in ACTIVE_BITS.items()
                                  if istate[I_ACTIVE] & bit)
    if pipeline is not None:
        for r, name in enumerate(("mass", "damping", "stiffness")):
            pipeline._sent_f[name] = sent[r].tolist()
            pipeline._sent[name] = sent[r].copy()


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`admittance_step` now."""
    from .admittance import AdmittanceController

    ctrl = AdmittanceController(3.0, 30.0, 15.0, 1.5, 6.0, 7.0, tank=None)
    arrs = pack_admittance(ctrl)
    z = np.zeros(3)
    admittance_step(*arrs, z, z, z, np.array([1.0, 0.0, 0.0, 0.0]), z, z, z, False, np.inf,
                    np.zeros(N_OUT))
