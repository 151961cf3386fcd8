"""Admittance controller, translation and rotation (thesis eqs. 4.1–4.5).

Offsets of the compliant frame ``c`` from the desired frame ``d`` (base frame):

* translation (4.1): ``M_p dv + D_p v + K_p x = f``, ``x = p_c - p_d``, ``v = dx/dt``;
* rotation (4.2–4.3): ``M_o dw + D_o w + K_o* eps_cd = tau`` with ``q_cd = q_c * q_d^-1``,
  ``eps_cd = eta_d eps_c - eta_c eps_d - S(eps_c) eps_d`` (its vector part, the thesis' formula),
  ``w = w_c - w_d`` in the base frame;
* the orientation offset is integrated by the exponential map (4.4),
  ``q_cd(t+dt) = exp(dt/2 w) * q_cd(t)``.

**Departure from eq. 4.3 as printed.** The thesis writes ``K_o* = 2 E(eta, eps) K_o`` with
``E = eta I - S(eps)``. With this code's conventions (base-frame ``w``, left update
``dq_cd/dt = 1/2 [0, w] * q_cd``) the quaternion kinematics are ``d eps/dt = 1/2 E w``, so the
potential the energy tank books, ``V = 2 eps^T K_o eps``, changes at
``dV/dt = 4 eps^T K_o d eps/dt = (2 E^T K_o eps) . w``. The spring torque that derives from ``V``
(and so is passive) is therefore ``2 E^T K_o eps`` (Siciliano et al., *Robotics*, §9.4 /
Caccavale et al. 1999). Both agree for isotropic ``K_o`` (``E^T eps = E eps = eta eps``); for an
anisotropic ``K_o`` the printed ``2 E K_o eps`` is not a gradient and pumps energy (an undamped
offset with ``K_o = diag(1, 10, 50)`` grows from 9.35 J to ~1e5 J in 10 s; tested).

Discretisation: implicit midpoint (trapezoidal) rule with the wrench held over the step. For the
linear translational part this is second-order accurate, unconditionally stable for any positive
parameters and conserves/dissipates the stored energy exactly, which the energy tank relies on.
The rotational part uses the same midpoint rule with a discrete gradient of ``V`` in place of the
spring torque (see :func:`cocarry.control._kernels.rotation_midpoint`), so it too dissipates exactly
``dt w_m^T D_o w_m`` per step and conserves energy when undamped (to ~1e-12 relative).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .._validation import as_vector, positive
from ..errors import CocarryError
from ..robot import ur10e_model as um
from ._kernels import midpoint_velocities
from ._math import (
    as_matrix3,
    diag_or_none,
    qconj_f,
    qexp_f,
    qmul_f,
    quat_conj,
    quat_mul,
    rotvec_f,
)
from .safety import SafetyLimits
from .tank import EnergyTank, RateLimiter, passive_projection

__all__ = ["AdmittanceController", "AdmittanceState", "critically_damped"]

_PARAMS = ("mass", "damping", "stiffness", "rot_mass", "rot_damping", "rot_stiffness")
_ZERO_OK = frozenset(("stiffness", "rot_stiffness", "damping", "rot_damping"))   # PSD
_INDEFINITE_OK = frozenset(("damping", "rot_damping"))


def _unit_quat(q, name: str) -> np.ndarray:
    """A finite (4,) quaternion normalised to unit length; zero norm is an error."""
    q = as_vector(q, name, 4)
    n = float(np.linalg.norm(q))
    if not n > 1e-9:
        raise CocarryError(f"{name}: zero-norm quaternion {q.tolist()}")
    return q / n


def _finite(xs) -> bool:
    """All floats finite. One sum instead of a test per value: the sum is non-finite iff a
    term is or it overflows (values near 1e308 are a fault too)."""
    return math.isfinite(sum(xs))


def _diag_ok(name: str, d: list) -> bool:
    """A diagonal parameter of plain floats is valid (else the caller's full check raises)."""
    if not (all(map(math.isfinite, d)) and all(type(x) is float for x in d)):
        return False
    if name in _INDEFINITE_OK:
        return True
    lo = min(d)
    return lo > 0.0 or (lo == 0.0 and name in _ZERO_OK)


def critically_damped(mass=None, damping=None, stiffness=None, zeta: float = 1.0):
    """Eq. 4.5 solved for the missing parameter: give two of mass, damping, stiffness.

    ``zeta = d / (2 sqrt(m k))``; works element-wise on scalars or arrays (diagonals).
    Returns ``(mass, damping, stiffness)``.
    """
    zeta = positive(zeta, "zeta")
    given = [x is not None for x in (mass, damping, stiffness)]
    if sum(given) != 2:
        raise CocarryError("critically_damped: give exactly two of mass, damping, stiffness")
    m = None if mass is None else np.asarray(mass, float)
    d = None if damping is None else np.asarray(damping, float)
    k = None if stiffness is None else np.asarray(stiffness, float)
    for name, v in (("mass", m), ("damping", d), ("stiffness", k)):
        if v is not None and (not np.all(np.isfinite(v)) or np.any(v <= 0)):
            raise CocarryError(f"{name}: must be finite and > 0")
    if d is None:
        d = 2.0 * zeta * np.sqrt(m * k)
    elif k is None:
        k = (d / (2.0 * zeta)) ** 2 / m
    else:
        m = (d / (2.0 * zeta)) ** 2 / k
    return m, d, k


@dataclass
class AdmittanceState:
    """Snapshot of the controller (see :meth:`AdmittanceController.state`)."""

    t: float
    offset_position: np.ndarray          # p_c - p_d [m]
    offset_velocity: np.ndarray          # [m/s]
    offset_quat: np.ndarray              # q_cd = q_c * q_d^-1
    offset_angular_velocity: np.ndarray  # [rad/s], base frame
    position: np.ndarray                 # last commanded p_c
    quat: np.ndarray                     # last commanded q_c
    velocity: np.ndarray                 # commanded TCP velocity [m/s]
    angular_velocity: np.ndarray
    tank_level: float                    # [J] (nan without tank)
    tank_passive: bool                   # passive fallback active
    energy: float                        # stored energy of the offset dynamics [J]
    fault: str | None                    # fault of the last step (None = ok)
    limits_active: tuple[str, ...]       # safety limits that acted in the last step


class AdmittanceController:
    """Compliant-frame admittance (eqs. 4.1–4.4) with energy tank and safety limits.

    Parameters
    ----------
    mass, damping, stiffness:
        Translational M_p, D_p, K_p: scalars, (3,) diagonals or symmetric (3, 3) matrices
        [kg], [N s/m], [N/m]. Mass must be positive definite, stiffness PSD; damping may be
        indefinite (variable damping reaches -20 N s/m) — the energy tank keeps it passive.
    rot_mass, rot_damping, rot_stiffness:
        Rotational M_o, D_o, K_o [kg m^2], [N m s/rad], [N m/rad].
    dt:
        Sample time [s].
    tank:
        An :class:`EnergyTank` (default one), or ``None`` to integrate the requested parameters
        whatever they are (not passive!).
    rate_limiter:
        A :class:`RateLimiter` bounding parameter change rates, or ``None`` (default: off, so
        parameters take effect in the step after they are set).
    limits:
        :class:`SafetyLimits`, or ``None`` (default: no motion limits; the control stack
        :class:`~cocarry.control.ControlStack` enables them by default).
    max_force, max_torque:
        Wrench input at or beyond these magnitudes per component [N], [N m] is treated as a
        sensor fault, like NaN/inf: the step returns the last safe command, zeroes the offset
        velocities and records the fault (``fault``, ``n_faults``); the next valid sample resumes.
        Defaults: the UR10e wrist sensor's range (100 N, 10 N m, as
        :class:`cocarry.robot.rtde_safety.SafetyLimits`); a reading at the range end is
        saturated, so it is rejected too.

    Parameters may be replaced between steps with :meth:`set_parameters` or by assigning the
    attributes (``ctrl.damping = D``); the desired pose may change every step.
    """

    def __init__(self, mass, damping, stiffness, rot_mass, rot_damping, rot_stiffness,
                 dt: float = 0.002, *, tank: EnergyTank | None | str = "default",
                 rate_limiter: RateLimiter | None = None, limits: SafetyLimits | None = None,
                 max_force: float = um.FT_FORCE_RANGE, max_torque: float = um.FT_TORQUE_RANGE):
        self.dt = positive(dt, "dt")
        self.tank = EnergyTank() if isinstance(tank, str) and tank == "default" else tank
        if self.tank is not None and not isinstance(self.tank, EnergyTank):
            raise CocarryError("tank: expected an EnergyTank or None")
        self.rate_limiter = rate_limiter
        self.limits = limits
        self.max_force = positive(max_force, "max_force")
        self.max_torque = positive(max_torque, "max_torque")
        self._req: dict[str, np.ndarray] = {}
        self._pending: set[str] = set()
        self._dg: dict = {}
        self.set_parameters(mass=mass, damping=damping, stiffness=stiffness, rot_mass=rot_mass,
                            rot_damping=rot_damping, rot_stiffness=rot_stiffness)
        self._used = dict(self._req)
        self._pending.clear()
        self.reset()

    # -- parameters ---------------------------------------------------------------------------
    def set_parameters(self, **params) -> None:
        """Replace any of mass, damping, stiffness, rot_mass, rot_damping, rot_stiffness.

        Validated here (shape, symmetry, definiteness); they apply from the next :meth:`step`
        (through the rate limiter and the energy tank when present).
        """
        req, pending, dg = self._req, self._pending, self._dg
        for name, value in params.items():
            if name not in _PARAMS:
                raise CocarryError(f"set_parameters: unknown parameter {name!r}")
            if isinstance(value, float) and math.isfinite(value) and (
                    value > 0.0 or (value == 0.0 and name in _ZERO_OK)
                    or name in _INDEFINITE_OK):
                # isotropic fast path (estimators set a scalar every cycle): the same matrix
                # as_matrix3 builds, with its diagonal floats cached for _diag
                v = float(value)
                M = np.array(((v, 0.0, 0.0), (0.0, v, 0.0), (0.0, 0.0, v)))
                dg["r/" + name] = (M, [v, v, v])
            elif type(value) is np.ndarray and value.shape == (3,) and \
                    _diag_ok(name, dl := value.tolist()):
                # diagonal fast path (per-axis estimates every cycle): same matrix as
                # as_matrix3's np.diag(value), validated on plain floats
                M = np.array(((dl[0], 0.0, 0.0), (0.0, dl[1], 0.0), (0.0, 0.0, dl[2])))
                dg["r/" + name] = (M, dl)
            else:
                M = as_matrix3(value, name, positive_definite=name.endswith("mass"),
                               allow_indefinite=name.endswith("damping"))
            req[name] = M
            pending.add(name)

    def __getattr__(self, name):
        if name in _PARAMS:
            return self.__dict__["_req"][name].copy()
        raise AttributeError(name)

    def __setattr__(self, name, value):
        if name in _PARAMS:
            self.set_parameters(**{name: value})
        else:
            super().__setattr__(name, value)

    @property
    def used_parameters_view(self) -> Mapping[str, np.ndarray]:
        """:attr:`used_parameters` without the copies (for per-cycle logging), read-only: a step
        never modifies a dict (or matrix) it has returned, so the view stays the parameters of
        that step. Do not modify the matrices (they are shared with the controller's caches)."""
        return MappingProxyType(self._used)

    @property
    def used_parameters(self) -> dict[str, np.ndarray]:
        """The parameter matrices actually integrated in the last step (after rate limiting
        and the tank's passive fallback)."""
        return {k: v.copy() for k, v in self._used.items()}

    # -- state --------------------------------------------------------------------------------
    def reset(self, position=None, quat=None, desired_position=None, desired_quat=None) -> None:
        """Zero the offsets (compliant frame = desired frame) and refill the tank.

        Optionally start from a given compliant pose ``position`` (3,) [m], ``quat`` (4,)
        [w, x, y, z] (e.g. the measured TCP) with offsets taken relative to a given desired pose
        ``desired_position`` / ``desired_quat`` (these need the matching compliant pose).
        Quaternions are normalised; non-finite values, wrong shapes and zero-norm quaternions
        raise :class:`~cocarry.errors.CocarryError`.
        """
        p_c = None if position is None else as_vector(position, "position", 3).copy()
        q_c = None if quat is None else _unit_quat(quat, "quat")
        p_d = None if desired_position is None else as_vector(desired_position,
                                                              "desired_position", 3)
        q_d = None if desired_quat is None else _unit_quat(desired_quat, "desired_quat")
        if p_d is not None and p_c is None:
            raise CocarryError("desired_position: given without position (offset to what?)")
        if q_d is not None and q_c is None:
            raise CocarryError("desired_quat: given without quat (offset to what?)")
        self.t = 0.0
        self.dp = np.zeros(3) if p_d is None else p_c - p_d
        self.dv = np.zeros(3)
        self.q_cd = np.array([1.0, 0.0, 0.0, 0.0]) if q_d is None else quat_mul(q_c,
                                                                                quat_conj(q_d))
        self.dw = np.zeros(3)
        self.p_c = p_c
        self.q_c = q_c
        self.v_c = np.zeros(3)
        self.w_c = np.zeros(3)
        self._p_d_prev = None
        self._q_d_prev = None
        self.fault: str | None = None
        self.last_fault: str | None = None
        self.n_faults = 0
        self.n_steps = 0
        if self.tank is not None:
            self.tank.reset()

    @property
    def tank_level(self) -> float:
        return float("nan") if self.tank is None else self.tank.level

    def energy(self) -> float:
        """Energy stored in the offset dynamics with the used parameters [J]."""
        u = self._used
        eps = self.q_cd[1:]
        return float(0.5 * self.dv @ u["mass"] @ self.dv + 0.5 * self.dp @ u["stiffness"] @ self.dp
                     + 0.5 * self.dw @ u["rot_mass"] @ self.dw
                     + 2.0 * eps @ u["rot_stiffness"] @ eps)

    def state(self) -> AdmittanceState:
        """A copy of the inspectable state."""
        nan3 = np.full(3, np.nan)
        return AdmittanceState(
            t=self.t, offset_position=self.dp.copy(), offset_velocity=self.dv.copy(),
            offset_quat=self.q_cd.copy(), offset_angular_velocity=self.dw.copy(),
            position=nan3 if self.p_c is None else self.p_c.copy(),
            quat=np.full(4, np.nan) if self.q_c is None else self.q_c.copy(),
            velocity=self.v_c.copy(), angular_velocity=self.w_c.copy(),
            tank_level=self.tank_level,
            tank_passive=False if self.tank is None else self.tank.passive,
            energy=self.energy(), fault=self.fault,
            limits_active=() if self.limits is None else tuple(sorted(self.limits.active)))

    # -- the cycle ----------------------------------------------------------------------------
    def _check_input(self, force, torque, p_d, q_d):
        f = np.asarray(force, dtype=float)
        tq = np.asarray(torque, dtype=float)
        pd = np.asarray(p_d, dtype=float)
        qd = np.asarray(q_d, dtype=float)
        if f.shape != (3,) or tq.shape != (3,) or pd.shape != (3,) or qd.shape != (4,):
            raise CocarryError(
                f"step: expected force (3,), torque (3,), p_d (3,), q_d (4,); got {f.shape}, "
                f"{tq.shape}, {pd.shape}, {qd.shape}")
        # plain-float checks: ~10x cheaper than numpy calls on 3-vectors
        fl, tl, pl, ql = f.tolist(), tq.tolist(), pd.tolist(), qd.tolist()
        fault = None
        fm, tm = self.max_force, self.max_torque
        # NaN fails every comparison, inf fails the range: both end up in the first branch
        if not all(-fm < x < fm for x in fl) or not all(-tm < x < tm for x in tl):
            if all(map(math.isfinite, fl)) and all(map(math.isfinite, tl)):
                fault = (f"wrench out of range (|f| < {fm:g} N, |tau| < {tm:g} N m)")
            else:
                fault = "non-finite wrench"
        pd_ok = all(map(math.isfinite, pl))
        n2 = ql[0] * ql[0] + ql[1] * ql[1] + ql[2] * ql[2] + ql[3] * ql[3]
        qd_ok = 0.25 < n2 < 2.25                # False for NaN/inf too
        if fault is None and not pd_ok:
            fault = "non-finite desired position"
        if fault is None and not qd_ok:
            fault = "invalid desired quaternion"
        if qd_ok and n2 != 1.0:
            g = 1.0 / math.sqrt(n2)
            qd = qd * g
            ql = [x * g for x in ql]
        return f, tq, pd, qd, fault, pd_ok, qd_ok, fl, tl, pl, ql

    def _hold(self, fault, pd, qd, pd_ok, qd_ok):
        self.fault = self.last_fault = fault
        self.n_faults += 1
        if self.p_c is None or self.q_c is None or not _finite(self.p_c.tolist()
                                                               + self.q_c.tolist()):
            if not (pd_ok and qd_ok):
                raise CocarryError(f"step: {fault} before any valid command (nothing to hold)")
            self.p_c, self.q_c = pd.copy(), qd.copy()
        self.dv[:] = 0.0
        self.dw[:] = 0.0
        self.v_c[:] = 0.0
        self.w_c[:] = 0.0
        if pd_ok:
            self.dp = self.p_c - pd
        if qd_ok:
            self.q_cd = quat_mul(self.q_c, quat_conj(qd))
        if not _finite(self.dp.tolist() + self.q_cd.tolist()):    # corrupted offsets
            self.dp = np.zeros(3)
            self.q_cd = np.array([1.0, 0.0, 0.0, 0.0])
        self.t += self.dt
        return self.p_c.copy(), self.q_c.copy()

    def step(self, force, torque, p_d, q_d):
        """Advance one ``dt`` with wrench ``force`` (3,) [N], ``torque`` (3,) [N m] (base frame,
        acting on the compliant frame) and desired pose ``p_d`` (3,), ``q_d`` (4,) [w,x,y,z].

        Returns the compliant pose ``(p_c (3,), q_c (4,))`` in the base frame.
        """
        f, tq, pd, qd, fault, pd_ok, qd_ok, fl, tl, pl, ql = self._check_input(
            force, torque, p_d, q_d)
        if fault is not None:
            return self._hold(fault, pd, qd, pd_ok, qd_ok)
        d = self.__dict__               # plain stores (bypass the parameter __setattr__)
        d["fault"] = None
        h = self.dt
        lim = self.limits
        if lim is not None:
            lim.active.clear()
        if self.p_c is None:
            d["p_c"] = pd + self.dp
        if self.q_c is None:
            d["q_c"] = quat_mul(self.q_cd, qd)

        # parameters: requested -> rate limited -> (tank) used. Only parameters that differ
        # from the used ones ("pending") are touched, so constant parameters cost nothing.
        used = self._used
        pending = self._pending
        if pending:
            par = dict(used)
            rl = self.rate_limiter
            req = self._req
            for k in pending:
                if rl is None:
                    par[k] = req[k]
                else:
                    cur, new = used[k], req[k]
                    cd, nd = self._diag(k, cur), self._diag(k, new)
                    if cd is not None and nd is not None:        # plain-float diagonal path
                        lm = rl.limit_diag(k, cd, nd, h)
                        if lm is None:
                            par[k] = new
                        else:
                            M = np.array(((lm[0], 0.0, 0.0), (0.0, lm[1], 0.0),
                                          (0.0, 0.0, lm[2])))
                            self._dg[k] = (M, lm)
                            par[k] = M
                    else:
                        par[k] = rl.limit(k, cur, new, h)
        else:
            par = used
        pc_prev = self.p_c.tolist()
        f_ext = fl
        sd = 0.0
        if lim is not None:
            ef = lim.reach_force(pc_prev)
            if ef is not None:
                f_ext = [fl[0] + ef[0], fl[1] + ef[1], fl[2] + ef[2]]
            sd = lim.singular_damping_gain()
        st = (self.dp.tolist(), self.dv.tolist(), self.q_cd.tolist(), self.dw.tolist())

        vm, wm = self._trial(par, f_ext, tl, sd)
        if not math.isfinite(vm[0] + vm[1] + vm[2] + wm[0] + wm[1] + wm[2]):
            return self._hold("non-finite admittance state (numerical fault)", pd, qd, True, True)
        tank = self.tank
        fallback = False
        if tank is not None:
            tank_before = (tank.level, tank.passive, tank.n_fallback)
            e_step = self._exchange(vm, wm, par, sd, st)
            if not tank.can_pay(e_step):
                fallback = True
                par = dict(used)
                par["damping"] = passive_projection(par["damping"] if "damping" not in pending
                                                    else self._req["damping"],
                                                    tank.passive_damping)
                par["rot_damping"] = passive_projection(
                    par["rot_damping"] if "rot_damping" not in pending
                    else self._req["rot_damping"], tank.passive_rot_damping)
                vm, wm = self._trial(par, f_ext, tl, sd)
                e_step = self._exchange(vm, wm, par, sd, st)
            tank.update(e_step, fallback)
        if par is not used:
            d["_used"] = par
            req = self._req
            for k in _PARAMS:
                if k in pending or fallback:
                    if par[k] is req[k] or self._same(k, par[k], req[k]):
                        par[k] = req[k]
                        pending.discard(k)
                    else:
                        pending.add(k)

        # integrate (implicit midpoint; exponential map for the orientation offset), in plain
        # floats: ~3x cheaper than numpy on 3-vectors
        dp, dv, qcd, dw = st
        dp_new = [dp[0] + h * vm[0], dp[1] + h * vm[1], dp[2] + h * vm[2]]
        dv_new = [2.0 * vm[0] - dv[0], 2.0 * vm[1] - dv[1], 2.0 * vm[2] - dv[2]]
        q_new = qmul_f(qexp_f(wm, h), qcd)
        n = 1.0 / math.sqrt(q_new[0] ** 2 + q_new[1] ** 2 + q_new[2] ** 2 + q_new[3] ** 2)
        q_new = [q_new[0] * n, q_new[1] * n, q_new[2] * n, q_new[3] * n]
        dw_new = [2.0 * wm[0] - dw[0], 2.0 * wm[1] - dw[1], 2.0 * wm[2] - dw[2]]

        p_c = [pl[0] + dp_new[0], pl[1] + dp_new[1], pl[2] + dp_new[2]]
        q_c = qmul_f(q_new, ql)
        q_prev = self.q_c.tolist()
        if q_c[0] * q_prev[0] + q_c[1] * q_prev[1] + q_c[2] * q_prev[2] + q_c[3] * q_prev[3] < 0:
            q_c = [-q_c[0], -q_c[1], -q_c[2], -q_c[3]]   # keep the output hemisphere continuous
        if lim is not None:
            p_lim, v_c, lim_t = lim.limit_translation(p_c, pc_prev, self.v_c.tolist(), h)
            q_lim, w_c, lim_r = lim.limit_rotation(q_c, q_prev, self.w_c.tolist(), h)
            if lim_t:       # keep the offset state consistent with what was commanded
                v_d = self._desired_velocity(pl, lim)
                p_c = p_lim
                dp_new = [p_c[0] - pl[0], p_c[1] - pl[1], p_c[2] - pl[2]]
                dv_new = [v_c[0] - v_d[0], v_c[1] - v_d[1], v_c[2] - v_d[2]]
            if lim_r:
                w_d = self._desired_angular_velocity(ql, lim)
                q_c = q_lim
                q_new = qmul_f(q_c, qconj_f(ql))
                dw_new = [w_c[0] - w_d[0], w_c[1] - w_d[1], w_c[2] - w_d[2]]
        else:
            inv = 1.0 / h
            v_c = [(p_c[0] - pc_prev[0]) * inv, (p_c[1] - pc_prev[1]) * inv,
                   (p_c[2] - pc_prev[2]) * inv]
            w_c = [x * inv for x in rotvec_f(qmul_f(q_c, qconj_f(q_prev)))]
        if not _finite(p_c + q_c + dv_new + dw_new + q_new + v_c + w_c):
            if tank is not None:                          # the step did not happen
                tank.level, tank.passive, tank.n_fallback = tank_before
            return self._hold("non-finite command (numerical fault)", pd, qd, True, True)
        arr = np.array
        d["dp"], d["dv"], d["q_cd"], d["dw"] = arr(dp_new), arr(dv_new), arr(q_new), arr(dw_new)
        d["p_c"], d["q_c"], d["v_c"], d["w_c"] = arr(p_c), arr(q_c), arr(v_c), arr(w_c)
        d["_p_d_prev"], d["_q_d_prev"] = pl, ql
        d["t"] = self.t + h
        d["n_steps"] = self.n_steps + 1
        return arr(p_c), arr(q_c)

    def _same(self, name, A, B) -> bool:
        """np.array_equal of two parameter matrices, on cached diagonals when both have one."""
        a, b = self._diag(name, A), self._diag(name, B)
        if a is not None and b is not None:
            return a == b
        return bool(np.array_equal(A, B))

    def _diag(self, name, M):
        """Diagonal of a parameter matrix as floats (None if not diagonal), cached per object
        (two slots per parameter: the last one looked up and the last requested one, so a
        parameter changing every cycle never misses)."""
        c = self._dg.get(name)
        if c is not None and c[0] is M:
            return c[1]
        c = self._dg.get("r/" + name)          # the requested matrix (set by set_parameters)
        if c is not None and c[0] is M:
            self._dg[name] = c                  # it becomes the used one: keep it when the
            return c[1]                         # next request replaces the "r/" slot
        dg = diag_or_none(M)
        self._dg[name] = (M, dg)
        return dg

    def _trial(self, par, f_ext, tl, sd):
        """Midpoint velocities (v_mid, w_mid) as float tuples for one step with ``par`` from the
        current offsets (compiled: :func:`cocarry.control._kernels.midpoint_velocities`)."""
        lim = self.limits
        sdt = sd * lim.singular_damping if sd else 0.0
        sdr = sd * lim.singular_rot_damping if sd else 0.0
        r = midpoint_velocities(
            par["mass"], par["damping"], par["stiffness"], par["rot_mass"], par["rot_damping"],
            par["rot_stiffness"], f_ext[0], f_ext[1], f_ext[2], tl[0], tl[1], tl[2], sdt, sdr,
            self.dp, self.dv, self.q_cd, self.dw, self.dt)
        return r[:3], r[3:]

    def _exchange(self, vm, wm, par, sd, st) -> float:
        """Energy the step gives to the tank (> 0) or takes from it (< 0) [J] (see tank.py)."""
        u = self._used
        h = self.dt
        dd, do = self._diag("damping", par["damping"]), self._diag("rot_damping",
                                                                    par["rot_damping"])
        if dd is not None:
            e = dd[0] * vm[0] * vm[0] + dd[1] * vm[1] * vm[1] + dd[2] * vm[2] * vm[2]
        else:
            v = np.array(vm)
            e = float(v @ par["damping"] @ v)
        if do is not None:
            e += do[0] * wm[0] * wm[0] + do[1] * wm[1] * wm[1] + do[2] * wm[2] * wm[2]
        else:
            w = np.array(wm)
            e += float(w @ par["rot_damping"] @ w)
        if sd:
            lim = self.limits
            e += sd * (lim.singular_damping * (vm[0] ** 2 + vm[1] ** 2 + vm[2] ** 2)
                       + lim.singular_rot_damping * (wm[0] ** 2 + wm[1] ** 2 + wm[2] ** 2))
        e *= h
        if par is u:
            return e
        dp, dv, qcd, dw = st
        if par["mass"] is not u["mass"]:
            x = np.array(dv)
            e -= 0.5 * float(x @ (par["mass"] - u["mass"]) @ x)
        if par["stiffness"] is not u["stiffness"]:
            x = np.array(dp)
            e -= 0.5 * float(x @ (par["stiffness"] - u["stiffness"]) @ x)
        if par["rot_mass"] is not u["rot_mass"]:
            x = np.array(dw)
            e -= 0.5 * float(x @ (par["rot_mass"] - u["rot_mass"]) @ x)
        if par["rot_stiffness"] is not u["rot_stiffness"]:
            x = np.array(qcd[1:])
            e -= 2.0 * float(x @ (par["rot_stiffness"] - u["rot_stiffness"]) @ x)
        return e

    def _desired_velocity(self, pl, lim):
        if self._p_d_prev is None:
            return [0.0, 0.0, 0.0]
        o, inv = self._p_d_prev, 1.0 / self.dt
        v = [(pl[0] - o[0]) * inv, (pl[1] - o[1]) * inv, (pl[2] - o[2]) * inv]
        if lim.max_speed is not None:
            n = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
            if n > lim.max_speed:
                v = [x * (lim.max_speed / n) for x in v]
        return v

    def _desired_angular_velocity(self, ql, lim):
        if self._q_d_prev is None:
            return [0.0, 0.0, 0.0]
        w = [x / self.dt for x in rotvec_f(qmul_f(ql, qconj_f(self._q_d_prev)))]
        if lim.max_angular_speed is not None:
            n = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2)
            if n > lim.max_angular_speed:
                w = [x * (lim.max_angular_speed / n) for x in w]
        return w
