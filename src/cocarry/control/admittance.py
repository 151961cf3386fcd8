"""Admittance controller, translation and rotation (thesis eqs. 4.1–4.5).

Offsets of the compliant frame ``c`` from the desired frame ``d`` (base frame):

* translation (4.1): ``M_p dv + D_p v + K_p x = f``, ``x = p_c - p_d``, ``v = dx/dt``;
* rotation (4.2–4.3): ``M_o dw + D_o w + K_o* eps_cd = tau`` with ``q_cd = q_c * q_d^-1``,
  ``eps_cd = eta_d eps_c - eta_c eps_d - S(eps_c) eps_d`` (its vector part, the thesis' formula),
  ``K_o* = 2 E(eta_cd, eps_cd) K_o``, ``E = eta I - S(eps)``; ``w = w_c - w_d`` in the base frame;
* the orientation offset is integrated by the exponential map (4.4),
  ``q_cd(t+dt) = exp(dt/2 w) * q_cd(t)``.

Discretisation: implicit midpoint (trapezoidal) rule with the wrench held over the step. For the
linear translational part this is second-order accurate, unconditionally stable for any positive
parameters and conserves/dissipates the stored energy exactly, which the energy tank relies on.
The rotational elastic torque is linearised about the start of the step with
``d(K_o* eps)/dt ~ E K_o E w`` (exact to first order in the angle).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import positive
from ..errors import CocarryError
from ._math import as_matrix3, quat_conj, quat_exp_half, quat_mul, quat_to_rotvec
from .safety import SafetyLimits
from .tank import EnergyTank, RateLimiter, passive_projection

__all__ = ["AdmittanceController", "AdmittanceState", "critically_damped"]

_PARAMS = ("mass", "damping", "stiffness", "rot_mass", "rot_damping", "rot_stiffness")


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
        Wrench input beyond these magnitudes per component [N], [N m] is treated as a sensor
        fault, like NaN/inf: the step returns the last safe command, zeroes the offset
        velocities and records the fault (``fault``, ``n_faults``); the next valid sample resumes.

    Parameters may be replaced between steps with :meth:`set_parameters` or by assigning the
    attributes (``ctrl.damping = D``); the desired pose may change every step.
    """

    def __init__(self, mass, damping, stiffness, rot_mass, rot_damping, rot_stiffness,
                 dt: float = 0.002, *, tank: EnergyTank | None | str = "default",
                 rate_limiter: RateLimiter | None = None, limits: SafetyLimits | None = None,
                 max_force: float = 150.0, max_torque: float = 30.0):
        self.dt = positive(dt, "dt")
        self.tank = EnergyTank() if isinstance(tank, str) and tank == "default" else tank
        if self.tank is not None and not isinstance(self.tank, EnergyTank):
            raise CocarryError("tank: expected an EnergyTank or None")
        self.rate_limiter = rate_limiter
        self.limits = limits
        self.max_force = positive(max_force, "max_force")
        self.max_torque = positive(max_torque, "max_torque")
        self._req: dict[str, np.ndarray] = {}
        self.set_parameters(mass=mass, damping=damping, stiffness=stiffness, rot_mass=rot_mass,
                            rot_damping=rot_damping, rot_stiffness=rot_stiffness)
        self._used = {k: v.copy() for k, v in self._req.items()}
        self._eye = np.eye(3)
        self.reset()

    # -- parameters ---------------------------------------------------------------------------
    def set_parameters(self, **params) -> None:
        """Replace any of mass, damping, stiffness, rot_mass, rot_damping, rot_stiffness.

        Validated here (shape, symmetry, definiteness); they apply from the next :meth:`step`
        (through the rate limiter and the energy tank when present).
        """
        for name, value in params.items():
            if name not in _PARAMS:
                raise CocarryError(f"set_parameters: unknown parameter {name!r}")
            self._req[name] = as_matrix3(value, name, positive_definite=name.endswith("mass"),
                                         allow_indefinite=name.endswith("damping"))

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
    def used_parameters(self) -> dict[str, np.ndarray]:
        """The parameter matrices actually integrated in the last step (after rate limiting
        and the tank's passive fallback)."""
        return {k: v.copy() for k, v in self._used.items()}

    # -- state --------------------------------------------------------------------------------
    def reset(self, position=None, quat=None, desired_position=None, desired_quat=None) -> None:
        """Zero the offsets (compliant frame = desired frame) and refill the tank.

        Optionally start from a given compliant pose (e.g. the measured TCP) with offsets taken
        relative to a given desired pose.
        """
        self.t = 0.0
        self.dp = np.zeros(3)
        self.dv = np.zeros(3)
        self.q_cd = np.array([1.0, 0.0, 0.0, 0.0])
        self.dw = np.zeros(3)
        self.p_c = None if position is None else np.array(position, float)
        self.q_c = None if quat is None else np.array(quat, float) / np.linalg.norm(quat)
        self.v_c = np.zeros(3)
        self.w_c = np.zeros(3)
        self._p_d_prev = None
        self._q_d_prev = None
        if self.p_c is not None and desired_position is not None:
            self.dp = self.p_c - np.asarray(desired_position, float)
        if self.q_c is not None and desired_quat is not None:
            qd = np.asarray(desired_quat, float)
            self.q_cd = quat_mul(self.q_c, quat_conj(qd / np.linalg.norm(qd)))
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
        fault = None
        if not (np.isfinite(f).all() and np.isfinite(tq).all()):
            fault = "non-finite wrench"
        elif np.abs(f).max() > self.max_force or np.abs(tq).max() > self.max_torque:
            fault = (f"wrench out of range (|f| <= {self.max_force:g} N, |tau| <= "
                     f"{self.max_torque:g} N m)")
        pd_ok = bool(np.isfinite(pd).all())
        n = float(np.sqrt(qd @ qd)) if np.isfinite(qd).all() else 0.0
        qd_ok = 0.5 < n < 1.5
        if fault is None and not pd_ok:
            fault = "non-finite desired position"
        if fault is None and not qd_ok:
            fault = "invalid desired quaternion"
        return f, tq, pd, (qd / n if qd_ok else qd), fault, pd_ok, qd_ok

    def _hold(self, fault, pd, qd, pd_ok, qd_ok):
        self.fault = self.last_fault = fault
        self.n_faults += 1
        if self.p_c is None or self.q_c is None:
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
        self.t += self.dt
        return self.p_c.copy(), self.q_c.copy()

    def step(self, force, torque, p_d, q_d):
        """Advance one ``dt`` with wrench ``force`` (3,) [N], ``torque`` (3,) [N m] (base frame,
        acting on the compliant frame) and desired pose ``p_d`` (3,), ``q_d`` (4,) [w,x,y,z].

        Returns the compliant pose ``(p_c (3,), q_c (4,))`` in the base frame.
        """
        f, tq, pd, qd, fault, pd_ok, qd_ok = self._check_input(force, torque, p_d, q_d)
        if fault is not None:
            return self._hold(fault, pd, qd, pd_ok, qd_ok)
        self.fault = None
        h = self.dt
        lim = self.limits
        if lim is not None:
            lim.active.clear()
        if self.p_c is None:
            self.p_c = pd + self.dp
        if self.q_c is None:
            self.q_c = quat_mul(self.q_cd, qd)

        # parameters: requested -> rate limited -> (tank) used
        req, used = self._req, self._used
        if self.rate_limiter is not None:
            par = {k: self.rate_limiter.limit(k, used[k], req[k], h) for k in _PARAMS}
        else:
            par = req
        extra_f = None
        sd = 0.0
        if lim is not None:
            extra_f = lim.reach_force(self.p_c)
            sd = lim.singular_damping_gain()
        f_ext = f if extra_f is None else f + extra_f

        dp, dv, dw, q_cd = self.dp, self.dv, self.dw, self.q_cd
        eta, eps = q_cd[0], q_cd[1:]
        E = eta * self._eye
        E[0, 1] += eps[2]
        E[0, 2] -= eps[1]
        E[1, 0] -= eps[2]
        E[1, 2] += eps[0]
        E[2, 0] += eps[1]
        E[2, 1] -= eps[0]                        # E = eta I - S(eps)

        def trial(M, D, K, Mo, Do, Ko):
            if sd:
                D = D + (sd * lim.singular_damping) * self._eye
                Do = Do + (sd * lim.singular_rot_damping) * self._eye
            A = (2.0 / h) * M + D + (0.5 * h) * K
            v_mid = np.linalg.solve(A, f_ext - K @ dp + (2.0 / h) * (M @ dv))
            tau_el = 2.0 * (E @ (Ko @ eps))
            Ao = (2.0 / h) * Mo + Do + (0.5 * h) * (E @ Ko @ E)
            w_mid = np.linalg.solve(Ao, tq - tau_el + (2.0 / h) * (Mo @ dw))
            return v_mid, w_mid, D, Do

        M, D, K = par["mass"], par["damping"], par["stiffness"]
        Mo, Do, Ko = par["rot_mass"], par["rot_damping"], par["rot_stiffness"]
        v_mid, w_mid, Dt, Dot = trial(M, D, K, Mo, Do, Ko)
        tank = self.tank
        if tank is not None:
            e_step = self._exchange(v_mid, w_mid, Dt, Dot, M, K, Mo, Ko)
            fallback = not tank.can_pay(e_step)
            if fallback:
                M, K, Mo, Ko = used["mass"], used["stiffness"], used["rot_mass"], \
                    used["rot_stiffness"]
                D = passive_projection(D, tank.passive_damping)
                Do = passive_projection(Do, tank.passive_rot_damping)
                v_mid, w_mid, Dt, Dot = trial(M, D, K, Mo, Do, Ko)
                e_step = self._exchange(v_mid, w_mid, Dt, Dot, M, K, Mo, Ko)
            tank.update(e_step, fallback)
        if par is req:
            self._used = {"mass": M, "damping": D, "stiffness": K, "rot_mass": Mo,
                          "rot_damping": Do, "rot_stiffness": Ko}
        else:
            used.update(mass=M, damping=D, stiffness=K, rot_mass=Mo, rot_damping=Do,
                        rot_stiffness=Ko)

        # integrate (implicit midpoint; exponential map for the orientation offset)
        dp_new = dp + h * v_mid
        dv_new = 2.0 * v_mid - dv
        q_new = quat_mul(quat_exp_half(w_mid, h), q_cd)
        q_new /= np.sqrt(q_new @ q_new)
        dw_new = 2.0 * w_mid - dw

        p_c = pd + dp_new
        q_c = quat_mul(q_new, qd)
        if q_c @ self.q_c < 0:                    # keep the output hemisphere continuous
            q_c = -q_c
        if lim is not None:
            p_lim, v_c, lim_t = lim.limit_translation(p_c, self.p_c, self.v_c, h)
            q_lim, w_c, lim_r = lim.limit_rotation(q_c, self.q_c, self.w_c, h)
            if lim_t:       # keep the offset state consistent with what was commanded
                v_d = self._desired_velocity(pd, lim)
                p_c = p_lim
                dp_new = p_c - pd
                dv_new = v_c - v_d
            if lim_r:
                w_d = self._desired_angular_velocity(qd, lim)
                q_c = q_lim
                q_new = quat_mul(q_c, quat_conj(qd))
                dw_new = w_c - w_d
        else:
            v_c = (p_c - self.p_c) / h
            w_c = quat_to_rotvec(quat_mul(q_c, quat_conj(self.q_c))) / h
        self.dp, self.dv, self.q_cd, self.dw = dp_new, dv_new, q_new, dw_new
        self.p_c, self.q_c, self.v_c, self.w_c = p_c, q_c, v_c, w_c
        self._p_d_prev, self._q_d_prev = pd, qd
        self.t += h
        self.n_steps += 1
        return p_c.copy(), q_c.copy()

    def _exchange(self, v_mid, w_mid, D, Do, M, K, Mo, Ko) -> float:
        """Energy the step gives to the tank (> 0) or takes from it (< 0) [J] (see tank.py)."""
        u = self._used
        dp, dv, dw, eps = self.dp, self.dv, self.dw, self.q_cd[1:]
        h = self.dt
        e = h * float(v_mid @ D @ v_mid + w_mid @ Do @ w_mid)
        if M is not u["mass"]:
            e -= 0.5 * float(dv @ (M - u["mass"]) @ dv)
        if K is not u["stiffness"]:
            e -= 0.5 * float(dp @ (K - u["stiffness"]) @ dp)
        if Mo is not u["rot_mass"]:
            e -= 0.5 * float(dw @ (Mo - u["rot_mass"]) @ dw)
        if Ko is not u["rot_stiffness"]:
            e -= 2.0 * float(eps @ (Ko - u["rot_stiffness"]) @ eps)
        return e

    def _desired_velocity(self, pd, lim):
        if self._p_d_prev is None:
            return np.zeros(3)
        v = (pd - self._p_d_prev) / self.dt
        if lim.max_speed is not None:
            n = float(np.sqrt(v @ v))
            if n > lim.max_speed:
                v *= lim.max_speed / n
        return v

    def _desired_angular_velocity(self, qd, lim):
        if self._q_d_prev is None:
            return np.zeros(3)
        w = quat_to_rotvec(quat_mul(qd, quat_conj(self._q_d_prev))) / self.dt
        if lim.max_angular_speed is not None:
            n = float(np.sqrt(w @ w))
            if n > lim.max_angular_speed:
                w *= lim.max_angular_speed / n
        return w
