"""Each safety limit driven into, and faulty wrench input never reaching the robot."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.control import AdmittanceController, ControlStack, SafetyLimits
from cocarry.control._math import mat_to_quat, quat_conj, quat_mul, quat_to_rotvec
from cocarry.errors import CocarryError
from cocarry.robot import ur10e
from cocarry.robot.plant import Plant

DT = 0.002
PD = np.array([0.6, -0.17, 0.5])
QD = np.array([0.0, 1.0, 0.0, 0.0])        # tool pointing down


def _ctrl(limits, **kw):
    base = dict(mass=3.0, damping=13.4164, stiffness=15.0, rot_mass=1.5, rot_damping=6.4807,
                rot_stiffness=7.0)
    base.update(kw)
    return AdmittanceController(**base, dt=DT, limits=limits)


def _run(ctrl, f, tq, n, p_d=PD, q_d=QD):
    ps, qs = [], []
    for _ in range(n):
        p, q = ctrl.step(f, tq, p_d, q_d)
        ps.append(p)
        qs.append(q)
    return np.array(ps), np.array(qs)


def _speeds(ps):
    return np.linalg.norm(np.diff(ps, axis=0), axis=1) / DT


def test_tcp_speed_limit():
    f = np.array([60.0, 40.0, 0.0])
    free, _ = _run(_ctrl(None, stiffness=0.0, damping=5.0), f, np.zeros(3), 1000)
    assert _speeds(free).max() > 2.0                             # would be far too fast
    lim = SafetyLimits(max_acceleration=None, workspace_min=None, workspace_max=None,
                       reach_start=None)
    ctrl = _ctrl(lim, stiffness=0.0, damping=5.0)
    ps, _ = _run(ctrl, f, np.zeros(3), 1000)
    v = _speeds(ps)
    assert v.max() <= 0.25 + 1e-9 and v.max() > 0.2499          # driven into the limit
    assert "speed" in ctrl.state().limits_active
    # the offset state follows the command (no wind-up): after release the speed decays from
    # the limited 0.25 m/s like the free mass-damper, v = 0.25 exp(-d t / m)
    ps2, _ = _run(ctrl, np.zeros(3), np.zeros(3), 400)
    t = (np.arange(1, 400)) * DT
    assert np.all(_speeds(ps2) <= 0.25 * np.exp(-5.0 / 3.0 * t) + 1e-3)


def test_tcp_acceleration_limit():
    lim = SafetyLimits(max_acceleration=1.0, max_speed=None, workspace_min=None,
                       workspace_max=None, reach_start=None)
    ctrl = _ctrl(lim)
    ps, _ = _run(ctrl, np.array([0.0, 0.0, 50.0]), np.zeros(3), 500)
    v = np.diff(np.vstack([PD, ps]), axis=0) / DT
    a = np.linalg.norm(np.diff(v, axis=0), axis=1) / DT
    assert a.max() <= 1.0 + 1e-6 and a.max() > 0.999


def test_angular_speed_and_acceleration_limits():
    lim = SafetyLimits(max_angular_speed=0.5, max_angular_acceleration=2.0, max_speed=None,
                       max_acceleration=None, workspace_min=None, workspace_max=None,
                       reach_start=None)
    ctrl = _ctrl(lim, rot_stiffness=0.0, rot_damping=1.0, rot_mass=0.05)
    _, qs = _run(ctrl, np.zeros(3), np.array([0.0, 0.0, 9.0]), 800)
    w = np.array([quat_to_rotvec(quat_mul(b, quat_conj(a))) for a, b in zip(qs[:-1], qs[1:],
                                                                               strict=True)]) / DT
    sp = np.linalg.norm(w, axis=1)
    acc = np.linalg.norm(np.diff(w, axis=0), axis=1) / DT
    assert sp.max() <= 0.5 + 1e-6 and sp.max() > 0.499
    assert acc.max() <= 2.0 + 1e-4


def test_workspace_box():
    lim = SafetyLimits(workspace_min=[0.3, -0.5, 0.3], workspace_max=[0.8, 0.5, 0.9],
                       max_speed=None, max_acceleration=None, reach_start=None)
    ctrl = _ctrl(lim, stiffness=0.0)
    ps, _ = _run(ctrl, np.array([40.0, 0.0, -40.0]), np.zeros(3), 1500)
    assert np.all(ps >= lim.workspace_min - 1e-12) and np.all(ps <= lim.workspace_max + 1e-12)
    assert ps[-1, 0] == pytest.approx(0.8) and ps[-1, 2] == pytest.approx(0.3)   # at the walls
    # pulling back leaves the wall immediately (offset state was projected, no wind-up)
    ps2, _ = _run(ctrl, np.array([-40.0, 0.0, 40.0]), np.zeros(3), 50)
    assert ps2[-1, 0] < 0.8 - 1e-3


def test_reachability_stiffening_fig_7_1():
    lim = SafetyLimits(max_speed=None, max_acceleration=None, workspace_min=None,
                       workspace_max=None, reach_start=1.0, reach_max=1.2, inner_start=None,
                       reach_stiffness_min=0.0, reach_stiffness_max=3000.0)
    r = np.linspace(0.9, 1.2, 301)
    s = np.array([lim.reach_stiffness(x) for x in r])
    assert s[r <= 1.0].max() == 0.0 and s[-1] == pytest.approx(3000.0)
    assert np.all(np.diff(s) >= 0) and np.all(np.diff(s, 2)[r[1:-1] > 1.0] > 0)   # convex rise
    # push radially outwards with 80 N and no admittance stiffness: stops inside the reach
    c = lim.reach_center
    start = c + np.array([0.9, 0.0, 0.0])
    ctrl = _ctrl(lim, stiffness=0.0, damping=60.0)
    ps, _ = _run(ctrl, np.array([80.0, 0.0, 0.0]), np.zeros(3), 4000, p_d=start)
    rr = np.linalg.norm(ps - c, axis=1)
    assert rr.max() < 1.2
    r_end = rr[-1]                                 # equilibrium s(r) (r - r_start) = F
    assert lim.reach_stiffness(r_end) * (r_end - 1.0) == pytest.approx(80.0, rel=1e-3)
    free, _ = _run(_ctrl(None, stiffness=0.0, damping=60.0), np.array([80.0, 0.0, 0.0]),
                   np.zeros(3), 4000, p_d=start)
    assert np.linalg.norm(free[-1] - c) > 1.5      # without it the frame leaves the reach


def test_inner_cylinder_stiffening_keeps_the_tcp_off_the_base_axis():
    lim = SafetyLimits(max_speed=None, max_acceleration=None, workspace_min=None,
                       workspace_max=None, reach_start=None, inner_start=0.25, inner_min=0.12)
    assert lim.inner_stiffness(0.3) == 0.0 and lim.inner_stiffness(0.12) == pytest.approx(3000)
    start = np.array([0.4, 0.1, 0.5])
    push = np.array([-60.0, -15.0, 0.0])                 # towards the base axis
    ctrl = _ctrl(lim, stiffness=0.0, damping=60.0)
    ps, _ = _run(ctrl, push, np.zeros(3), 3000, p_d=start)
    rho = np.linalg.norm(ps[:, :2], axis=1)
    assert rho.min() > 0.12 and "reach_inner" in ctrl.state().limits_active
    r_end = rho[-1]
    assert lim.inner_stiffness(r_end) * (0.25 - r_end) == pytest.approx(np.linalg.norm(push),
                                                                           rel=2e-2)
    free, _ = _run(_ctrl(None, stiffness=0.0, damping=60.0), push, np.zeros(3), 3000, p_d=start)
    assert np.linalg.norm(free[:, :2], axis=1).min() < 0.05


def test_singularity_damping_and_joint_speeds_through_wrist_singularity():
    qa = np.array([0.0, -1.4, 1.6, -1.8, 0.3, 0.0])
    qb = np.array([0.0, -1.4, 1.6, -1.8, -0.3, 0.0])
    stack = ControlStack(_ctrl(None))
    plant = Plant()
    plant.reset(qa)
    stack.reset(qa)
    q_prev = stack.q_ik.copy()
    max_ratio, engaged, w_min = 0.0, 0, np.inf
    for i in range(2000):
        s = min(1.0, i / 1500)
        T = ur10e.forward_kinematics((1 - s) * qa + s * qb)     # desired path through q5 = 0
        tau = stack.step(np.zeros(3), np.zeros(3), T[:3, 3], mat_to_quat(T[:3, :3]),
                         plant.q, plant.qd)
        plant.step(tau)
        max_ratio = max(max_ratio, float(np.max(np.abs(stack.q_ik - q_prev) / DT
                                                / ur10e.MAX_JOINT_SPEED)))
        q_prev = stack.q_ik.copy()
        engaged += "singularity" in stack.admittance.limits.active
        w_min = min(w_min, stack.admittance.limits.manipulability)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= ur10e.MAX_TORQUE)
    assert w_min < 0.005 and engaged > 0              # it went close and the damping acted
    assert max_ratio <= 1.0 + 1e-9                    # IK joint speeds within UR limits
    T_end = ur10e.forward_kinematics(qb)
    assert np.linalg.norm(ur10e.forward_kinematics(stack.q_ik)[:3, 3] - T_end[:3, 3]) < 2e-3
    # the extra damping: same push, at the singular pose, moves the frame slower
    lim = SafetyLimits(max_speed=None, max_acceleration=None, workspace_min=None,
                       workspace_max=None, reach_start=None)
    slow, fast = _ctrl(lim), _ctrl(None)
    lim.manipulability = 0.002
    ps, _ = _run(slow, np.array([10.0, 0, 0]), np.zeros(3), 200)
    pf, _ = _run(fast, np.array([10.0, 0, 0]), np.zeros(3), 200)
    assert ps[-1, 0] - PD[0] < 0.5 * (pf[-1, 0] - PD[0])


@pytest.mark.parametrize("bad", [np.array([np.nan, 0, 0]), np.array([np.inf, 0, 0]),
                                 np.array([500.0, 0, 0])])
def test_faulty_wrench_holds_last_safe_command(bad):
    ctrl = _ctrl(SafetyLimits())
    p_last, q_last = _run(ctrl, np.array([5.0, 0, 0]), np.zeros(3), 100)
    p, q = ctrl.step(bad, np.zeros(3), PD, QD)
    np.testing.assert_array_equal(p, p_last[-1])
    np.testing.assert_array_equal(q, q_last[-1])
    assert ctrl.fault is not None and ctrl.n_faults == 1
    # torque channel too
    p, _ = ctrl.step(np.zeros(3), np.array([0, 0, np.nan]), PD, QD)
    np.testing.assert_array_equal(p, p_last[-1])
    assert ctrl.n_faults == 2 and np.all(np.isfinite(ctrl.dp))
    # valid input resumes smoothly (velocity was zeroed, limits bound the restart)
    p2, _ = ctrl.step(np.array([5.0, 0, 0]), np.zeros(3), PD, QD)
    assert ctrl.fault is None and ctrl.last_fault is not None
    assert np.linalg.norm(p2 - p_last[-1]) <= 0.25 * DT + 1e-12


def test_faults_never_reach_the_joint_torques():
    q0 = ur10e.HOME.copy()
    stack = ControlStack(_ctrl(None))
    plant = Plant()
    plant.reset(q0)
    p_d, q_d = stack.reset(q0)
    rng = np.random.default_rng(0)
    for i in range(1500):
        f = np.array([8.0, 0.0, 0.0]) + rng.normal(0, 0.3, 3)
        if i % 7 == 0:
            f[rng.integers(3)] = [np.nan, np.inf, -1e4][i % 3]
        tau = stack.step(f, np.zeros(3), p_d, q_d, plant.q, plant.qd)
        assert np.all(np.isfinite(tau))
        plant.step(tau)
    assert stack.admittance.n_faults == len(range(0, 1500, 7))
    # it still complies (a fault zeroes the offset velocity, so repeated faults slow it down)
    assert np.all(np.isfinite(plant.q)) and stack.admittance.p_c[0] > p_d[0] + 0.02


def test_nothing_to_hold_raises():
    ctrl = _ctrl(None)
    with pytest.raises(CocarryError, match="nothing to hold"):
        ctrl.step([0, 0, 0], [0, 0, 0], [np.nan, 0, 0], QD)
    with pytest.raises(CocarryError):
        SafetyLimits(workspace_min=[0, 0, 0], workspace_max=[0, 1, 1])


def test_default_wrench_limits_are_the_ur10e_sensor_range():
    # ur10e.md: wrist F/T sensor range about +-100 N, +-10 N m. A reading at the range end is
    # saturated (the true wrench may be larger) and must not pass; 150 N / 30 N m used to.
    ctrl = _ctrl(None)
    assert (ctrl.max_force, ctrl.max_torque) == (100.0, 10.0)
    z = np.zeros(3)
    for f, tq in (([120.0, 0, 0], z), ([0, -100.0, 0], z), (z, [0, 0, 10.0]), (z, [25.0, 0, 0])):
        n = ctrl.n_faults
        ctrl.step(f, tq, PD, QD)
        assert ctrl.n_faults == n + 1 and "range" in ctrl.fault
    ctrl.step([99.9, 0, 0], [0, 9.99, 0], PD, QD)
    assert ctrl.fault is None
