"""The controller of thesis Fig. 5.1, one 500 Hz cycle at a time, backend-independent.

    measured wrench ─► payload compensation ─► low-pass filter ─┬─► intention predictor ─► p_d
                                                                 └─► impedance estimator ─► M̂, D̂, K̂
    (f, τ, p_d, M̂, D̂, K̂) ─► admittance (+ energy tank) ─► safety limits ─► compliant pose

:class:`Pipeline` only reads a :class:`~cocarry.robot.backend.RobotState` and returns the compliant
TCP pose; the backend does the rest (simulation: IK → PD + gravity → plant; real UR10e: servoL).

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import GRAVITY
from ..geometry import quat_to_mat
from .components import make_estimator_or_constant, make_predictor_or_none
from .scenario import Scenario

__all__ = ["CycleOutput", "Pipeline", "PayloadCompensation"]


NONFINITE_OUTPUT = "admittance output is not finite"


def force_fault(fn2: float, f_max: float) -> str:
    """The fault text for a compensated force of squared norm ``fn2`` above ``f_max`` [N]."""
    return f"force {fn2 ** 0.5:.1f} N above limits.max_force {f_max:g} N"


def radius_fault(c0: float, c1: float, r_min: float) -> str:
    """The fault text for a compliant position ``(c0, c1, ·)`` inside ``r_min`` of the base
    z axis."""
    return (f"TCP within {np.hypot(c0, c1):.2f} m of the base axis "
            f"(limits.min_radius {r_min:g} m)")


class PayloadCompensation:
    """Remove the carried object's weight (and optionally its inertial force) from the wrench.

    ``f_c = f − m g − m a``, ``τ_c = τ − (R c) × (m g)`` with ``g = (0, 0, −9.81)``, ``c`` the
    centre of mass in the tool frame and ``a`` the commanded TCP acceleration (if enabled).
    The input is the *external* wrench on the tool (base frame) as read by the backend.
    """

    def __init__(self, mass: float, com_tool, inertia: bool = False):
        self.mass = float(mass)
        self.com = np.asarray(com_tool, float)
        self.inertia = bool(inertia)
        self._w = np.array([0.0, 0.0, -GRAVITY * self.mass])

    def __call__(self, wrench: np.ndarray, R: np.ndarray, acc=None) -> np.ndarray:
        out = wrench.copy()
        m = self.mass
        if m <= 0:
            return out
        # hand-written cross product: np.cross costs ~10 µs per call on (3,) arrays
        c = R @ self.com
        mg = GRAVITY * m
        out[2] += mg                        # f - m g, g = (0, 0, -9.81)
        out[3] -= -c[1] * mg                # tau - c x (0, 0, -m g)
        out[4] -= c[0] * mg
        if self.inertia and acc is not None:
            out[:3] += m * acc
        return out


@dataclass
class CycleOutput:
    """What one cycle computed (for the log)."""

    p_c: np.ndarray
    q_c: np.ndarray
    p_d: np.ndarray
    force: np.ndarray          # compensated + filtered force (3,)
    torque: np.ndarray         # compensated + filtered torque (3,)
    used: dict                 # admittance parameter matrices used this cycle (after the tank;
                               # the controller's read-only view, do not modify)
    tank: float
    speed_limited: bool
    fault: str = ""

    @property
    def mass(self) -> np.ndarray:
        return np.diag(self.used["mass"])

    @property
    def damping(self) -> np.ndarray:
        return np.diag(self.used["damping"])

    @property
    def stiffness(self) -> np.ndarray:
        return np.diag(self.used["stiffness"])



class Pipeline:
    """One scenario's controller. Call :meth:`reset` with the first state, then :meth:`step`."""

    def __init__(self, scenario: Scenario):
        try:
            from ..control import AdmittanceController, EnergyTank, SafetyLimits
        except ImportError:
            from ..control.admittance import AdmittanceController
            from ..control.safety import SafetyLimits
            from ..control.tank import EnergyTank

        self.scenario = sc = scenario
        self.dt = sc.dt
        obj = sc["object"]
        massless = obj["kind"] == "massless"
        self.payload = PayloadCompensation(
            0.0 if (massless or not obj["compensate"]) else obj["mass"],
            [0.0, 0.0, obj["length"] / 2], inertia=obj["compensate_inertia"] != "none")
        self._inertia_mode = obj["compensate_inertia"]
        cutoff = sc["sensor"]["filter_cutoff"]
        self._alpha = 1.0 if cutoff <= 0 else 1.0 - np.exp(-2 * np.pi * cutoff * self.dt)
        self._deadband = sc["sensor"]["deadband"]
        p, e = sc["predictor"], sc["estimator"]
        self.predictor = make_predictor_or_none(p["name"], p["horizon"], self.dt, p["settings"],
                                                scenario=sc)
        self.estimator = make_estimator_or_constant(e["name"], self.dt, e["settings"])
        self._use_k, self._use_m = e["use_stiffness"], e["use_mass"]
        self._gain = p["gain"]
        self._max_lead = p["max_lead"]
        self._max_lead2 = p["max_lead"] ** 2
        # predicted velocity = lead / (H dt); p_d advances by v dt = lead / H per cycle
        self._vgain = p["gain"] / max(p["horizon"], 1)
        self._inv_T = 1.0 / (max(p["horizon"], 1) * self.dt)
        self._leak = min(1.0, p["leak"] * self.dt)
        self._use_position = p["use"] == "position"
        self._use_rates = p["use"] == "rates"
        if self._use_rates and not getattr(self.predictor, "reports_rates", False):
            from ..errors import CocarryError

            raise CocarryError(f"{sc.source}: predictor.use = \"rates\" needs a predictor that "
                               f"reports its velocity (minjerk-rates), not {p['name']!r}")
        a = sc["admittance"]
        self.M0 = np.asarray(a["mass"], float)
        self.D0 = np.asarray(a["damping"], float)
        self.K0 = np.asarray(a["stiffness"], float)
        if self.predictor is None:
            # no intention: the spring would pull the robot back to where it started
            self.K0 = np.zeros(3)
            self._use_k = False
        lim = sc["limits"]
        self.v_max = lim["max_tcp_speed"]
        self.f_max = lim["max_force"]
        self.r_min = lim["min_radius"]
        t = sc["tank"]
        tank = None
        if t["enabled"]:
            tank = EnergyTank(initial=t["initial"], t_min=t["min"], t_max=t["max"],
                              t_enable=t["min"] + 0.1 * (t["max"] - t["min"]))
        limits = SafetyLimits(max_speed=lim["max_tcp_speed"],
                              max_acceleration=lim["max_tcp_acc"],
                              reach_start=lim["workspace_radius"] - 0.15,
                              reach_max=lim["workspace_radius"])
        self.ctrl = AdmittanceController(
            mass=self.M0, damping=self.D0, stiffness=self.K0, rot_mass=a["rot_mass"],
            rot_damping=a["rot_damping"], rot_stiffness=a["rot_stiffness"], dt=self.dt,
            tank=tank, limits=limits, max_force=lim["max_force"], max_torque=1e3)
        self._limits = limits
        self._speed_keys = {"speed", "acceleration"}
        self._inv_dt = 1.0 / self.dt
        self.estimate = None

    # ------------------------------------------------------------------ lifecycle
    def reset(self, state) -> None:
        """Start from the robot's current pose (desired pose = current pose)."""
        self.q_d = np.asarray(state.tcp_quat, float).copy()
        self.p_c = np.asarray(state.tcp_position, float).copy()
        self.q_c = self.q_d.copy()
        self.v_c = np.zeros(3)
        self._v_prev = np.zeros(3)
        self.a_c = np.zeros(3)
        self._vhat_prev = np.zeros(3)
        self._a_hat = np.zeros(3)
        self._x_prev = np.asarray(state.tcp_position, float).copy()
        self.x_hat = np.full(3, np.nan)
        self._v_meas = np.zeros(3)
        self._a_meas = np.zeros(3)
        self._wf = None
        self.ctrl.set_parameters(mass=self.M0, damping=self.D0, stiffness=self.K0)
        self._sent = {"mass": self.M0.copy(), "damping": self.D0.copy(),
                      "stiffness": self.K0.copy()}
        self._sent_f = {k: np.broadcast_to(v, (3,)).tolist() for k, v in self._sent.items()}
        self.ctrl.reset(self.p_c, self.q_c, self.p_c, self.q_d)
        self._p_d_prev = self.p_c.copy()
        self._p_start = self.p_c.copy()
        if self.predictor is not None:
            self.predictor.reset(self.p_c.copy())
        self.estimator.reset()

    # ------------------------------------------------------------------ one cycle
    def _update_impedance(self, est) -> None:
        """Pass the estimate to the admittance, skipping changes below 0.25 N·s/m / 1 %.

        ``AdmittanceController.set_parameters`` validates its matrices (about 45 µs a call on
        this machine), a quarter of the cycle budget; changes this small do not matter to the
        controller, so they are not sent."""
        # plain-float comparisons: numpy reductions on 3-vectors cost ~3 µs each
        sent = self._sent_f
        upd = {}
        d = est.damping
        dl = [float(d[0]), float(d[1]), float(d[2])]
        s = sent["damping"]
        if max(abs(dl[0] - s[0]), abs(dl[1] - s[1]), abs(dl[2] - s[2])) > 0.25:
            upd["damping"] = np.array(dl)
        if self._use_k:
            k = est.stiffness
            kl = [float(k[0]), float(k[1]), float(k[2])]
            s = sent["stiffness"]
            tol = 0.01 * (1.0 + max(abs(kl[0]), abs(kl[1]), abs(kl[2])))
            if max(abs(kl[0] - s[0]), abs(kl[1] - s[1]), abs(kl[2] - s[2])) > tol:
                upd["stiffness"] = np.array(kl)
        if self._use_m:
            m = est.mass
            ml = [float(m[0]), float(m[1]), float(m[2])]
            s = sent["mass"]
            tol = 0.01 * max(abs(ml[0]), abs(ml[1]), abs(ml[2]))
            if max(abs(ml[0] - s[0]), abs(ml[1] - s[1]), abs(ml[2] - s[2])) > tol:
                upd["mass"] = np.array(ml)
        if upd:
            self.ctrl.set_parameters(**upd)
            self._sent.update(upd)
            for key, val in upd.items():
                sent[key] = val.tolist()

    def step(self, state) -> CycleOutput:
        """Compute the compliant pose for this cycle from the measured state."""
        R = quat_to_mat(state.tcp_quat)
        mode = self._inertia_mode
        if mode == "measured":
            x_now = state.tcp_position
            v_now = (x_now - self._x_prev) * self._inv_dt
            self._a_meas = (v_now - self._v_meas) * self._inv_dt
            self._x_prev, self._v_meas = x_now.copy(), v_now
        acc = (self._a_hat if mode == "predicted" else self._a_meas if mode == "measured"
               else self.a_c)
        w = self.payload(state.wrench, R, acc)
        wf = self._wf
        if wf is None:
            wf = self._wf = w
        else:
            wf += self._alpha * (w - wf)
        f = wf[:3].copy()
        tau = wf[3:].copy()
        w0, w1, w2 = w[:3].tolist()          # plain floats: numpy scalars cost ~0.2 µs each op
        fn2 = w0 * w0 + w1 * w1 + w2 * w2
        if self._deadband > 0 and float(f @ f) < self._deadband ** 2:
            f[:] = 0.0
        fault = ""
        if fn2 > self.f_max ** 2:
            fault = force_fault(fn2, self.f_max)
        x = state.tcp_position
        # intention: desired TCP position
        if self.predictor is not None:
            x_hat = self.predictor.step(x, f)
            self.x_hat = x_hat
            h0, h1, h2 = x_hat.tolist()
            if not (h0 == h0 and h1 == h1 and h2 == h2) or abs(h0) + abs(h1) + abs(h2) > 1e3:
                p_d = self._p_d_prev
            else:
                # p_d moves with the predicted velocity (x̂ − x) / (H dt); it is never re-anchored
                # at the measured position (that would integrate the lead every cycle and make
                # the robot chase its own extrapolation, see the module docstring)
                lead = x_hat - x
                n2 = float(lead @ lead)
                if n2 > self._max_lead2:
                    lead *= self._max_lead / n2 ** 0.5
                if self._use_position:      # the thesis: p_d = x̂ (clamped)
                    p_d = x + lead
                elif self._use_rates:       # the predictor's own current velocity
                    p_d = self._p_d_prev + (self._gain * self.dt) * self.predictor.velocity
                else:
                    p_d = self._p_d_prev + self._vgain * lead
                if self._leak and not self._use_position:
                    p_d = p_d + self._leak * (self.p_c - p_d)
                if self._inertia_mode == "predicted" and self._use_rates:
                    self._a_hat = self._gain * self.predictor.acceleration
                elif self._inertia_mode == "predicted":
                    # expected acceleration: derivative of the predicted velocity, low-passed
                    v_hat = lead * self._inv_T
                    a_raw = (v_hat - self._vhat_prev) * self._inv_dt
                    self._a_hat += self._alpha * (a_raw - self._a_hat)
                    self._vhat_prev = v_hat
        else:
            p_d = self._p_start
        # impedance: admittance parameters (through the controller's energy tank)
        est = self.estimator.step(x, f)
        self.estimate = est
        if est is not None:
            self._update_impedance(est)
        ctrl = self.ctrl
        p_c, q_c = ctrl.step(f, tau, p_d, self.q_d)
        limited = bool(self._limits.active & self._speed_keys)
        if ctrl.fault:
            fault = fault or f"admittance fault: {ctrl.fault}"
        c0, c1, c2 = p_c.tolist()
        if c0 * c0 + c1 * c1 < self.r_min ** 2:
            fault = fault or radius_fault(c0, c1, self.r_min)
        # one float sum is finite iff every element is (inf - inf and nan propagate)
        if not math.isfinite(c0 + c1 + c2 + sum(q_c.tolist())):
            fault = NONFINITE_OUTPUT
        if mode == "commanded":     # the commanded acceleration is only needed for this
            v = ctrl.v_c
            self.a_c = (v - self._v_prev) * self._inv_dt
            self._v_prev = v.copy()
        self.p_c, self.q_c = p_c, q_c
        self._p_d_prev = p_d
        return CycleOutput(p_c, q_c, p_d, f, tau, ctrl.used_parameters_view, ctrl.tank_level,
                           limited, fault)
