"""Replay tests: the compiled admittance step (``control/_admittance_kernel.py``) against the
Python reference (``Pipeline._update_impedance`` + ``AdmittanceController.step``).

Every step compares all outputs and the whole controller state **bit for bit** (float64 bit
patterns, so even the sign of a zero must agree): offsets, compliant pose and velocities, tank
level / passive / fallback count, requested and used parameters, the pending set, active
limits, fault codes, counters and the pipeline's last sent estimate.
"""

from __future__ import annotations

import copy
import math
from types import SimpleNamespace

import numpy as np
import pytest

from cocarry.control._admittance_kernel import (
    ACTIVE_BITS,
    E_ARITH,
    E_BAD_DAMPING,
    E_BAD_MASS,
    E_BAD_STIFFNESS,
    F_BAD_QD,
    F_COMMAND,
    F_NONFINITE_PD,
    F_NONFINITE_WRENCH,
    F_STATE,
    F_WRENCH_RANGE,
    I_ACTIVE,
    I_FAULT,
    I_HAS_PC,
    I_HAS_PDP,
    I_HAS_QC,
    I_HAS_QDP,
    I_LAST_FAULT,
    I_NFALL,
    I_NFAULTS,
    I_NSTEPS,
    I_PASSIVE,
    I_PENDING,
    N_OUT,
    O_ACTIVE,
    O_DAMPING,
    O_MASS,
    O_PC,
    O_QC,
    O_SPEED_LIMITED,
    O_STIFFNESS,
    O_TANK,
    O_VC,
    O_WC,
    PARAMS,
    S_DP,
    S_DV,
    S_DW,
    S_LEVEL,
    S_PC,
    S_PDP,
    S_QC,
    S_QCD,
    S_QDP,
    S_T,
    S_VC,
    S_WC,
    admittance_step,
    fault_code,
    fault_text,
    pack_admittance,
    unpack_admittance,
)
from cocarry.control.admittance import AdmittanceController
from cocarry.control.safety import SafetyLimits
from cocarry.control.tank import EnergyTank, RateLimiter
from cocarry.errors import CocarryError
from cocarry.system.pipeline import Pipeline

QD = np.array([0.5, 0.5, -0.5, 0.5])
PD = np.array([0.6, -0.4, 0.5])


# --- side-by-side stepping ------------------------------------------------------------------
def _bits(x) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(x, dtype=np.float64)).view(np.uint64)


def _same(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and bool(np.all(_bits(a) == _bits(b)))


class Side:
    """A Python controller (+ optional pipeline hand-over) and the kernel, stepped together."""

    def __init__(self, ctrl, use_k=None, use_m=None, sent=None):
        self.ctrl = ctrl
        self.pipe = None
        if use_k is not None:
            sent = sent or {k: np.broadcast_to(np.diag(ctrl._req[k]), (3,)).tolist()
                            for k in ("mass", "damping", "stiffness")}
            self.pipe = SimpleNamespace(ctrl=ctrl, _sent_f=copy.deepcopy(sent),
                                        _sent={k: np.array(v) for k, v in sent.items()},
                                        _use_k=use_k, _use_m=use_m)
        self.arrs = pack_admittance(ctrl, self.pipe)
        self.out = np.full(N_OUT, np.nan)
        self.n = 0
        self.compare("packed")

    def step(self, f, t, pd, qd, est=None, manip=math.inf):
        """One step on both sides; returns the kernel's code (asserts equality)."""
        f, t, pd, qd = (np.asarray(x, float) for x in (f, t, pd, qd))
        ctrl = self.ctrl
        if ctrl.limits is not None:
            ctrl.limits.manipulability = manip
        if est is not None and self.pipe is not None:
            Pipeline._update_impedance(self.pipe, SimpleNamespace(
                damping=est[0], stiffness=est[1], mass=est[2]))
        p, q = ctrl.step(f, t, pd, qd)
        z = np.zeros(3)
        e = [z, z, z] if est is None else [z if x is None else np.asarray(x, float) for x in est]
        code = admittance_step(*self.arrs, f, t, pd, qd, e[0], e[1], e[2], est is not None,
                               manip, self.out)
        self.n += 1
        where = f"step {self.n}"
        assert code == fault_code(ctrl.fault, ctrl.max_force, ctrl.max_torque), where
        out = self.out
        assert _same(out[O_PC:O_PC + 3], p), where
        assert _same(out[O_QC:O_QC + 4], q), where
        u = ctrl.used_parameters_view
        for o, k in ((O_MASS, "mass"), (O_DAMPING, "damping"), (O_STIFFNESS, "stiffness")):
            assert _same(out[o:o + 3], np.diag(u[k])), (where, k)
        assert _same(out[O_TANK], ctrl.tank_level), where
        if ctrl.limits is not None:
            active = ctrl.limits.active
            assert out[O_SPEED_LIMITED] == float(bool(active & {"speed", "acceleration"}))
            assert out[O_ACTIVE] == sum(ACTIVE_BITS[a] for a in active), (where, active)
        assert _same(out[O_VC:O_VC + 3], ctrl.v_c), where
        assert _same(out[O_WC:O_WC + 3], ctrl.w_c), where
        self.compare(where)
        return code

    def compare(self, where):
        ctrl = self.ctrl
        cfg, st, ist, req, used, sent, mats = self.arrs
        for name, i, n, val in (("dp", S_DP, 3, ctrl.dp), ("dv", S_DV, 3, ctrl.dv),
                                ("q_cd", S_QCD, 4, ctrl.q_cd), ("dw", S_DW, 3, ctrl.dw),
                                ("v_c", S_VC, 3, ctrl.v_c), ("w_c", S_WC, 3, ctrl.w_c)):
            assert _same(st[i:i + n], val), (where, name, st[i:i + n], val)
        for name, i, n, flag, val in (("p_c", S_PC, 3, I_HAS_PC, ctrl.p_c),
                                      ("q_c", S_QC, 4, I_HAS_QC, ctrl.q_c),
                                      ("p_d_prev", S_PDP, 3, I_HAS_PDP, ctrl._p_d_prev),
                                      ("q_d_prev", S_QDP, 4, I_HAS_QDP, ctrl._q_d_prev)):
            assert ist[flag] == (val is not None), (where, name)
            if val is not None:
                assert _same(st[i:i + n], val), (where, name, st[i:i + n], val)
        assert _same(st[S_T], ctrl.t), where
        assert ist[I_NSTEPS] == ctrl.n_steps and ist[I_NFAULTS] == ctrl.n_faults, where
        mf, mt = ctrl.max_force, ctrl.max_torque
        assert ist[I_FAULT] == fault_code(ctrl.fault, mf, mt), where
        assert ist[I_LAST_FAULT] == fault_code(ctrl.last_fault, mf, mt), where
        tank = ctrl.tank
        if tank is None:
            assert math.isnan(st[S_LEVEL])
        else:
            assert _same(st[S_LEVEL], tank.level), (where, st[S_LEVEL], tank.level)
            assert ist[I_PASSIVE] == tank.passive and ist[I_NFALL] == tank.n_fallback, where
        for k, name in enumerate(PARAMS):
            assert _same(req[k], np.diag(ctrl._req[name])), (where, "req", name)
            assert _same(used[k], np.diag(ctrl._used[name])), (where, "used", name)
            assert ist[I_PENDING + k] == (name in ctrl._pending), (where, "pending", name)
        if ctrl.limits is not None:
            assert ist[I_ACTIVE] == sum(ACTIVE_BITS[a] for a in ctrl.limits.active), where
        if self.pipe is not None:
            for r, name in enumerate(("mass", "damping", "stiffness")):
                assert _same(sent[r], self.pipe._sent_f[name]), (where, "sent", name)


def _pipeline_like_ctrl(*, tank="pipeline", limits="pipeline", **kw):
    """The controller thesis_ch6's Pipeline builds (diagonal parameters), reset the same way."""
    if tank == "pipeline":
        tank = EnergyTank(initial=5.0, t_min=0.05, t_max=20.0, t_enable=0.05 + 0.1 * 19.95)
    if limits == "pipeline":
        limits = SafetyLimits(max_speed=0.5, max_acceleration=5.0, reach_start=1.05,
                              reach_max=1.2)
    par = dict(mass=np.full(3, 3.0), damping=np.full(3, 30.0), stiffness=np.full(3, 15.0),
               rot_mass=np.full(3, 1.5), rot_damping=np.full(3, 6.4807),
               rot_stiffness=np.full(3, 7.0))
    par.update(kw)
    ctrl = AdmittanceController(**par, dt=0.002, tank=tank, limits=limits, max_force=100.0,
                                max_torque=1e3)
    ctrl.set_parameters(mass=par["mass"], damping=par["damping"], stiffness=par["stiffness"])
    ctrl.reset(PD, QD, PD, QD)
    return ctrl


# --- recorded thesis_ch6 run ----------------------------------------------------------------
def _record_thesis_ch6(duration: float | None):
    """Inputs Pipeline.step hands to _update_impedance / ctrl.step in ``duration`` s of
    thesis_ch6 (None: the whole scenario), the controller right after Pipeline.reset (deep copy)
    and the run's outputs."""
    from cocarry.system import runner
    from cocarry.system.builtin import scenarios_dir
    from cocarry.system.scenario import load_scenario

    rec = {"inputs": [], "outputs": [], "start": None}
    cur = {}
    o_step, o_upd, o_cstep = Pipeline.step, Pipeline._update_impedance, AdmittanceController.step

    def pstep(self, state):
        if rec["start"] is None:
            rec["start"] = (copy.deepcopy(self.ctrl), copy.deepcopy(self._sent_f),
                            self._use_k, self._use_m)
        cur["est"] = None
        return o_step(self, state)

    def upd(self, est):
        cur["est"] = tuple(np.array(a, float) for a in (est.damping, est.stiffness, est.mass))
        return o_upd(self, est)

    def cstep(self, f, t, pd, qd):
        rec["inputs"].append((np.array(f, float), np.array(t, float), np.array(pd, float),
                              np.array(qd, float), cur.get("est")))
        p, q = o_cstep(self, f, t, pd, qd)
        rec["outputs"].append((p.copy(), q.copy(), self.tank_level))
        return p, q

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Pipeline, "step", pstep)
        mp.setattr(Pipeline, "_update_impedance", upd)
        mp.setattr(AdmittanceController, "step", cstep)
        scen = load_scenario(scenarios_dir() / "thesis_ch6.toml")
        if duration is not None:
            scen = scen.replace(duration=duration)
        res = runner.run_scenario(scen, engine="python")   # records Pipeline calls
    assert not res.metrics["fault"]
    return rec


@pytest.fixture(scope="module")
def thesis_run():
    return _record_thesis_ch6(None)


def _replay(rec):
    ctrl, sent, use_k, use_m = copy.deepcopy(rec["start"])
    side = Side(ctrl, use_k=use_k, use_m=use_m, sent=sent)
    updates = limited = 0
    for (f, t, pd, qd, est), (p, q, lvl) in zip(rec["inputs"], rec["outputs"], strict=True):
        before = side.arrs[4].copy()
        assert side.step(f, t, pd, qd, est) == 0
        updates += not np.array_equal(before, side.arrs[4])
        limited += side.out[O_SPEED_LIMITED] == 1.0
        # the replayed Python controller is the one of the run (recording is faithful)
        assert _same(side.out[O_PC:O_PC + 3], p) and _same(side.out[O_QC:O_QC + 4], q)
        assert _same(side.out[O_TANK], lvl)
    return side, updates, limited


def test_thesis_ch6_replay_bit_for_bit(thesis_run):
    side, updates, limited = _replay(thesis_run)
    assert side.n == len(thesis_run["inputs"]) > 3000    # the whole scenario
    assert updates > 500            # the variable-damping estimate moves the parameters
    assert limited > 0              # the speed / acceleration clamp acted


# --- synthetic sequences for the rare branches ----------------------------------------------
def _walk(rng, n, lo, hi, jump=0.02):
    """Per-axis random walk of estimates in [lo, hi] with occasional jumps."""
    x = np.empty((n, 3))
    v = rng.uniform(lo, hi, 3)
    for i in range(n):
        v = v + rng.normal(0, 0.02 * (hi - lo), 3)
        if rng.random() < jump:
            v = rng.uniform(lo, hi, 3)
        v = np.clip(v, lo, hi)
        x[i] = v
    return x


def test_tank_fallback_with_negative_damping_and_parameter_jumps():
    rng = np.random.default_rng(3)
    tank = EnergyTank(initial=0.3, t_min=0.05, t_max=1.0, t_enable=0.2, fill_fraction=0.8)
    ctrl = _pipeline_like_ctrl(tank=tank)
    side = Side(ctrl, use_k=True, use_m=True)
    n = 1500
    dmp, stf, mas = _walk(rng, n, -25.0, 60.0), _walk(rng, n, 0.0, 400.0), _walk(rng, n, 0.5,
                                                                                   8.0)
    force = np.cumsum(rng.normal(0, 4.0, (n, 3)), axis=0).clip(-95, 95)
    torque = rng.normal(0, 1.0, (n, 3))
    for i in range(n):
        side.step(force[i], torque[i], PD, QD, (dmp[i], stf[i], mas[i]))
    assert tank.n_fallback > 20          # the fallback branch ran (often)
    assert tank.passive or tank.n_fallback < n   # and the tank left it again at some point


def test_passive_fallback_keeps_pending_damping_and_refills():
    """Constant negative damping drains the tank; the projected damping stays pending."""
    tank = EnergyTank(initial=0.06, t_min=0.05, t_max=0.5, t_enable=0.1)
    ctrl = _pipeline_like_ctrl(tank=tank, limits=None)
    side = Side(ctrl, use_k=False, use_m=False)
    est = (np.array([-20.0, -5.0, 40.0]), np.zeros(3), np.zeros(3))
    states = set()
    for i in range(600):
        f = np.array([30.0, -20.0, 10.0]) * math.sin(0.02 * i)
        side.step(f, np.array([0.5, -0.2, 0.1]) * math.cos(0.03 * i), PD, QD, est)
        states.add((tank.passive, "damping" in ctrl._pending))
    assert (True, True) in states and tank.n_fallback > 0


def test_speed_and_acceleration_limits_with_desired_velocity_corrections():
    lim = SafetyLimits(max_speed=0.25, max_angular_speed=1.0, max_acceleration=2.5,
                       max_angular_acceleration=5.0)
    ctrl = _pipeline_like_ctrl(limits=lim, mass=np.full(3, 0.5), damping=np.full(3, 2.0),
                               stiffness=np.full(3, 5.0), rot_mass=np.full(3, 0.05),
                               rot_damping=np.full(3, 0.1))
    side = Side(ctrl, use_k=False, use_m=False)
    seen = set()
    for i in range(1000):
        s = i / 500.0
        # desired pose moving faster than the limits (so the desired velocity is clamped
        # too), turning q_d, large wrench
        pd = PD + np.array([0.3 * math.sin(2 * s), 0.4 * s, 0.0])
        th = 0.6 * math.sin(2.0 * s)
        qd = np.array([math.cos(th), 0.0, math.sin(th), 0.0])
        f = np.array([60.0 * math.sin(7 * s), 40.0 * math.cos(5 * s), -80.0 * (s > 1.5)])
        t = np.array([3.0 * math.sin(3 * s), -2.0, 1.0])
        side.step(f, t, pd, qd)
        seen |= lim.active
    assert {"speed", "acceleration", "angular_speed", "angular_acceleration"} <= seen, seen


def test_workspace_box_reach_sphere_and_reach_force():
    lim = SafetyLimits(max_speed=None, max_acceleration=None, reach_start=1.0, reach_max=1.2)
    ctrl = _pipeline_like_ctrl(limits=lim)
    side = Side(ctrl, use_k=False, use_m=False)
    c = lim.reach_center
    seen = set()
    targets = [c + [1.1, 0.0, 0.0], c + [0.0, 1.4, 0.3], np.array([0.5, 0.5, -0.2]),
               np.array([1.5, 0.2, 0.6]), c + [0.7, -0.7, 0.2], PD]
    for tgt in targets:
        for i in range(150):
            side.step([20.0 * math.sin(0.1 * i), 10.0, -15.0], [0.1, 0.0, 0.0], tgt, QD,
                      (np.full(3, 30.0 + 20 * math.sin(0.05 * i)), None, None))
            seen |= lim.active
    assert {"reach", "reach_clamp", "workspace"} <= seen, seen


def test_inner_clamp_and_singular_damping():
    lim = SafetyLimits(max_speed=None, max_acceleration=None, max_angular_speed=None,
                       max_angular_acceleration=None)
    ctrl = _pipeline_like_ctrl(limits=lim)     # with the tank: it books the singular damping
    side = Side(ctrl)
    seen = set()
    for i in range(800):
        # settle outside the inner cylinder, jump into it (clamp), then sweep slowly through
        pd = np.array([0.5 if i < 200 else 0.05 if i < 400 else 0.3 - 0.0005 * (i - 400),
                       0.02, 0.5])
        f = np.array([-2.0, 0.5, 0.0])
        w = 0.03 * math.cos(0.01 * i) ** 2       # manipulability dips below w_threshold
        side.step(f, np.zeros(3), pd, QD, manip=w)
        seen |= lim.active
    assert {"reach_inner", "reach_inner_clamp", "singularity"} <= seen, seen
    # exactly on the base axis: the clamp's rho < 1e-9 branch
    ctrl = _pipeline_like_ctrl(limits=SafetyLimits(), tank=None)
    axis = np.array([0.0, 0.0, 0.5])
    ctrl.reset(axis, QD, axis, QD)
    side = Side(ctrl)
    side.step(np.zeros(3), np.zeros(3), axis, QD)
    assert "reach_inner_clamp" in ctrl.limits.active
    for _ in range(20):
        side.step(np.zeros(3), np.zeros(3), axis, QD)


@pytest.mark.parametrize("tank", [None, "pipeline"])
def test_input_faults_hold_and_resume(tank):
    ctrl = _pipeline_like_ctrl(tank=tank)
    side = Side(ctrl, use_k=True, use_m=False)
    good = (np.array([10.0, -5.0, 3.0]), np.array([0.1, 0.0, -0.2]))
    est = (np.full(3, 20.0), np.full(3, 50.0), np.full(3, 3.0))
    bad = [
        ((np.array([np.nan, 0, 0]), good[1], PD, QD), F_NONFINITE_WRENCH),
        ((good[0], np.array([0, np.inf, 0]), PD, QD), F_NONFINITE_WRENCH),
        ((np.array([0, 100.0, 0]), good[1], PD, QD), F_WRENCH_RANGE),
        ((good[0], np.array([0, 0, -1e3]), PD, QD), F_WRENCH_RANGE),
        ((good[0], good[1], np.array([0.1, np.nan, 0.2]), QD), F_NONFINITE_PD),
        ((good[0], good[1], PD, 0.1 * QD), F_BAD_QD),
        ((good[0], good[1], PD, np.array([np.nan, 0, 0, 1.0])), F_BAD_QD),
        ((np.array([np.nan, 0, 0]), good[1], np.full(3, np.inf), 3.0 * QD),
         F_NONFINITE_WRENCH),
    ]
    for args, code in bad:
        for i in range(40):
            side.step(good[0] * math.sin(0.1 * i), good[1], PD + 0.001 * i, QD * 1.1, est)
        assert side.step(*args, est) == code
        assert side.step(*args, est) == code
    assert ctrl.n_faults == 2 * len(bad)
    assert fault_text(F_WRENCH_RANGE, 100.0, 1e3) == \
        "wrench out of range (|f| < 100 N, |tau| < 1000 N m)"


def test_controller_without_pose_and_without_limits():
    """p_c / q_c None (reset without a pose), no tank, no limits; first a faulty sample."""
    ctrl = AdmittanceController(mass=np.array([2.0, 3.0, 4.0]), damping=25.0,
                                stiffness=np.array([0.0, 10.0, 20.0]), rot_mass=1.0,
                                rot_damping=np.array([2.0, 3.0, 4.0]), rot_stiffness=0.0,
                                tank=None)
    side = Side(ctrl)
    side.step([np.nan, 0, 0], [0, 0, 0], PD, 1.2 * QD)          # holds at p_d
    side.step([1.0, 2.0, 3.0], [0.1, 0.2, 0.3], PD, QD)
    ctrl2 = AdmittanceController(mass=3.0, damping=30.0, stiffness=15.0, rot_mass=1.5,
                                 rot_damping=6.0, rot_stiffness=7.0)
    side2 = Side(ctrl2)
    for i in range(300):
        # q_d and -q_d alternate (the same rotation): q_c stays in one hemisphere
        side2.step([5.0 * math.sin(0.05 * i), 1.0, -2.0], [0.2, -0.1, 0.3],
                   PD + [0.0, 0.0005 * i, 0.0], QD * (-1) ** i)


def test_fault_before_any_command_is_a_raise():
    ctrl = AdmittanceController(3.0, 30.0, 15.0, 1.5, 6.0, 7.0)
    arrs = pack_admittance(ctrl)
    z = np.zeros(3)
    with pytest.raises(CocarryError, match="before any valid command"):
        ctrl.step([np.nan, 0, 0], z, [np.nan, 0, 0], QD)
    code = admittance_step(*arrs, np.array([np.nan, 0, 0]), z, np.array([np.nan, 0, 0]), QD,
                           z, z, z, False, math.inf, np.zeros(N_OUT))
    assert code == -F_NONFINITE_WRENCH


def test_numerical_faults_and_tank_restore():
    # vm finite per axis but their sum overflows: "non-finite admittance state"
    tank = EnergyTank()
    ctrl = _pipeline_like_ctrl(tank=tank, limits=None, mass=np.full(3, 1e-309),
                               damping=np.zeros(3), stiffness=np.zeros(3))
    side = Side(ctrl)
    assert side.step([99.0, 99.0, 99.0], [0, 0, 0], PD, QD) == F_STATE
    # the command overflows (p_d jumps to 1e308: v_c = inf) after the tank booked the step
    ctrl = _pipeline_like_ctrl(limits=None)
    side = Side(ctrl)
    for _ in range(5):
        side.step([20.0, 0, 0], [0, 0, 0], PD, QD)
    assert side.step([20.0, 0, 0], [0, 0, 0], np.array([1e308, 0, 0]), QD) == F_COMMAND
    # the held offsets (p_c - 1e308) overflow the next trial, then the controller recovers
    codes = [side.step([20.0, 0, 0], [0, 0, 0], PD, QD) for _ in range(5)]
    assert codes[0] == F_STATE and codes[-1] == 0
    # a hold whose offset p_c - p_d overflows ("corrupted offsets": reset to zero)
    assert side.step([0.0, 0, 0], [0, 0, 0], np.array([1e305, 0, 0]), QD) == 0
    with np.errstate(over="ignore"):
        code = side.step([np.nan, 0, 0], [0, 0, 0], np.array([-1.7975e308, 0, 0]), QD)
    assert code == F_NONFINITE_WRENCH
    assert not ctrl.dp.any()


def test_python_arithmetic_errors_are_reported():
    z = np.zeros(3)
    out = np.zeros(N_OUT)
    # x ** 2 overflow in the tank's singular-damping term (vm ~ 1e199)
    lim = SafetyLimits(singular_damping=0.0, singular_rot_damping=0.0)
    ctrl = _pipeline_like_ctrl(limits=lim, mass=np.full(3, 1e-200), damping=z, stiffness=z)
    arrs = pack_admittance(ctrl)
    ctrl.limits.manipulability = 0.001
    with pytest.raises(OverflowError):
        ctrl.step([99.0, 0, 0], z, PD, QD)
    assert admittance_step(*arrs, np.array([99.0, 0, 0]), z, PD, QD, z, z, z, False, 0.001,
                           out) == E_ARITH
    # x ** 2 overflow in the desired-velocity correction (p_d jumps by 1e160)
    ctrl = _pipeline_like_ctrl()
    ctrl.step(z, z, PD, QD)
    arrs = pack_admittance(ctrl)
    far = np.array([1e160, 0.0, 0.0])
    with pytest.raises(OverflowError):
        ctrl.step(z, z, far, QD)
    assert admittance_step(*arrs, z, z, far, QD, z, z, z, False, math.inf, out) == E_ARITH
    # math.sin(inf) in the exponential map (w_m ~ 1e200)
    ctrl = _pipeline_like_ctrl(tank=None, limits=None, rot_mass=np.full(3, 1e-200),
                               rot_damping=z, rot_stiffness=z)
    arrs = pack_admittance(ctrl)
    tq = np.array([99.0, 0, 0])
    with pytest.raises(ValueError):
        ctrl.step(z, tq, PD, QD)
    assert admittance_step(*arrs, z, tq, PD, QD, z, z, z, False, math.inf, out) == E_ARITH


def test_hand_over_thresholds_and_invalid_estimates():
    ctrl = _pipeline_like_ctrl()
    side = Side(ctrl, use_k=True, use_m=True)
    d, k, m = np.full(3, 30.0), np.full(3, 15.0), np.full(3, 3.0)
    for dd, kk, mm in ((d + [0.25, 0, 0], k, m),            # at the threshold: not sent
                       (d + [0, 0.2500001, 0], k, m),       # above: sent
                       (d, k + [0, 0, 0.16], m),            # 1 % of (1 + 16) = 0.17: not sent
                       (d, k + [0, 0, 0.18], m),
                       (d, k, m + [0.0299, 0, 0]),         # 1 % of 3.03: not sent
                       (d, k, m + [0.0, 0.031, 0]),
                       (np.array([np.nan, 30.0, 30.0]), k, m)):   # NaN first: max() skips it
        side.step([5.0, 0, 0], z3(), PD, QD, (dd, kk, mm))
    cases = ((np.array([30.0, np.nan, 40.0]), k, m, E_BAD_DAMPING),
             (d, np.array([-1.0, 15.0, 15.0]), m, E_BAD_STIFFNESS),
             (d, k, np.array([0.0, 3.0, 3.0]), E_BAD_MASS))
    for dd, kk, mm, code in cases:
        pipe = Side(copy.deepcopy(ctrl), use_k=True, use_m=True,
                    sent=copy.deepcopy(side.pipe._sent_f))
        with pytest.raises(CocarryError):
            Pipeline._update_impedance(pipe.pipe, SimpleNamespace(damping=dd, stiffness=kk,
                                                                  mass=mm))
        assert admittance_step(*pipe.arrs, z3(), z3(), PD, QD, dd, kk, mm, True, math.inf,
                               np.zeros(N_OUT)) == code


def z3():
    return np.zeros(3)


def test_pack_mid_run_continues_identically():
    ctrl = _pipeline_like_ctrl()
    rng = np.random.default_rng(5)
    for _ in range(200):
        ctrl.step(rng.normal(0, 20, 3), rng.normal(0, 1, 3), PD, QD)
    ctrl.set_parameters(damping=np.array([-10.0, 5.0, 50.0]))
    side = Side(ctrl)
    for _ in range(300):
        side.step(rng.normal(0, 20, 3), rng.normal(0, 1, 3), PD, QD)


def test_unpack_hands_the_state_back_to_python():
    """Run the kernel alone, write its state into the (unstepped) Python objects, continue
    side by side."""
    rng = np.random.default_rng(8)
    tank = EnergyTank(initial=0.2, t_min=0.05, t_max=1.0, t_enable=0.15)
    ctrl = _pipeline_like_ctrl(tank=tank)
    ref = Side(ctrl, use_k=True, use_m=True)
    arrs, pipe = ref.arrs, ref.pipe
    out = np.zeros(N_OUT)
    for i in range(400):
        est = (rng.uniform(-25, 5, 3), rng.uniform(0, 300, 3), rng.uniform(1, 6, 3))
        f = rng.normal(0, 30, 3) if i != 200 else np.array([np.nan, 0, 0])
        admittance_step(*arrs, f, rng.normal(0, 1, 3), PD, QD, *est, True, math.inf, out)
    assert tank.level == 0.2 and ctrl.n_steps == 0     # Python untouched so far
    unpack_admittance(arrs, ctrl, pipe)
    ref.compare("unpacked")
    assert ctrl.n_faults >= 1 and tank.n_fallback > 0
    for _ in range(300):
        est = (rng.uniform(-25, 5, 3), rng.uniform(0, 300, 3), rng.uniform(1, 6, 3))
        ref.step(rng.normal(0, 30, 3), rng.normal(0, 1, 3), PD, QD, est)


def test_pack_rejects_unsupported_configurations():
    ctrl = _pipeline_like_ctrl()
    ctrl.set_parameters(stiffness=np.array([[10.0, 1.0, 0.0], [1.0, 10.0, 0.0],
                                            [0.0, 0.0, 10.0]]))
    with pytest.raises(CocarryError, match="requested stiffness is not diagonal"):
        pack_admittance(ctrl)
    ctrl = AdmittanceController(3.0, 30.0, 15.0, 1.5, 6.0, 7.0, rate_limiter=RateLimiter())
    with pytest.raises(CocarryError, match="rate limiter"):
        pack_admittance(ctrl)

    class MyTank(EnergyTank):
        pass

    with pytest.raises(CocarryError, match="tank of type MyTank"):
        pack_admittance(AdmittanceController(3.0, 30.0, 15.0, 1.5, 6.0, 7.0, tank=MyTank()))

    class MyLimits(SafetyLimits):
        pass

    with pytest.raises(CocarryError, match="limits of type MyLimits"):
        pack_admittance(AdmittanceController(3.0, 30.0, 15.0, 1.5, 6.0, 7.0,
                                             limits=MyLimits()))

    class MyCtrl(AdmittanceController):
        pass

    with pytest.raises(CocarryError, match="expected an AdmittanceController"):
        pack_admittance(MyCtrl(3.0, 30.0, 15.0, 1.5, 6.0, 7.0))
    ctrl = _pipeline_like_ctrl()
    with pytest.raises(CocarryError, match="pipeline.ctrl is not"):
        pack_admittance(ctrl, SimpleNamespace(ctrl=None))
    with pytest.raises(CocarryError, match="reach_exponent"):
        pack_admittance(AdmittanceController(3.0, 30.0, 15.0, 1.5, 6.0, 7.0,
                                             limits=SafetyLimits(reach_exponent=800.0)))
    with pytest.raises(CocarryError, match="unknown admittance fault"):
        fault_code("something else", 100.0, 10.0)


def test_exact_building_blocks_match_python_numpy_and_mujoco():
    """The three places where the obvious arithmetic is *not* what Python computes (each
    may differ for a fraction of inputs, shown by the counts): ``x ** 2`` (libm pow), MuJoCo's
    ``mju_mulQuat`` (vectorised association) and numpy's ``x @ diag(d) @ x`` (OpenBLAS ddot
    with FMA). The kernel's versions agree with all of them on every sample."""
    from cocarry.control._admittance_kernel import _blas_quad, _mj_mulquat, _pysq
    from cocarry.control._math import quat_mul

    rng = np.random.default_rng(11)
    n_pow = n_quat = n_quad = 0
    for _ in range(20000):
        x = float(rng.standard_normal() * 10.0 ** rng.uniform(-3, 3))
        assert _same(_pysq(x, 2.0), x ** 2)
        n_pow += x * x != x ** 2
        a, b = rng.standard_normal(4), rng.standard_normal(4)
        ref = quat_mul(a, b)
        assert _same(_mj_mulquat(*a, *b), ref)
        a0, a1, a2, a3 = a
        b0, b1, b2, b3 = b
        n_quat += a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3 != ref[0]
        v, d = rng.standard_normal(3), rng.standard_normal(3) * 100.0
        ref = float(v @ np.diag(d) @ v)
        assert _same(_blas_quad(*v, *d), ref)
        n_quad += (v[0] * d[0] * v[0] + v[1] * d[1] * v[1]) + v[2] * d[2] * v[2] != ref
    # how often the obvious arithmetic differs depends on the machine: MuJoCo's binary gives
    # ~5900 of 20000 for the quaternion product everywhere, but libm's pow (glibc picks an FMA
    # variant per CPU) and OpenBLAS's ddot kernel (chosen per CPU: 5870 with the SkylakeX
    # kernel, 0 with the Haswell / Zen / Nehalem ones, OPENBLAS_CORETYPE=...) do not, so only
    # the equalities above are the test on every machine
    assert n_quat > 1000, (n_pow, n_quat, n_quad)


def _random_config(rng):
    def maybe(v):
        return None if rng.random() < 0.3 else v

    tank = None
    if rng.random() < 0.8:
        t_min = rng.uniform(0.0, 0.1)
        t_max = rng.uniform(0.5, 5.0)
        tank = EnergyTank(initial=rng.uniform(t_min, t_max), t_min=t_min, t_max=t_max,
                          t_enable=rng.uniform(t_min, t_max), fill_fraction=rng.uniform(0, 1),
                          passive_damping=rng.uniform(0, 20),
                          passive_rot_damping=rng.uniform(0, 2))
    limits = None
    if rng.random() < 0.8:
        ws = rng.random() < 0.7
        rs = maybe(rng.uniform(0.6, 1.0))
        inner = maybe(rng.uniform(0.15, 0.3))
        limits = SafetyLimits(
            max_speed=maybe(rng.uniform(0.1, 1.0)), max_angular_speed=maybe(rng.uniform(0.3, 2)),
            max_acceleration=maybe(rng.uniform(1, 10)),
            max_angular_acceleration=maybe(rng.uniform(1, 10)),
            workspace_min=np.array([-0.9, -0.9, 0.1]) if ws else None,
            workspace_max=np.array([0.9, 0.9, 1.0]) if ws else None,
            reach_start=rs, reach_max=1.1, inner_start=inner,
            inner_min=0.1, w_threshold=maybe(0.02), reach_stiffness_min=rng.uniform(0, 50))
    par = dict(mass=rng.uniform(0.5, 5, 3), damping=rng.uniform(-10, 60, 3),
               stiffness=rng.uniform(0, 100, 3), rot_mass=rng.uniform(0.05, 2, 3),
               rot_damping=rng.uniform(-1, 8, 3), rot_stiffness=rng.uniform(0, 10, 3))
    ctrl = AdmittanceController(**par, dt=0.002, tank=tank, limits=limits,
                                max_force=rng.uniform(50, 150), max_torque=rng.uniform(5, 20))
    ctrl.set_parameters(mass=par["mass"], damping=par["damping"], stiffness=par["stiffness"])
    q = rng.standard_normal(4)
    ctrl.reset(PD, q / np.linalg.norm(q), PD, q / np.linalg.norm(q))
    return ctrl


def test_random_configurations_and_inputs():
    """Fuzz: 40 random configurations (tank / limits / each limit on or off), random
    estimates, wrenches with spikes and NaNs, moving desired poses, manipulability dips."""
    rng = np.random.default_rng(2024)
    codes = set()
    for _ in range(40):
        ctrl = _random_config(rng)
        use_k, use_m = bool(rng.random() < 0.5), bool(rng.random() < 0.5)
        side = Side(ctrl, use_k=use_k, use_m=use_m)
        q_d = ctrl.q_c.copy()
        p_d = PD.copy()
        f = np.zeros(3)
        for _ in range(150):
            f = f + rng.normal(0, 5, 3)
            f *= 0.98
            fs, ts = f.copy(), rng.normal(0, 1.5, 3)
            if rng.random() < 0.03:
                fs[rng.integers(3)] = rng.choice([np.nan, np.inf, 1e3])
            p_d = p_d + rng.normal(0, 0.004, 3)
            w = rng.normal(0, 0.02, 3)
            q_d = np.array([1.0, *w]) @ np.array([[q_d[0], q_d[1], q_d[2], q_d[3]],
                                                  [-q_d[1], q_d[0], q_d[3], -q_d[2]],
                                                  [-q_d[2], -q_d[3], q_d[0], q_d[1]],
                                                  [-q_d[3], q_d[2], -q_d[1], q_d[0]]])
            q_d = q_d / np.linalg.norm(q_d) * rng.choice([1.0, 1.0, 1.0, -1.0, 1.3])
            est = (rng.uniform(-25, 60, 3), rng.uniform(0, 300, 3), rng.uniform(0.5, 6, 3))
            codes.add(side.step(fs, ts, p_d, q_d, est if rng.random() < 0.9 else None,
                                manip=rng.uniform(0.0, 0.04)))
    assert {0, F_NONFINITE_WRENCH, F_WRENCH_RANGE} <= codes, codes


def test_exact_building_blocks_under_another_openblas_kernel(other_openblas_coretype):
    # another machine = another OpenBLAS kernel (numpy's OpenBLAS picks one per CPU; the
    # variable forces one): the kernel calls numpy's own BLAS, so the equalities still hold
    # (and the test above must not depend on this machine's kernel rounding differently)
    import os
    import subprocess
    import sys

    env = dict(os.environ, OPENBLAS_CORETYPE=other_openblas_coretype)
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          f"{__file__}::test_exact_building_blocks_match_python_numpy_and_mujoco"],
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
