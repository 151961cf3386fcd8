"""The compiled 500 Hz loop: :func:`run_scenario`'s cycle, whole, inside numba.

Why: the Python loop (:func:`cocarry.system.runner.run_scenario` driving
:class:`~cocarry.system.pipeline.Pipeline`, :class:`~cocarry.robot.sim_backend.SimBackend` and
:class:`~cocarry.system.world.HumanCoupling`) costs ~180 µs per 2 ms cycle on the project's
machine, almost all of it Python and numpy call overhead on 3-vectors; issue #6 asks for a
real-time factor of 50 (40 µs per cycle). This module runs the same cycle in one compiled
function: the physics is the same MuJoCo C library on the same ``mjData``, and each part is a
compiled mirror of its Python class, kept equal to it bit for bit by a replay test:

* ``SimBackend`` + ``HumanCoupling``: :mod:`cocarry.robot._sim_kernel`
  (``tests/robot/test_sim_kernel.py``);
* ``WindowedARX`` (``arx-thesis``): :mod:`cocarry.intention._arx_kernel`
  (``tests/intention/test_arx_kernel.py``);
* ``MinJerkPredictor`` / ``MinJerkRates`` (``minjerk``, ``minjerk-rates``):
  :mod:`cocarry.intention._minjerk_kernel` (``tests/intention/test_minjerk_kernel.py``);
* ``VariableDamping``: :mod:`cocarry.impedance._vd_kernel` (``tests/impedance/test_vd_kernel.py``);
* ``AdmittanceController`` + the pipeline's parameter hand-over:
  :mod:`cocarry.control._admittance_kernel` (``tests/control/test_admittance_kernel.py``);
* the rest of ``Pipeline.step`` (payload compensation, filter, desired position, faults) and
  the loop itself: this module (``tests/system/test_engine.py``: whole runs, every logged
  signal equal to the Python loop's).

The Python classes stay the reference implementation and the only one for every configuration
the kernels do not cover: :func:`unsupported` names the first part of a scenario that has no
compiled mirror, and ``run_scenario(engine="auto")`` then runs the Python loop. Covered: the
predictors ``arx-thesis`` / ``minjerk`` / ``minjerk-rates`` / ``none``, the estimators
``variable-damping`` / ``constant``, ``predictor.use = "velocity"`` (and ``"rates"`` with
``minjerk-rates``), ``object.compensate_inertia = "none"`` / ``"predicted"`` (both of
``Pipeline.step``'s ``_a_hat`` branches: the predictor's acceleration with ``use = "rates"``,
the low-passed derivative of the predicted velocity otherwise), a human without parameter
changes, no joint-acceleration feed-forward. A change to a Python class must be made
to its mirror too; the replay tests fail otherwise (the full-run test compares the whole log of
two scenarios with the Python loop, bit for bit).

The loop runs in chunks of cycles (a progress report between chunks); all state lives in the
packed arrays, so a chunk boundary changes nothing.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import types

from .. import GRAVITY
from .._mujoco_c import ddot as _ddot
from .._mujoco_c import mju_quat2Mat, numpy_gemv_args
from ..control import _admittance_kernel as ak
from ..core.jit import jit
from ..errors import CocarryError
from ..impedance import _vd_kernel as vk
from ..intention import _arx_kernel as xk
from ..intention import _minjerk_kernel as mk
from ..robot import _sim_kernel as sk
from .runner import LOG_LAYOUT

__all__ = ["CompiledLoopUnavailable", "run_compiled", "unsupported"]

# numpy's ``a @ b`` of two vectors is its BLAS's ddot (fused multiply-adds in OpenBLAS's order
# for this CPU, not a hand-written loop's rounding): _ddot is that same function
_clock_gettime = types.ExternalFunction("clock_gettime", types.int32(types.int32, types.voidptr))
_CLOCK_MONOTONIC = 1

# --- log columns: t, then LOG_LAYOUT in order (what CycleRecorder allocates) ------------------
_COLS: dict[str, int] = {}
_c = 1
for _name, _cols in LOG_LAYOUT.items():
    _COLS[_name] = _c
    _c += len(_cols)
N_COLS = _c
L_TCP, L_FORCE, L_QUAT, L_TORQUE, L_Q = (_COLS[k] for k in ("tcp", "force", "tcp_quat",
                                                              "torque", "q"))
L_WRAW, L_PC, L_QC, L_PD, L_XHAT, L_QIK = (_COLS[k] for k in ("wrench_raw", "p_c", "q_c", "p_d",
                                                              "x_hat", "q_ik"))
L_HAND, L_HINT, L_FH = _COLS["hand"], _COLS["hand_intended"], _COLS["human_force"]
L_M, L_D, L_K = _COLS["adm_mass"], _COLS["adm_damping"], _COLS["adm_stiffness"]
L_TANK, L_LIM, L_US = _COLS["tank"], _COLS["speed_limited"], _COLS["ctrl_us"]

# --- the pipeline glue's constants (fpar) and state (fstate) ---------------------------------
G_MASS, G_COM, G_ALPHA, G_DEADBAND2, G_FMAX2, G_MG = 0, 1, 4, 5, 6, 7
G_MAXLEAD, G_MAXLEAD2, G_VGAIN, G_LEAK, G_RMIN2, G_HALF = 8, 9, 10, 11, 12, 13
G_HAS_EST, G_DEADBAND = 14, 15
# predictor kind (P_*; P_NONE: no predictor), use = "rates", payload adds m * a_hat
# (compensate_inertia on, m > 0), compensate_inertia = "predicted", gain, gain * dt,
# 1 / (H dt), 1 / dt
G_KIND, G_RATES, G_INERTIA, G_PREDICTED, G_GAIN, G_GAIN_DT, G_INV_T, G_INV_DT = range(16, 24)
N_G = 24
P_NONE, P_ARX, P_MINJERK = 0, 1, 2
# state: wf (6), wf started, p_c (3), p_d_prev (3), p_start (3), q_d (4), last fn2, x_hat (3),
# the (x, f) the predictor / estimator rejected (6) and the estimate (mass, damping, stiffness:
# 9) the admittance's hand-over rejected (for the Python exceptions' messages), then the
# pipeline's _a_hat (3) and _vhat_prev (3)
Z_WF, Z_WF_ON, Z_PC, Z_PDP, Z_PSTART, Z_QD, Z_FN2, Z_XHAT, Z_BAD = 0, 6, 7, 10, 13, 16, 20, 21, 24
Z_EST, Z_AHAT, Z_VHATP = 30, 39, 42
N_Z = 45

# --- codes returned by the loop (besides the admittance's ak.F_* and < 0 errors) -------------
R_OK = 0
R_FORCE = 1 << 8            # compensated force above limits.max_force
R_RADIUS = 2 << 8           # TCP too close to the base axis
R_NONFINITE = 3 << 8        # admittance output not finite
R_ADMITTANCE = 4 << 8       # + ak.F_* code: admittance fault
R_PHYSICS = 5 << 8          # physics diverged
R_PRED_INPUT = 6 << 8       # predictor / estimator rejected its input (Python raises)
R_ADM_ERROR = 7 << 8        # the admittance raised (code in the loop's status array)


def unsupported(scen) -> str | None:
    """Why ``scen`` cannot run in the compiled loop (the first reason), or ``None``."""
    p, e, o = scen["predictor"], scen["estimator"], scen["object"]
    if p["name"] not in ("none", "arx-thesis", "minjerk", "minjerk-rates"):
        return (f"predictor {p['name']!r} has no compiled mirror (arx-thesis, minjerk, "
                "minjerk-rates and none have)")
    spec = p["settings"].get("spec") if p["name"] == "arx-thesis" else None
    if spec is not None and (getattr(spec, "solver", None) != "qr"
                             or getattr(spec, "integrators", None) != 0):
        return ("predictor.settings.spec other than the qr solver without integrators (the "
                "compiled ARX mirrors that one)")
    if p["name"] != "none" and p["use"] != "velocity" and not (
            p["use"] == "rates" and p["name"] == "minjerk-rates"):
        return (f"predictor.use = {p['use']!r} with {p['name']!r} (the compiled loop supports "
                "\"velocity\", and \"rates\" with minjerk-rates)")
    if e["name"] not in ("constant", "variable-damping"):
        return (f"estimator {e['name']!r} has no compiled mirror (variable-damping and "
                "constant have)")
    if o["compensate_inertia"] not in ("none", "predicted"):
        return (f"object.compensate_inertia = {o['compensate_inertia']!r} (compiled: none, "
                "predicted)")
    if scen["human"]["changes"]:
        return "human parameter changes (the compiled human has constant parameters)"
    if scen["robot"]["acceleration_feedforward"]:
        return "robot.acceleration_feedforward"
    return None


def _pack_glue(pipeline) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constants, state and gemv arguments of :func:`_pipeline_step` for a reset pipeline."""
    from .components import ConstantImpedance

    pl = pipeline
    g = np.zeros(N_G)
    g[G_MASS] = pl.payload.mass
    g[G_COM:G_COM + 3] = pl.payload.com
    g[G_ALPHA] = pl._alpha
    g[G_DEADBAND] = pl._deadband
    g[G_DEADBAND2] = pl._deadband ** 2
    g[G_FMAX2] = pl.f_max ** 2
    g[G_MG] = GRAVITY * pl.payload.mass
    g[G_MAXLEAD], g[G_MAXLEAD2] = pl._max_lead, pl._max_lead2
    g[G_VGAIN], g[G_LEAK] = pl._vgain, pl._leak
    g[G_RMIN2] = pl.r_min ** 2
    g[G_HALF] = 0.5                 # a run-time 0.5: Python's n2 ** 0.5 is libm pow
    g[G_HAS_EST] = 0.0 if isinstance(pl.estimator, ConstantImpedance) else 1.0
    if pl.predictor is None:
        g[G_KIND] = P_NONE
    elif pl.scenario["predictor"]["name"] == "arx-thesis":
        g[G_KIND] = P_ARX
    else:
        g[G_KIND] = P_MINJERK
    if pl._use_position or pl._inertia_mode not in ("none", "predicted"):
        raise CocarryError("the compiled pipeline mirrors predictor.use velocity / rates and "
                           "compensate_inertia none / predicted only")
    g[G_RATES] = 1.0 if pl._use_rates else 0.0
    g[G_INERTIA] = 1.0 if pl.payload.inertia else 0.0
    g[G_PREDICTED] = 1.0 if pl._inertia_mode == "predicted" else 0.0
    g[G_GAIN] = pl._gain
    g[G_GAIN_DT] = pl._gain * pl.dt             # Python's (self._gain * self.dt)
    g[G_INV_T] = pl._inv_T
    g[G_INV_DT] = pl._inv_dt
    z = np.zeros(N_Z)
    z[Z_PC:Z_PC + 3] = pl.p_c
    z[Z_PDP:Z_PDP + 3] = pl._p_d_prev
    z[Z_PSTART:Z_PSTART + 3] = pl._p_start
    z[Z_QD:Z_QD + 4] = pl.q_d
    z[Z_XHAT:Z_XHAT + 3] = np.nan
    z[Z_BAD:Z_BAD + 6] = np.nan
    z[Z_AHAT:Z_AHAT + 3] = pl._a_hat
    z[Z_VHATP:Z_VHATP + 3] = pl._vhat_prev
    gemv = np.array(numpy_gemv_args(np.zeros((3, 3))), np.int64)
    return g, z, gemv


@jit
def _now_ns(ts):
    _clock_gettime(_CLOCK_MONOTONIC, ts.ctypes)
    return ts[0] * 1000000000 + ts[1]


@jit
def _rejected(z, x, f):
    """Keep the input the predictor / estimator rejected; returns ``R_PRED_INPUT``."""
    for i in range(3):
        z[Z_BAD + i] = x[i]
        z[Z_BAD + 3 + i] = f[i]
    return R_PRED_INPUT


@jit
def _pipeline_step(g, z, gemv, st, arx, mj, vd, adm, R, c, w, f, tau, x, x_hat, p_d, est,
                   adm_out):
    """:meth:`Pipeline.step` for ``st`` (the :data:`cocarry.robot._sim_kernel.STATE_SIZE`
    state), in its operation order. Returns a loop code (0 ok, ``R_*`` [+ fault code])."""
    code = R_OK
    # R = quat_to_mat(state.tcp_quat) (mju_quat2Mat)
    q = st[16:20].copy()
    mju_quat2Mat(R.ctypes, q.ctypes)
    # PayloadCompensation: out = wrench.copy(); c = R @ com; f_z += m g; tau -= c x (0, 0, -mg)
    for i in range(6):
        w[i] = st[20 + i]
    if g[G_MASS] > 0:
        com = g[G_COM:G_COM + 3].copy()
        sk._gemv(gemv, R, com, c)
        mg = g[G_MG]
        w[2] += mg
        w[3] -= -c[1] * mg
        w[4] -= c[0] * mg
        if g[G_INERTIA] != 0.0:         # out[:3] += m * acc (acc = _a_hat: "predicted")
            m = g[G_MASS]
            for i in range(3):
                w[i] += m * z[Z_AHAT + i]
    # first-order low pass (the first sample starts the filter)
    if z[Z_WF_ON] == 0.0:
        z[Z_WF_ON] = 1.0
        for i in range(6):
            z[Z_WF + i] = w[i]
    else:
        a = g[G_ALPHA]
        for i in range(6):
            z[Z_WF + i] += a * (w[i] - z[Z_WF + i])
    for i in range(3):
        f[i] = z[Z_WF + i]
        tau[i] = z[Z_WF + 3 + i]
        x[i] = st[13 + i]
    fn2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    z[Z_FN2] = fn2
    if g[G_DEADBAND] > 0 and _ddot(3, f.ctypes, 1, f.ctypes, 1) < g[G_DEADBAND2]:
        for i in range(3):
            f[i] = 0.0
    if fn2 > g[G_FMAX2]:
        code = R_FORCE
    # intention -> desired position
    if g[G_KIND] != P_NONE:
        if g[G_KIND] == P_ARX:
            if xk.arx_step(arx[0], arx[1], arx[2], arx[3], arx[4], arx[5], arx[6], arx[7], x, f,
                           x_hat) != 0:
                return _rejected(z, x, f)
        elif mk.mj_step(mj[0], mj[1], mj[2], mj[3], mj[4], mj[5], mj[6], mj[7], mj[8], mj[9],
                        x, f, x_hat) != 0:
            return _rejected(z, x, f)
        for i in range(3):
            z[Z_XHAT + i] = x_hat[i]
        h0, h1, h2 = x_hat[0], x_hat[1], x_hat[2]
        if not (h0 == h0 and h1 == h1 and h2 == h2) or abs(h0) + abs(h1) + abs(h2) > 1e3:
            for i in range(3):
                p_d[i] = z[Z_PDP + i]
        else:
            lead = x_hat - x
            n2 = _ddot(3, lead.ctypes, 1, lead.ctypes, 1)
            if n2 > g[G_MAXLEAD2]:
                s = g[G_MAXLEAD] / math.pow(n2, g[G_HALF])
                for i in range(3):
                    lead[i] *= s
            rates = g[G_RATES] != 0.0
            if rates:                   # the predictor's own velocity (minjerk-rates)
                gdt = g[G_GAIN_DT]
                vel = mj[9]
                for i in range(3):
                    p_d[i] = z[Z_PDP + i] + gdt * vel[i]
            else:
                vg = g[G_VGAIN]
                for i in range(3):
                    p_d[i] = z[Z_PDP + i] + vg * lead[i]
            lk = g[G_LEAK]
            if lk:
                for i in range(3):
                    p_d[i] = p_d[i] + lk * (z[Z_PC + i] - p_d[i])
            if g[G_PREDICTED] != 0.0:
                if rates:               # _a_hat = gain * predictor.acceleration
                    gn = g[G_GAIN]
                    acc = mj[9]
                    for i in range(3):
                        z[Z_AHAT + i] = gn * acc[3 + i]
                else:                   # low-passed derivative of the predicted velocity
                    it, idt, a = g[G_INV_T], g[G_INV_DT], g[G_ALPHA]
                    for i in range(3):
                        v_hat = lead[i] * it
                        a_raw = (v_hat - z[Z_VHATP + i]) * idt
                        z[Z_AHAT + i] += a * (a_raw - z[Z_AHAT + i])
                        z[Z_VHATP + i] = v_hat
    else:
        for i in range(3):
            p_d[i] = z[Z_PSTART + i]
    # impedance -> admittance (+ hand-over, tank, limits)
    has_est = False
    if g[G_HAS_EST] != 0.0:
        if vk.vd_step(vd[0], vd[1], vd[2], vd[3], vd[4], x, f, est) != 0:
            return _rejected(z, x, f)
        has_est = True
    qd = z[Z_QD:Z_QD + 4].copy()
    ac = ak.admittance_step(adm[0], adm[1], adm[2], adm[3], adm[4], adm[5], adm[6], f, tau,
                            p_d, qd, est[1], est[2], est[0], has_est, np.inf, adm_out)
    if ac < 0:
        for r in range(3):
            for i in range(3):
                z[Z_EST + 3 * r + i] = est[r, i]
        return R_ADM_ERROR
    if ac > 0 and code == R_OK:
        code = R_ADMITTANCE + ac
    c0, c1, c2 = adm_out[ak.O_PC], adm_out[ak.O_PC + 1], adm_out[ak.O_PC + 2]
    if c0 * c0 + c1 * c1 < g[G_RMIN2] and code == R_OK:
        code = R_RADIUS
    s = 0.0
    for i in range(4):
        s += adm_out[ak.O_QC + i]
    if not math.isfinite(c0 + c1 + c2 + s):
        code = R_NONFINITE
    for i in range(3):
        z[Z_PC + i] = adm_out[ak.O_PC + i]
        z[Z_PDP + i] = p_d[i]
    return code


@jit
def _loop(k0, k1, sim, g, z, gemv, arx, mj, vd, adm, L, status):
    """Cycles ``k0 .. k1 - 1`` of :func:`cocarry.system.runner.run_scenario`; returns the
    number of the last cycle run + 1 and writes the stop code to ``status[0]`` (0: ran to
    ``k1``)."""
    st = np.zeros(sk.STATE_SIZE)
    world = np.zeros(sk.WORLD_SIZE)
    R = np.empty(9)
    c = np.empty(3)
    w = np.empty(6)
    f = np.empty(3)
    tau = np.empty(3)
    x = np.empty(3)
    x_hat = np.empty(3)
    p_d = np.empty(3)
    est = np.zeros((4, 3))
    out = np.zeros(ak.N_OUT)
    ts = np.zeros(2, np.int64)
    status[0] = 0
    for k in range(k0, k1):
        sk.sim_read(sim, st)
        t0 = _now_ns(ts)
        code = _pipeline_step(g, z, gemv, st, arx, mj, vd, adm, R, c, w, f, tau, x, x_hat,
                              p_d, est, out)
        t1 = _now_ns(ts)
        if code == R_PRED_INPUT or code == R_ADM_ERROR:
            status[0] = code
            return k
        sk.sim_command_pose(sim, out[ak.O_PC:ak.O_PC + 3], out[ak.O_QC:ak.O_QC + 4])
        diverged = sk.sim_wait_period(sim, world)
        # row k (CycleRecorder.controller, then .world)
        row = L[k]
        row[0] = st[0]
        for i in range(3):
            row[L_TCP + i] = st[13 + i]
            row[L_FORCE + i] = f[i]
            row[L_TORQUE + i] = tau[i]
            row[L_PC + i] = out[ak.O_PC + i]
            row[L_PD + i] = p_d[i]
            row[L_M + i] = out[ak.O_MASS + i]
            row[L_D + i] = out[ak.O_DAMPING + i]
            row[L_K + i] = out[ak.O_STIFFNESS + i]
            row[L_XHAT + i] = z[Z_XHAT + i]
            row[L_HAND + i] = world[i]
            row[L_FH + i] = world[3 + i]
        for i in range(4):
            row[L_QUAT + i] = st[16 + i]
            row[L_QC + i] = out[ak.O_QC + i]
        for i in range(6):
            row[L_Q + i] = st[1 + i]
            row[L_WRAW + i] = st[20 + i]
            row[L_QIK + i] = world[6 + i]
        row[L_TANK] = out[ak.O_TANK]
        row[L_LIM] = out[ak.O_SPEED_LIMITED]
        row[L_US] = (t1 - t0) * 1e-3
        if code != R_OK:
            status[0] = code
            return k + 1
        if diverged:
            status[0] = R_PHYSICS
            return k + 1
    return k1


def _fault_text(code: int, pipeline, z) -> str:
    from .pipeline import NONFINITE_OUTPUT, force_fault, radius_fault

    if code == R_FORCE:
        return force_fault(float(z[Z_FN2]), pipeline.f_max)
    if code == R_RADIUS:
        return radius_fault(float(z[Z_PC]), float(z[Z_PC + 1]), pipeline.r_min)
    if code == R_NONFINITE:
        return NONFINITE_OUTPUT
    if code == R_PHYSICS:
        from .runner import PHYSICS_DIVERGED

        return PHYSICS_DIVERGED
    if R_ADMITTANCE < code < R_ADMITTANCE + 256:
        ctrl = pipeline.ctrl
        return "admittance fault: " + ak.fault_text(code - R_ADMITTANCE, ctrl.max_force,
                                                    ctrl.max_torque)
    return f"compiled loop stopped with code {code}"


class CompiledLoopUnavailable(CocarryError):
    """The compiled loop cannot run this scenario here (a mirror's ``pack_*`` refused a part
    :func:`unsupported` let through, or the C libraries could not be bound);
    ``run_scenario(engine="auto")`` then runs the Python loop."""


def run_compiled(scen, progress=None):
    """:func:`cocarry.system.runner.run_scenario` of ``scen`` in the compiled loop (same log,
    metrics and faults). Raises :class:`CocarryError` when :func:`unsupported` names a reason."""
    from .runner import CycleRecorder, attach_human, build_run, finish_run, no_cyclic_gc

    why = unsupported(scen)
    if why:
        raise CocarryError(f"compiled loop: {why}")
    model, backend, pipeline, n = build_run(scen)
    human = attach_human(scen, model, backend, n)
    state = backend.start()
    pipeline.reset(state)
    try:
        sim = sk.pack_sim(backend, human, n)
        g, z, gemv = _pack_glue(pipeline)
        pred = pipeline.predictor
        # the predictor not used: placeholders of the right types (never read)
        arx = (np.zeros(12, np.int64), np.zeros(2), np.zeros(1, np.int64),
               np.zeros(4, np.int64), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((3, 1)),
               np.zeros((3, 3)))
        mj = (np.zeros(6, np.int64), np.zeros(4), np.zeros(1, np.int64), np.zeros(1),
              np.zeros(1), np.zeros(1), np.zeros(4, np.int64), np.zeros((1, 3)), np.zeros(5),
              np.zeros(6))
        if g[G_KIND] == P_ARX:
            arx = xk.pack_arx(pred)
        elif g[G_KIND] == P_MINJERK:
            mj = mk.pack_minjerk(pred)
        if g[G_HAS_EST]:
            vd = vk.pack_vd(pipeline.estimator)
        else:
            from ..impedance.variable_damping import VariableDamping

            vd = vk.pack_vd(VariableDamping(dt=scen.dt))
        adm = ak.pack_admittance(pipeline.ctrl, pipeline)
    except CocarryError as exc:     # a mirror refuses what unsupported() let through
        backend.stop()
        raise CompiledLoopUnavailable(f"compiled loop: {exc}") from exc
    rec = CycleRecorder(0)
    L = np.full((n, N_COLS), np.nan)
    status = np.zeros(1, np.int64)
    every = max(1, n // 50)
    k = 0
    perf = time.perf_counter
    # compile (first run after an install, ~30 s) or load from the cache before timing
    _loop(0, 0, sim, g, z, gemv, arx, mj, vd, adm, L, status)
    with no_cyclic_gc():
        wall0 = perf()
        while k < n:
            k_end = min(n, k + every)
            k = _loop(k, k_end, sim, g, z, gemv, arx, mj, vd, adm, L, status)
            if status[0] != 0:
                break
            if progress is not None:
                progress(k / n)
        wall = perf() - wall0
    code = int(status[0])
    if code == R_PRED_INPUT:
        # the Python loop's exception: the first of predictor / estimator (in Pipeline.step's
        # order) checks the input before touching its state, so the stale Python objects raise
        # exactly the message Pipeline.step raises
        x_bad, f_bad = z[Z_BAD:Z_BAD + 3].copy(), z[Z_BAD + 3:Z_BAD + 6].copy()
        if pipeline.predictor is not None:
            pipeline.predictor.step(x_bad, f_bad)
        pipeline.estimator.step(x_bad, f_bad)
        raise CocarryError(f"compiled loop: the predictor or estimator rejected non-finite "
                           f"input at cycle {k}")
    if code == R_ADM_ERROR:
        # the hand-over rejected the estimate (set_parameters raises in Python): the Python
        # pipeline, brought to the kernel's state, raises its own exception for it
        from ..impedance.base import ImpedanceEstimate

        ak.unpack_admittance(adm, pipeline.ctrl, pipeline)
        e = z[Z_EST:Z_EST + 9].reshape(3, 3).copy()
        if g[G_HAS_EST]:
            pipeline._update_impedance(ImpedanceEstimate(mass=e[0], damping=e[1],
                                                         stiffness=e[2]))
        raise CocarryError(f"compiled loop: the admittance raised at cycle {k}")
    sk.unpack_sim(sim, backend, human)
    backend.stop()
    if progress is not None:
        progress(1.0)
    fault = _fault_text(code, pipeline, z) if code else ""
    m = k
    log = {"t": L[:m, 0].copy()}
    for name, cols in LOG_LAYOUT.items():
        if name in ("human_mass", "human_damping", "human_stiffness"):
            continue
        j = _COLS[name]
        log[name] = L[:m, j:j + len(cols)].copy()
    log["hand_intended"] = human.intended[:m].copy()
    hp = human.coupling.last_params
    for i, name in enumerate(("human_mass", "human_damping", "human_stiffness")):
        log[name] = np.tile(hp[i], (m, 1))
    log = {k_: log[k_] for k_ in rec.log}     # CycleRecorder's key order
    return finish_run(scen, log, backend, model, n, wall=wall, fault=fault, engine="compiled",
                      reason="every part of the scenario has a compiled mirror")
