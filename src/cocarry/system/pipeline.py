"""The controller of thesis Fig. 5.1, one 500 Hz cycle at a time, backend-independent.

    measured wrench ─► payload compensation ─► low-pass filter ─┬─► intention predictor ─► p_d
                                                                 └─► impedance estimator ─► M̂, D̂, K̂
    (f, τ, p_d, M̂, D̂, K̂) ─► admittance (+ energy tank) ─► safety limits ─► compliant pose

:class:`Pipeline` only reads a :class:`~cocarry.robot.backend.RobotState` and returns the compliant
TCP pose; the backend does the rest (simulation: IK → PD + gravity → plant; real UR10e: servoL).
The cycle itself is :func:`cocarry.core.pipeline.controller_step` (compiled, and the same function
the simulation's loop runs); this class builds its arrays from a scenario and calls it.

Conventions: everything in the base frame; ``p_d`` is the *desired* TCP position of the
admittance law ``M Δp̈ + D Δṗ + K Δp = f`` with ``Δp = p_c − p_d`` (thesis eq. 4.1).

How the intention enters. The thesis set ``p_d = x̂`` (the ARX prediction ``H`` samples ahead) but
only ran it open loop, on a recorded force. In closed loop the predictor's input is the robot's
own position ``x``; a predictor that extrapolates the robot's own response (the ARX) gives
``x̂ ≈ x + v·H·dt`` and ``p_c = p_d + Δp ≈ x + v·H·dt + Δp``: every cycle the robot is sent
``v·H·dt`` ahead of where it is, reaches it and is sent ahead again — an integrator of the lead
that runs away when ``H·dt`` exceeds the PD lag (a few ms; ``H = 50`` is 100 ms;
``scenarios/thesis_ch6_literal.toml`` diverges, ``docs/system.md``). By default we therefore
use the prediction as what it can safely provide, the human's *predicted velocity*
``v̂ = (x̂ − x) / (H dt)``: ``p_d`` advances by ``gain · v̂ · dt`` per cycle and is never
re-anchored at ``x``. The admittance's damping then acts on ``ṗ_c − gain·v̂`` instead of on the
absolute velocity, i.e. the robot stops resisting motion the predictor expects. ``p_d`` also
relaxes towards the compliant position at ``predictor.leak`` (1/s), so that the spring ``K``
holds no steady force once the motion is over (without it, any prediction error accumulates in
``p_d − p_c`` and the human ends up holding ``K`` times it). The lead is
clamped to ``predictor.max_lead``. ``predictor.use = "position"`` restores the thesis'
``p_d = x̂`` (clamped) for comparison. Without a predictor (``none``) the spring has no meaningful
anchor: ``K = 0``, ``p_d`` = the start position, and the robot is a mass-damper driven by the
human.

Speed: the admittance's command is limited to ``limits.max_tcp_speed · (1 − speed_margin)``;
the margin is what the joint PD's (or the UR's servoL's) tracking lag needs so that the
*measured* TCP speed stays within ``max_tcp_speed`` (the robot's safety system checks the
measured one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import GRAVITY
from ..core import pipeline as core
from ..core.state import ROBOT_STATE
from .components import make_estimator_or_constant, make_predictor_or_none
from .scenario import Scenario

__all__ = ["CycleOutput", "PayloadCompensation", "Pipeline", "fault_text"]

_O = core.CYCLE_OUT
_R = ROBOT_STATE


class PayloadCompensation:
    """Remove the carried object's weight from the wrench (the pipeline's first stage,
    :func:`cocarry.core.pipeline.compensate_payload`): ``f_c = f − m g``,
    ``τ_c = τ − (R c) × (m g)`` with ``g = (0, 0, −9.81)`` and ``c`` the centre of mass in the tool
    frame. The input is the *external* wrench on the tool (base frame) as read by the backend."""

    def __init__(self, mass: float, com_tool):
        self.mass = float(mass)
        self.com = np.array(com_tool, dtype=float)

    def __call__(self, wrench, quat) -> np.ndarray:
        """Compensated wrench (6,) for the TCP orientation ``quat`` ``[w, x, y, z]``."""
        return core.compensate_payload(np.array(wrench, dtype=float),
                                       np.array(quat, dtype=float), self.mass, self.com,
                                       GRAVITY)


@dataclass
class CycleOutput:
    """What one cycle computed (for the log)."""

    p_c: np.ndarray
    q_c: np.ndarray
    p_d: np.ndarray
    force: np.ndarray          # compensated + filtered force (3,)
    torque: np.ndarray         # compensated + filtered torque (3,)
    mass: np.ndarray           # admittance parameters used this cycle (diagonals, after the tank)
    damping: np.ndarray
    stiffness: np.ndarray
    tank: float
    speed_limited: bool
    x_hat: np.ndarray          # the raw prediction (NaN without a predictor)
    tcp_speed: float           # measured TCP speed [m/s], low-passed
    fault: str = ""


def fault_text(code: int, v: np.ndarray, adm_code: int, pipeline: Pipeline) -> str:
    """The message of the controller's fault ``code`` (:data:`cocarry.core.pipeline.FAULTS`)
    with its values ``v`` (3,) and the admittance's own fault code ('' when ``code`` is 0)."""
    if code == 0:
        return ""
    if code == 1:
        return f"force {v[0]:.1f} N above limits.max_force {pipeline.f_max:g} N"
    if code == 2:
        return (f"TCP within {math.hypot(v[0], v[1]):.2f} m of the base axis "
                f"(limits.min_radius {pipeline.r_min:g} m)")
    if code == 3:
        return "admittance output is not finite"
    if code == 4:
        return "admittance fault: " + (pipeline.ctrl._fault_text(adm_code) or "?")
    if code == 5:
        return "non-finite robot state (pose or wrench)"
    if code == 6:
        return (f"the estimator gave an invalid estimate (damping {np.round(v, 3).tolist()} "
                "N·s/m, or a negative stiffness / non-positive mass)")
    if code == 7:
        return (f"F/T offset changed: the force jumped by {np.linalg.norm(v):.1f} N within "
                f"{pipeline.guard_window * 1e3:.0f} ms with the robot at rest: re-zero the "
                "sensor (hands off the tool, restart the run)")
    if code == 8:
        return (f"F/T offset changed: a steady force of {np.linalg.norm(v):.1f} N has moved the "
                "robot for more than the creep time: re-zero the sensor (hands off the tool, "
                "restart the run)")
    return f"fault {code}"


class Pipeline:
    """One scenario's controller. Call :meth:`reset` with the first state, then :meth:`step`.

    ``controller``: the :data:`cocarry.core.pipeline.CONTROLLER` arrays (what the compiled
    loop steps; shared with this object, its predictor, estimator and ``ctrl``); ``functions``
    their entry points (:data:`cocarry.core.pipeline.FUNCTIONS`)."""

    def __init__(self, scenario: Scenario):
        from ..control import AdmittanceController, EnergyTank, SafetyLimits
        from ..errors import CocarryError

        self.scenario = sc = scenario
        self.dt = dt = sc.dt
        obj = sc["object"]
        massless = obj["kind"] == "massless"
        m_pay = 0.0 if (massless or not obj["compensate"]) else obj["mass"]
        self.payload = PayloadCompensation(m_pay, [0.0, 0.0, obj["length"] / 2])
        cutoff = sc["sensor"]["filter_cutoff"]
        alpha = 1.0 if cutoff <= 0 else 1.0 - np.exp(-2 * np.pi * cutoff * dt)
        p, e = sc["predictor"], sc["estimator"]
        self.predictor = make_predictor_or_none(p["name"], p["horizon"], dt, p["settings"],
                                                scenario=sc)
        self.estimator = make_estimator_or_constant(e["name"], dt, e["settings"])
        if p["use"] == "rates" and not getattr(self.predictor, "reports_rates", False):
            raise CocarryError(f"{sc.source}: predictor.use = \"rates\" needs a predictor that "
                               f"reports its velocity (minjerk-rates, oracle), not "
                               f"{p['name']!r}")
        a = sc["admittance"]
        K0 = np.asarray(a["stiffness"], float)
        use_k = e["use_stiffness"]
        if self.predictor is None:
            # no intention: the spring would pull the robot back to where it started
            K0, use_k = np.zeros(3), False
        lim = sc["limits"]
        self.f_max, self.r_min = lim["max_force"], lim["min_radius"]
        t = sc["tank"]
        tank = None
        if t["enabled"]:
            tank = EnergyTank(initial=t["initial"], t_min=t["min"], t_max=t["max"],
                              t_enable=t["min"] + 0.1 * (t["max"] - t["min"]))
        limits = SafetyLimits(max_speed=lim["max_tcp_speed"] * (1.0 - lim["speed_margin"]),
                              max_acceleration=lim["max_tcp_acc"],
                              reach_start=lim["workspace_radius"] - 0.15,
                              reach_max=lim["workspace_radius"])
        self.ctrl = AdmittanceController(
            mass=np.asarray(a["mass"], float), damping=np.asarray(a["damping"], float),
            stiffness=K0, rot_mass=a["rot_mass"], rot_damping=a["rot_damping"],
            rot_stiffness=a["rot_stiffness"], dt=dt, tank=tank, limits=limits,
            max_force=lim["max_force"], max_torque=1e3)
        H = max(p["horizon"], 1)
        g = sc["guard"]
        n_hist = max(4, int(round(g["step_window"] / dt)))
        self.guard_window = n_hist * dt
        self._p = core.PIPE_PARAMS.new(
            dt=dt, payload_mass=m_pay, payload_com=self.payload.com,
            payload_inertia=m_pay > 0 and obj["compensate_inertia"] != "none",
            inertia_mode=core.INERTIA_MODES[obj["compensate_inertia"]], gravity=GRAVITY,
            alpha=alpha, deadband=sc["sensor"]["deadband"],
            has_predictor=self.predictor is not None, use=core.USE_MODES[p["use"]],
            gain=p["gain"], max_lead=p["max_lead"], vgain=p["gain"] / H, inv_T=1.0 / (H * dt),
            leak=min(1.0, p["leak"] * dt),
            has_estimator=e["name"] != "constant", use_stiffness=use_k, use_mass=e["use_mass"],
            mass0=a["mass"], damping0=a["damping"], stiffness0=K0,
            f_max=lim["max_force"], r_min=lim["min_radius"],
            guard=g["enabled"], guard_step_force=g["step_force"],
            guard_rest_speed=g["rest_speed"], guard_rest_time=g["rest_time"],
            guard_creep=g["creep"], guard_creep_time=g["creep_time"],
            guard_creep_speed=g["creep_speed"], guard_steady_force=g["steady_force"],
            guard_min_force=g["min_force"], guard_calm_acceleration=g["calm_acceleration"],
            guard_alpha=1.0 - np.exp(-dt / 0.2), guard_noise_alpha=1.0 - np.exp(-dt / 1.0))
        self._s = core.PIPE_STATE.new(step_hist=(n_hist, 3))
        pred = self.predictor if self.predictor is not None else _NoPredictor()
        self.controller = core.CONTROLLER(self._p, self._s, *pred.core_arrays,
                                          *self.estimator.core_arrays, *self.ctrl.core_arrays)
        self.functions = (*pred.core_entries, *self.estimator.core_entries, self.ctrl.core_entry)
        self._st = _R.new()
        self._out = _O.new()
        self.estimate = None
        # the compiled step bound to these arrays, made on the first step() (a dispatcher call
        # would resolve the argument types every cycle: ~100 µs of the real robot's 2 ms; the
        # simulation's loop never calls step(), and binding compiles 1.4 s more when cold)
        self._step = None

    # ------------------------------------------------------------------ lifecycle
    def reset(self, state) -> None:
        """Start from the robot's current pose (desired pose = current pose)."""
        self._state_array(state)
        core.controller_reset(self.controller, self.functions, self._st)

    def _state_array(self, state) -> np.ndarray:
        st = self._st
        st[_R.ix.t] = state.t
        st[_R.ix.q] = state.q
        st[_R.ix.qd] = state.qd
        st[_R.ix.tcp_position] = state.tcp_position
        st[_R.ix.tcp_quat] = state.tcp_quat
        st[_R.ix.wrench] = state.wrench
        return st

    @property
    def x_hat(self) -> np.ndarray:
        """The last raw prediction (NaN without a predictor)."""
        return core.PIPE_STATE.get(self._s, "x_hat")

    # ------------------------------------------------------------------ one cycle
    def step(self, state) -> CycleOutput:
        """Compute the compliant pose for this cycle from the measured state."""
        if self._step is None:
            self._step = core.bind_step(self.controller, self.functions, self._st, self._out)
        self._step(self._state_array(state), self._out)
        o = self._out.copy()          # one copy; the fields are views of it (cheap on a robot)
        ix = _O.ix
        return CycleOutput(p_c=o[ix.p_c], q_c=o[ix.q_c], p_d=o[ix.p_d], force=o[ix.force],
                           torque=o[ix.torque], mass=o[ix.adm_mass],
                           damping=o[ix.adm_damping], stiffness=o[ix.adm_stiffness],
                           tank=float(o[ix.tank]), speed_limited=bool(o[ix.speed_limited]),
                           x_hat=o[ix.x_hat], tcp_speed=float(o[ix.tcp_speed]),
                           fault=fault_text(int(o[ix.fault]), o[ix.fault_value],
                                            int(o[ix.adm_fault]), self))

    def last_fault_text(self) -> str:
        """The message of the fault of the last cycle ('' if none)."""
        S = core.PIPE_STATE
        return fault_text(int(S.get(self._s, "fault")), S.get(self._s, "fault_value"),
                          int(self.ctrl.core_arrays[1][self.ctrl._s_fault_index]), self)


class _NoPredictor:
    """Placeholder arrays when the scenario has no predictor (``has_predictor`` is 0)."""

    def __init__(self):
        from ..intention.baselines import HoldPosition

        self._hold = HoldPosition(1)

    @property
    def core_arrays(self):
        return self._hold.core_arrays

    @property
    def core_entries(self):
        return self._hold.core_entries
