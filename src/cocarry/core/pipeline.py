"""The controller of one 500 Hz cycle (thesis Fig. 5.1), backend-independent, compiled.

::

    measured wrench ─► payload compensation ─► low-pass filter ─┬─► intention predictor ─► p_d
                                                                 └─► impedance estimator ─► M̂, D̂, K̂
    (f, τ, p_d, M̂, D̂, K̂) ─► admittance (+ energy tank, safety limits) ─► compliant pose
                         └─► F/T offset guard, faults

:func:`controller_step` reads a :data:`~cocarry.core.state.ROBOT_STATE` array and writes the
compliant pose and everything worth logging (:data:`CYCLE_OUT`); the backend does the rest
(simulation: IK → PD + gravity → physics; real UR10e: servoL). The same compiled function runs
in the simulation's loop (:mod:`cocarry.core.driver`) and in the real robot's loop
(:mod:`cocarry.robot.rtde_loop`, through :class:`cocarry.system.pipeline.Pipeline`).

Stages, in order:

1. **Payload compensation** ``f_c = f − m g (− m a)``, ``τ_c = τ − (R c) × (m g)`` with the
   object's mass ``m`` and centre of mass ``c`` (tool frame); ``a`` is the TCP acceleration
   commanded by the admittance, measured (twice differentiated TCP position), or expected by
   the predictor (``inertia_mode``).
2. **First-order low-pass** of the compensated wrench (``alpha``; the first sample starts it),
   and a **deadband** on the force.
3. **Intention → desired position** ``p_d`` (see :mod:`cocarry.system.pipeline` for why the
   prediction is used as a velocity): ``use = velocity`` moves ``p_d`` by ``gain · lead / H`` per
   cycle (``lead = x̂ − x`` clamped to ``max_lead``), ``rates`` by the predictor's own velocity,
   ``position`` sets ``p_d = x + lead`` (the thesis); ``p_d`` relaxes towards the compliant
   position at ``leak``. Without a predictor ``p_d`` is the start position.
4. **Impedance → admittance parameters**: the estimate's damping (and stiffness / mass if
   enabled) is requested from the admittance when it changed by more than 0.25 N·s/m / 1 %.
5. **Admittance** (:func:`cocarry.core.admittance.admittance_step`).
6. **Faults**: compensated force above ``f_max``, compliant position within ``r_min`` of the base
   z axis, a non-finite output, an admittance input fault, a non-finite wrench or pose, an
   invalid estimate, and the **F/T offset guard** (an offset step of the sensor at rest, or a
   steady force that creeps the robot; both mean "re-zero the sensor").
"""

from __future__ import annotations

import functools
import math
from collections import namedtuple

import numpy as np
from numba import types
from numba.core.registry import CPUDispatcher
from numba.experimental import structref

from .admittance import PARAMS as ADM_P
from .admittance import STATE as ADM_S
from .admittance import admittance_reset, request_parameter
from .est_common import OUT as EST_OUT
from .jit import entry, jit
from .layout import Layout, dyn2, dynamic
from .limits import ACTIVE
from .pred_common import OUT as PRED_OUT
from .quat import quat_to_mat
from .small import dot, fill, mv, norm, put
from .state import ROBOT_STATE

__all__ = ["CONTROLLER", "CYCLE_OUT", "FAULTS", "FUNCTIONS", "INERTIA_MODES", "PIPE_PARAMS",
           "PIPE_STATE", "USE_MODES", "bind_step", "compensate_payload", "controller_reset",
           "controller_step"]

CONTROLLER = namedtuple("CONTROLLER", ["pipe_p", "pipe_s", "pred_p", "pred_s", "est_p",
                                       "est_s", "adm_p", "adm_s"])
"""The controller's arrays: the pipeline's own, the predictor's, the estimator's and the
admittance's (parameters ``*_p`` and state ``*_s`` each)."""

FUNCTIONS = ("pred_step", "pred_reset", "est_step", "est_reset", "adm_step")
"""The controller's entry points (:mod:`cocarry.core.entry`), a plain tuple ``F`` in this order:
the predictor's step and reset, the estimator's step and reset, the admittance's step."""

INERTIA_MODES = {"none": 0, "commanded": 1, "measured": 2, "predicted": 3}
USE_MODES = {"velocity": 0, "position": 1, "rates": 2}

PIPE_PARAMS = Layout(
    "pipeline.params",
    dt=1, payload_mass=1, payload_com=3, payload_inertia=1, inertia_mode=1, gravity=1,
    alpha=1, deadband=1,
    has_predictor=1, use=1, gain=1, max_lead=1, vgain=1, inv_T=1, leak=1,
    has_estimator=1, use_stiffness=1, use_mass=1,
    mass0=3, damping0=3, stiffness0=3,
    f_max=1, r_min=1,
    # F/T offset guard
    guard=1, guard_step_force=1, guard_rest_speed=1, guard_rest_time=1,
    guard_creep=1, guard_creep_time=1, guard_creep_speed=1, guard_steady_force=1,
    guard_min_force=1, guard_calm_acceleration=1, guard_alpha=1, guard_noise_alpha=1,
)
"""Settings (see the module docstring); ``alpha`` the low-pass gain per cycle, ``vgain`` =
``gain / H``, ``inv_T`` = ``1 / (H dt)``, ``leak`` per cycle (``leak · dt``, at most 1);
``*0`` the configured admittance diagonals. Guard: ``guard_step_force`` [N] change of the
raw compensated force (mean of the newest two samples of the ``step_hist`` window minus that of
the older rest; at least six standard deviations of it at rest, ``guard_noise_alpha`` the gain
per cycle of that estimate) while the TCP has been at rest
(speed < ``guard_rest_speed`` [m/s]) for ``guard_rest_time`` [s] and the admittance has not
commanded more than ``guard_calm_acceleration`` [m/s²] over the window (up to the sample before
the newest two: the robot's own acceleration puts the carried object's inertia into the raw
force at once, at "rest" speed); or, with ``guard_creep`` (off by default: a hand carrying at
a steady pace through a damper gives the same signal), for ``guard_creep_time`` [s] a force of
at least ``guard_min_force`` [N] steady within ``guard_steady_force`` [N] while the TCP moves
faster than ``guard_creep_speed``; ``guard_alpha`` the gain of the guard's force average per
cycle."""

PIPE_STATE = Layout(
    "pipeline.state",
    wf=6, wf_on=1, p_c=3, q_d=4, p_d_prev=3, p_start=3,
    x_prev=3, t_prev=1, v_meas=3, a_meas=3, v_prev=3, a_c=3, vhat_prev=3, a_hat=3, x_hat=3,
    sent_mass=3, sent_damping=3, sent_stiffness=3,
    tcp_speed=1, rest_time=1, calm_time=1, ac_prev=1, creep_time=1, f_avg=3, f_dev=1, step_i=1,
    noise_var=3, noise_w=1,
    step_hist=dynamic(2),           # (n, 3): the raw compensated force of the last n cycles
    fault=1, fault_value=3,
)

CYCLE_OUT = Layout(
    "cycle.out",
    p_c=3, q_c=4, p_d=3, force=3, torque=3, adm_mass=3, adm_damping=3, adm_stiffness=3,
    tank=1, speed_limited=1, fault=1, fault_value=3, adm_fault=1, x_hat=3, active=1,
    tcp_speed=1,
)
"""What a cycle computed: the compliant pose; the desired position; the compensated + filtered
force and torque; the diagonals of the admittance parameters used; the tank [J] (NaN without);
``speed_limited`` 1 when the speed or acceleration limit acted; the fault code
(:data:`FAULTS`, 0 = none) with its values; the raw prediction ``x_hat`` (NaN without a
predictor); the active-limit bits; the measured TCP speed [m/s] (low-passed)."""

FAULTS = {1: "force", 2: "radius", 3: "non-finite output", 4: "admittance",
          5: "non-finite input", 6: "invalid estimate", 7: "F/T offset step",
          8: "F/T offset creep"}
"""Fault codes of :func:`controller_step` (``out.fault``); texts in
:mod:`cocarry.system.pipeline`."""

_P = PIPE_PARAMS.ix
_S = PIPE_STATE.ix
_O = CYCLE_OUT.ix
_R = ROBOT_STATE.ix
_AS = ADM_S.ix
_AP = ADM_P.ix
_PO = PRED_OUT.ix
_EO = EST_OUT.ix
_SPEED_BITS = ACTIVE["speed"] | ACTIVE["acceleration"]
_PRED_OUT_SIZE = PRED_OUT.size
_STATE_SIZE = PIPE_STATE.size
_EST_OUT_SIZE = EST_OUT.size


@jit
def compensate_payload(wrench, quat, mass, com, gravity):
    """The wrench (6,) without the weight of a payload of ``mass`` [kg] whose centre of mass is
    ``com`` (tool frame) at the TCP orientation ``quat``: ``f − m g``, ``τ − (R c) × (m g)``
    with ``g = (0, 0, −gravity)`` (the input is the external wrench on the tool, base frame)."""
    w = wrench.copy()
    if mass > 0.0:
        c = mv(quat_to_mat(quat), com)
        mg = gravity * mass
        w[2] += mg
        w[3] += c[1] * mg
        w[4] -= c[0] * mg
    return w


@jit
def controller_reset(C, F, st):
    """Start from the robot's current pose (desired pose = current pose)."""
    p, s = C.pipe_p, C.pipe_s
    hist = dyn2(s, _S.step_hist)
    s[:_S.step_hist] = 0.0                      # every fixed field but the history's header
    s[_S.step_hist + 3:_STATE_SIZE] = 0.0
    fill(hist, 0.0)
    x = st[_R.tcp_position]
    q = st[_R.tcp_quat]
    put(s[_S.q_d], q)
    put(s[_S.p_c], x)
    put(s[_S.x_prev], x)
    s[_S.t_prev] = st[_R.t]
    fill(s[_S.x_hat], np.nan)
    put(s[_S.p_d_prev], x)
    put(s[_S.p_start], x)
    put(s[_S.sent_mass], p[_P.mass0])
    put(s[_S.sent_damping], p[_P.damping0])
    put(s[_S.sent_stiffness], p[_P.stiffness0])
    request_parameter(C.adm_p, C.adm_s, np.int64(0), np.diag(p[_P.mass0]))
    request_parameter(C.adm_p, C.adm_s, np.int64(1), np.diag(p[_P.damping0]))
    request_parameter(C.adm_p, C.adm_s, np.int64(2), np.diag(p[_P.stiffness0]))
    admittance_reset(C.adm_p, C.adm_s, x, q, x, q, np.bool_(True), np.bool_(True))
    if p[_P.has_predictor] != 0.0:
        x0 = x.copy()
        pp, ps = C.pred_p, C.pred_s
        F[1](pp.ctypes, pp.shape[0], ps.ctypes, ps.shape[0], x0.ctypes)
    ep, es = C.est_p, C.est_s
    F[3](ep.ctypes, ep.shape[0], es.ctypes, es.shape[0])


@jit
def _hand_over(C, est):
    """Pass the estimate to the admittance, skipping changes below 0.25 N·s/m / 1 % (changes
    this small do not matter to the controller). Returns False for an invalid estimate
    (non-finite, negative stiffness, non-positive mass): nothing is handed over."""
    p, s = C.pipe_p, C.pipe_s
    d = est[_EO.damping]
    k = est[_EO.stiffness]
    m = est[_EO.mass]
    if not math.isfinite(d.sum() + k.sum() + m.sum()):
        return False
    if p[_P.use_stiffness] != 0.0 and k.min() < 0.0:
        return False
    if p[_P.use_mass] != 0.0 and not m.min() > 0.0:
        return False
    if np.abs(d - s[_S.sent_damping]).max() > 0.25:
        request_parameter(C.adm_p, C.adm_s, np.int64(1), np.diag(d))
        put(s[_S.sent_damping], d)
    if p[_P.use_stiffness] != 0.0:
        tol = 0.01 * (1.0 + np.abs(k).max())
        if np.abs(k - s[_S.sent_stiffness]).max() > tol:
            request_parameter(C.adm_p, C.adm_s, np.int64(2), np.diag(k))
            put(s[_S.sent_stiffness], k)
    if p[_P.use_mass] != 0.0:
        tol = 0.01 * np.abs(m).max()
        if np.abs(m - s[_S.sent_mass]).max() > tol:
            request_parameter(C.adm_p, C.adm_s, np.int64(0), np.diag(m))
            put(s[_S.sent_mass], m)
    return True


@jit
def _guard(p, s, f, w):
    """The F/T offset guard on the filtered force ``f`` and the raw compensated force ``w``
    (both (3,) base frame); returns 7 (offset step at rest), 8 (steady force creeping the robot)
    or 0, with the offending force in ``fault_value``."""
    dt = p[_P.dt]
    hist = dyn2(s, _S.step_hist)
    n = hist.shape[0]
    i = int(s[_S.step_i])
    hist[i] = w
    s[_S.step_i] = (i + 1) % n
    speed = s[_S.tcp_speed]
    code = 0
    if speed < p[_P.guard_rest_speed]:
        s[_S.rest_time] += dt
    else:
        s[_S.rest_time] = 0.0
    # the commanded acceleration two cycles back (before the newest two samples, to which the
    # admittance already responds), and how long it has stayed low
    if s[_S.ac_prev] < p[_P.guard_calm_acceleration]:
        s[_S.calm_time] += dt
    else:
        s[_S.calm_time] = 0.0
    s[_S.ac_prev] = norm(s[_S.a_c])
    # at rest long enough that the window holds no motion, the step test on the RAW force: the
    # mean of the newest two samples minus that of the older rest of the window. A sensor offset
    # step shows in full in the first samples after it, before the admittance has moved the
    # payload (whose inertia, fed back through the sensor, hides the step from the low-passed
    # force within a few cycles); a hand's push rises over ~0.1 s and moves the robot. The
    # threshold is at least 6 standard deviations of this statistic at rest (estimated online,
    # so a noisier sensor or a trembling hand does not stop the run).
    if s[_S.rest_time] > 0.0 and s[_S.calm_time] >= n * dt:
        jump = np.zeros(3)
        for k in range(n):
            if k < 2:
                jump += 0.5 * hist[(i - k) % n]
            else:
                jump -= hist[(i - k) % n] * (1.0 / (n - 2))
        var = s[_S.noise_var]
        if s[_S.rest_time] >= p[_P.guard_rest_time] + n * dt:
            lim = p[_P.guard_step_force]
            if s[_S.noise_w] > 0.0:
                lim = max(lim, 6.0 * math.sqrt(var.sum() / s[_S.noise_w]))
            if norm(jump) > lim:
                put(s[_S.fault_value], jump)
                code = 7
        if code == 0 and s[_S.rest_time] >= n * dt:
            b = p[_P.guard_noise_alpha]      # bias-corrected running mean of jump² per axis
            for a in range(3):
                var[a] += b * (jump[a] * jump[a] - var[a])
            s[_S.noise_w] += b * (1.0 - s[_S.noise_w])
    # steady force (within the band around its running average) while the TCP creeps
    a = p[_P.guard_alpha]
    avg = s[_S.f_avg]
    avg += a * (f - avg)
    dev = f - avg
    s[_S.f_dev] += a * (norm(dev) - s[_S.f_dev])
    steady = s[_S.f_dev] < p[_P.guard_steady_force] and \
        norm(avg) > p[_P.guard_min_force]
    if p[_P.guard_creep] != 0.0 and steady and speed > p[_P.guard_creep_speed]:
        s[_S.creep_time] += dt
    else:
        s[_S.creep_time] = 0.0
    if code == 0 and s[_S.creep_time] > p[_P.guard_creep_time]:
        put(s[_S.fault_value], avg)
        code = 8
    return code


@jit
def controller_step(C, F, st, out):
    """One cycle: the state ``st`` (:data:`ROBOT_STATE`) in, :data:`CYCLE_OUT` into ``out``.
    Returns the fault code (also ``out.fault``; 0 = none)."""
    p, s = C.pipe_p, C.pipe_s
    dt = p[_P.dt]
    x = st[_R.tcp_position].copy()
    wrench = st[_R.wrench]
    fault = 0
    if not math.isfinite(x.sum() + st[_R.tcp_quat].sum() + wrench.sum()):
        fault = 5
        fill(s[_S.fault_value], 0.0)
    # measured TCP speed (low-passed like the wrench) and acceleration, over the time the state's
    # clock advanced: on a robot a package can be stale (the same one read twice: skipped here, it
    # said nothing new) or one can be missed (two periods in one step); dividing by the nominal dt
    # read a slowed loop's steps as 2-3 x the speed, and the F/T guard never saw the robot at rest
    h = st[_R.t] - s[_S.t_prev]
    v_now = s[_S.v_meas].copy()
    if fault == 0 and h > 0.25 * dt:
        v_now = (x - s[_S.x_prev]) / h
        put(s[_S.a_meas], (v_now - s[_S.v_meas]) / h)
        put(s[_S.v_meas], v_now)
        put(s[_S.x_prev], x)
        s[_S.t_prev] = st[_R.t]
        s[_S.tcp_speed] += p[_P.alpha] * (norm(v_now) - s[_S.tcp_speed])
    mode = int(p[_P.inertia_mode])
    if mode == 3:
        acc = s[_S.a_hat]
    elif mode == 2:
        acc = s[_S.a_meas]
    else:
        acc = s[_S.a_c]
    # 1. payload compensation
    m = p[_P.payload_mass]
    w = compensate_payload(wrench, st[_R.tcp_quat], m, p[_P.payload_com], p[_P.gravity])
    if m > 0.0 and p[_P.payload_inertia] != 0.0:
        w[:3] += m * acc
    # 2. filter, deadband
    wf = s[_S.wf]
    if fault == 0:
        if s[_S.wf_on] == 0.0:
            put(wf, w)
            s[_S.wf_on] = 1.0
        else:
            wf += p[_P.alpha] * (w - wf)
    f = wf[:3].copy()
    tau = wf[3:].copy()
    fn2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    db = p[_P.deadband]
    if db > 0.0 and dot(f, f) < db * db:
        fill(f, 0.0)
    if fault == 0 and fn2 > p[_P.f_max] * p[_P.f_max]:
        fault = 1
        s[_S.fault_value][0] = math.sqrt(fn2)
    # 3. intention -> desired position
    p_d = s[_S.p_d_prev].copy()
    if p[_P.has_predictor] == 0.0:
        put(p_d, s[_S.p_start])
    elif fault != 5:
        po = np.zeros(_PRED_OUT_SIZE)
        pp, ps = C.pred_p, C.pred_s
        F[0](pp.ctypes, pp.shape[0], ps.ctypes, ps.shape[0], x.ctypes, f.ctypes, po.ctypes)
        x_hat = po[_PO.x_hat]
        put(s[_S.x_hat], x_hat)
        if math.isfinite(x_hat.sum()) and np.abs(x_hat).sum() <= 1e3:
            lead = x_hat - x
            n2 = dot(lead, lead)
            ml = p[_P.max_lead]
            if n2 > ml * ml:
                lead *= ml / math.sqrt(n2)
            use = int(p[_P.use])
            if use == 1:                    # the thesis: p_d = x̂ (clamped)
                p_d = x + lead
            elif use == 2:                  # the predictor's own current velocity
                p_d = s[_S.p_d_prev] + (p[_P.gain] * dt) * po[_PO.velocity]
            else:
                p_d = s[_S.p_d_prev] + p[_P.vgain] * lead
            if p[_P.leak] != 0.0 and use != 1:
                p_d = p_d + p[_P.leak] * (s[_S.p_c] - p_d)
            if mode == 3 and use == 2:
                put(s[_S.a_hat], p[_P.gain] * po[_PO.acceleration])
            elif mode == 3:                 # derivative of the predicted velocity, low-passed
                v_hat = lead * p[_P.inv_T]
                a_raw = (v_hat - s[_S.vhat_prev]) / dt
                a_hat = s[_S.a_hat]
                a_hat += p[_P.alpha] * (a_raw - a_hat)
                put(s[_S.vhat_prev], v_hat)
    # 4. impedance -> admittance parameters
    if p[_P.has_estimator] != 0.0 and fault != 5:
        eo = np.zeros(_EST_OUT_SIZE)
        ep, es = C.est_p, C.est_s
        F[2](ep.ctypes, ep.shape[0], es.ctypes, es.shape[0], x.ctypes, f.ctypes, eo.ctypes)
        if eo[_EO.valid] != 0.0 and not _hand_over(C, eo):
            if fault == 0:
                fault = 6
                put(s[_S.fault_value], eo[_EO.damping])
    # 5. admittance (+ tank, limits)
    p_c = np.empty(3)
    q_c = np.empty(4)
    ap, as_ = C.adm_p, C.adm_s
    q_d = s[_S.q_d].copy()
    adm_fault = F[4](ap.ctypes, ap.shape[0], as_.ctypes, as_.shape[0], f.ctypes, tau.ctypes,
                     p_d.ctypes, q_d.ctypes, np.inf, p_c.ctypes, q_c.ctypes)
    if adm_fault != 0 and fault == 0:
        fault = 4
    # 6. faults: radius, non-finite output, the F/T offset guard
    if fault == 0 and p_c[0] * p_c[0] + p_c[1] * p_c[1] < p[_P.r_min] * p[_P.r_min]:
        fault = 2
        s[_S.fault_value][:2] = p_c[:2]
    if not math.isfinite(p_c.sum() + q_c.sum()):
        fault = 3
    if p[_P.guard] != 0.0 and fault == 0:
        fault = _guard(p, s, f, w[:3])
    # the commanded acceleration (the payload's inertia in mode 1; the F/T guard)
    v_c = C.adm_s[_AS.v_c]
    put(s[_S.a_c], (v_c - s[_S.v_prev]) / dt)
    put(s[_S.v_prev], v_c)
    put(s[_S.p_c], p_c)
    put(s[_S.p_d_prev], p_d)
    s[_S.fault] = fault
    # the log
    a = C.adm_s
    put(out[_O.p_c], p_c)
    put(out[_O.q_c], q_c)
    put(out[_O.p_d], p_d)
    put(out[_O.force], f)
    put(out[_O.torque], tau)
    used = a[_AS.used]                      # (6, 3, 3) flat: mass, damping, stiffness, ...
    for i in range(3):
        out[_O.adm_mass][i] = used[4 * i]
        out[_O.adm_damping][i] = used[9 + 4 * i]
        out[_O.adm_stiffness][i] = used[18 + 4 * i]
    out[_O.tank] = a[_AS.tank_level] if C.adm_p[_AP.has_tank] != 0.0 else np.nan
    active = int(a[_AS.active])
    out[_O.active] = active
    out[_O.speed_limited] = 1.0 if active & _SPEED_BITS else 0.0
    out[_O.fault] = fault
    put(out[_O.fault_value], s[_S.fault_value])
    out[_O.adm_fault] = adm_fault
    put(out[_O.x_hat], s[_S.x_hat])
    out[_O.tcp_speed] = s[_S.tcp_speed]
    return fault


# ---------------------------------------------------------------- one cycle per Python call
# The real robot's loop calls the step once per 2 ms cycle from Python. Passing the five
# first-class functions ``F`` as an argument costs ~12 µs per call (numba unboxes each one
# through two Python calls and an unpickled signature); a struct holding ``C`` and ``F``, built
# once, unboxes in a pointer copy.


@structref.register
class _BoundType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class _Bound(structref.StructRefProxy):
    """The controller's arrays ``C`` and functions ``F``, held by compiled code."""


structref.define_proxy(_Bound, _BoundType, ["C", "F"])


@jit
def _make_bound(C, F):
    return _Bound(C, F)


@jit
def _bound_step(b, st, out):
    return controller_step(b.C, b.F, st, out)


def bind_step(C, F, st, out):
    """``step(st, out) -> fault code``: :func:`controller_step` of the controller ``C`` with
    the functions ``F``, for arrays of the types of ``st`` and ``out`` (:data:`ROBOT_STATE`,
    :data:`CYCLE_OUT`), at ~2 µs of call overhead instead of ~100 µs for a dispatcher call (which
    resolves the argument types every call). Without numba (``NUMBA_DISABLE_JIT=1``) it calls
    :func:`controller_step` itself."""
    if not isinstance(controller_step, CPUDispatcher):
        return functools.partial(controller_step, C, F)
    b = _make_bound(C, F)
    return functools.partial(entry(_bound_step, b, st, out), b)
