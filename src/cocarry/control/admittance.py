"""Admittance controller, translation and rotation (thesis eqs. 4.1–4.5): the Python object.

The law, its discretisation, the energy tank and the limits are implemented once, in
:mod:`cocarry.core.admittance` (read its docstring for the equations and the departure from
eq. 4.3 as printed). :class:`AdmittanceController` validates parameters and inputs, owns the
core's parameter and state arrays and calls the core; the 500 Hz pipeline steps the same arrays
in compiled code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_vector, positive
from ..core import admittance as core
from ..core.entry import call_adm_step
from ..errors import CocarryError
from ..robot import ur10e_model as um
from ._math import as_matrix3
from .safety import SafetyLimits
from .tank import EnergyTank, RateLimiter

__all__ = ["AdmittanceController", "AdmittanceState", "critically_damped"]

_PARAMS = core.PARAM_NAMES
_ZERO_OK = frozenset(("stiffness", "rot_stiffness", "damping", "rot_damping"))   # PSD
_INDEFINITE_OK = frozenset(("damping", "rot_damping"))
_P, _S = core.PARAMS, core.STATE


def _unit_quat(q, name: str) -> np.ndarray:
    """A finite (4,) quaternion normalised to unit length; zero norm is an error."""
    q = as_vector(q, name, 4)
    n = float(np.linalg.norm(q))
    if not n > 1e-9:
        raise CocarryError(f"{name}: zero-norm quaternion {q.tolist()}")
    return q / n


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
        Defaults: the UR10e wrist sensor's range (100 N, 10 N m); a reading at the range end is
        saturated, so it is rejected too.

    Parameters may be replaced between steps with :meth:`set_parameters` or by assigning the
    attributes (``ctrl.damping = D``); the desired pose may change every step. :meth:`reset`
    makes the requested parameters the used ones.
    """

    def __init__(self, mass, damping, stiffness, rot_mass, rot_damping, rot_stiffness,
                 dt: float = 0.002, *, tank: EnergyTank | None | str = "default",
                 rate_limiter: RateLimiter | None = None, limits: SafetyLimits | None = None,
                 max_force: float = um.FT_FORCE_RANGE, max_torque: float = um.FT_TORQUE_RANGE):
        d = self.__dict__
        d["dt"] = positive(dt, "dt")
        d["_p"] = _P.new(dt=self.dt)
        d["_s"] = _S.new()
        d["_tank"] = d["_rate_limiter"] = d["_limits"] = None
        self.tank = EnergyTank() if isinstance(tank, str) and tank == "default" else tank
        self.rate_limiter = rate_limiter
        self.limits = limits
        d["max_force"] = positive(max_force, "max_force")
        d["max_torque"] = positive(max_torque, "max_torque")
        _P.set(self._p, "max_force", self.max_force)
        _P.set(self._p, "max_torque", self.max_torque)
        self.set_parameters(mass=mass, damping=damping, stiffness=stiffness, rot_mass=rot_mass,
                            rot_damping=rot_damping, rot_stiffness=rot_stiffness)
        self.reset()

    # -- the settings, packed into the core's parameter array --------------------------------
    @property
    def tank(self) -> EnergyTank | None:
        return self._tank

    @tank.setter
    def tank(self, tank) -> None:
        if tank is not None and not isinstance(tank, EnergyTank):
            raise CocarryError("tank: expected an EnergyTank or None")
        p = self._p
        _P.set(p, "has_tank", tank is not None)
        if tank is not None:
            for key, val in (("tank_initial", tank.initial), ("tank_min", tank.t_min),
                             ("tank_max", tank.t_max), ("tank_enable", tank.t_enable),
                             ("tank_fill", tank.fill_fraction),
                             ("passive_damping", tank.passive_damping),
                             ("passive_rot_damping", tank.passive_rot_damping)):
                _P.set(p, key, val)
            tank._state = self._s
        self.__dict__["_tank"] = tank

    @property
    def rate_limiter(self) -> RateLimiter | None:
        return self._rate_limiter

    @rate_limiter.setter
    def rate_limiter(self, rl) -> None:
        if rl is not None and not isinstance(rl, RateLimiter):
            raise CocarryError("rate_limiter: expected a RateLimiter or None")
        rates = [None if rl is None else getattr(rl, k) for k in _PARAMS]
        _P.set(self._p, "has_rate", [r is not None for r in rates])
        _P.set(self._p, "rate", [0.0 if r is None else r for r in rates])
        self.__dict__["_rate_limiter"] = rl

    @property
    def limits(self) -> SafetyLimits | None:
        return self._limits

    @limits.setter
    def limits(self, lim) -> None:
        if lim is not None and not isinstance(lim, SafetyLimits):
            raise CocarryError("limits: expected SafetyLimits or None")
        (lim or _NO_LIMITS).pack(self._p)
        if lim is not None:
            lim._state = self._s
        self.__dict__["_limits"] = lim

    @property
    def core_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """``(params, state)``: the arrays the compiled cycle steps (shared with this object)."""
        return self._p, self._s

    _s_fault_index = _S.ix.fault

    @property
    def core_entry(self):
        """The C entry point of the admittance step (:mod:`cocarry.core.entry`)."""
        return core.entry_point()

    # -- parameters ---------------------------------------------------------------------------
    def set_parameters(self, **params) -> None:
        """Replace any of mass, damping, stiffness, rot_mass, rot_damping, rot_stiffness.

        Validated here (shape, symmetry, definiteness); they apply from the next :meth:`step`
        (through the rate limiter and the energy tank when present).
        """
        mats = {}
        for name, value in params.items():
            if name not in _PARAMS:
                raise CocarryError(f"set_parameters: unknown parameter {name!r}")
            mats[name] = as_matrix3(value, name, positive_definite=name.endswith("mass"),
                                    allow_indefinite=name.endswith("damping"))
        for name, M in mats.items():
            core.request_parameter(self._p, self._s, _PARAMS.index(name), np.ascontiguousarray(M))

    def __getattr__(self, name):
        if name in _PARAMS:
            return _P.view(self.__dict__["_p"], "req")[_PARAMS.index(name)].copy()
        raise AttributeError(name)

    def __setattr__(self, name, value):
        if name in _PARAMS:
            self.set_parameters(**{name: value})
        else:
            super().__setattr__(name, value)

    @property
    def used_parameters(self) -> dict[str, np.ndarray]:
        """The parameter matrices actually integrated in the last step (after rate limiting
        and the tank's passive fallback), copies."""
        used = _S.view(self._s, "used")
        return {k: used[i].copy() for i, k in enumerate(_PARAMS)}

    # -- state --------------------------------------------------------------------------------
    def reset(self, position=None, quat=None, desired_position=None, desired_quat=None) -> None:
        """Zero the offsets (compliant frame = desired frame), refill the tank and make the
        requested parameters the used ones.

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
        z3, q1 = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
        core.admittance_reset(self._p, self._s, z3 if p_c is None else p_c,
                              q1 if q_c is None else q_c, z3 if p_d is None else p_d,
                              q1 if q_d is None else q_d, p_c is not None and q_c is not None,
                              p_d is not None and q_d is not None)
        s = self._s
        if p_c is not None and q_c is None:             # only the position given
            _S.set(s, "p_c", p_c)
            _S.set(s, "has_pc", 1.0)
            if p_d is not None:
                _S.set(s, "dp", p_c - p_d)
        if q_c is not None and p_c is None:             # only the orientation given
            _S.set(s, "q_c", q_c)
            _S.set(s, "has_qc", 1.0)
            if q_d is not None:
                from ..core.quat import quat_conj, quat_mul

                _S.set(s, "q_cd", quat_mul(q_c, quat_conj(q_d)))

    def _get(self, key):
        return _S.get(self._s, key)

    @property
    def t(self) -> float:
        return self._get("t")

    @property
    def n_steps(self) -> int:
        return int(self._get("n_steps"))

    @property
    def n_faults(self) -> int:
        return int(self._get("n_faults"))

    def _fault_text(self, code: int) -> str | None:
        if code == 0:
            return None
        if code == 2:
            return (f"wrench out of range (|f| < {self.max_force:g} N, "
                    f"|tau| < {self.max_torque:g} N m)")
        return core.FAULTS.get(code, f"fault {code}")

    @property
    def fault(self) -> str | None:
        """The fault of the last step (None = ok)."""
        return self._fault_text(int(self._get("fault")))

    @property
    def last_fault(self) -> str | None:
        """The most recent fault of any step since the reset."""
        return self._fault_text(int(self._get("last_fault")))

    dp = property(lambda self: self._get("dp"), doc="offset p_c - p_d [m]")
    dv = property(lambda self: self._get("dv"), doc="offset velocity [m/s]")
    q_cd = property(lambda self: self._get("q_cd"), doc="orientation offset q_c * q_d^-1")
    dw = property(lambda self: self._get("dw"), doc="angular offset velocity [rad/s]")
    v_c = property(lambda self: self._get("v_c"), doc="commanded TCP velocity [m/s]")
    w_c = property(lambda self: self._get("w_c"), doc="commanded angular velocity [rad/s]")

    @property
    def p_c(self) -> np.ndarray | None:
        """The last commanded position (None before the first)."""
        return self._get("p_c") if self._get("has_pc") else None

    @property
    def q_c(self) -> np.ndarray | None:
        """The last commanded orientation (None before the first)."""
        return self._get("q_c") if self._get("has_qc") else None

    @property
    def tank_level(self) -> float:
        return float("nan") if self.tank is None else self.tank.level

    def energy(self) -> float:
        """Energy stored in the offset dynamics with the used parameters [J]."""
        return float(core.admittance_energy(self._p, self._s))

    def state(self) -> AdmittanceState:
        """A copy of the inspectable state."""
        nan3 = np.full(3, np.nan)
        p_c, q_c = self.p_c, self.q_c
        return AdmittanceState(
            t=self.t, offset_position=self.dp, offset_velocity=self.dv,
            offset_quat=self.q_cd, offset_angular_velocity=self.dw,
            position=nan3 if p_c is None else p_c,
            quat=np.full(4, np.nan) if q_c is None else q_c,
            velocity=self.v_c, angular_velocity=self.w_c, tank_level=self.tank_level,
            tank_passive=False if self.tank is None else self.tank.passive,
            energy=self.energy(), fault=self.fault,
            limits_active=() if self.limits is None else tuple(sorted(self.limits.active)))

    # -- the cycle ----------------------------------------------------------------------------
    def step(self, force, torque, p_d, q_d):
        """Advance one ``dt`` with wrench ``force`` (3,) [N], ``torque`` (3,) [N m] (base frame,
        acting on the compliant frame) and desired pose ``p_d`` (3,), ``q_d`` (4,) [w,x,y,z].

        Returns the compliant pose ``(p_c (3,), q_c (4,))`` in the base frame. A non-finite or
        out-of-range input is a fault (the last safe command is held, :attr:`fault` says why);
        wrong shapes raise :class:`~cocarry.errors.CocarryError`.
        """
        f = np.array(force, dtype=float)
        tq = np.array(torque, dtype=float)
        pd = np.array(p_d, dtype=float)
        qd = np.array(q_d, dtype=float)
        if f.shape != (3,) or tq.shape != (3,) or pd.shape != (3,) or qd.shape != (4,):
            raise CocarryError(
                f"step: expected force (3,), torque (3,), p_d (3,), q_d (4,); got {f.shape}, "
                f"{tq.shape}, {pd.shape}, {qd.shape}")
        w = np.inf if self.limits is None else float(self.limits.manipulability)
        p_out, q_out = np.empty(3), np.empty(4)
        code = call_adm_step(self.core_entry, self._p, self._s, f, tq, pd, qd, w, p_out, q_out)
        if code == core.NOTHING_TO_HOLD:
            raise CocarryError(f"step: {self.last_fault} before any valid command (nothing to "
                               "hold)")
        return p_out, q_out


class _NoLimits(SafetyLimits):
    """Every limit off (what ``limits=None`` packs)."""


_NO_LIMITS = _NoLimits(max_speed=None, max_angular_speed=None, max_acceleration=None,
                       max_angular_acceleration=None, workspace_min=None, workspace_max=None,
                       reach_start=None, inner_start=None, w_threshold=None)
