"""Admittance controller vs closed-form second-order responses (eqs. 4.1–4.5)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cocarry.control import AdmittanceController, critically_damped
from cocarry.control._math import quat_conj, quat_mul, quat_to_rotvec
from cocarry.errors import CocarryError

DT = 0.002
K_ON, K_OFF, N = 500, 1000, 2500        # force on at 1 s, off at 2 s, 5 s total


def step_response(m, d, k, tau):
    """Unit-force step response of m x'' + d x' + k x = 1 at times tau >= 0 (closed form)."""
    tau = np.maximum(tau, 0.0)
    wn = np.sqrt(k / m)
    z = d / (2 * np.sqrt(m * k))
    if abs(z - 1) < 1e-12:
        return (1 - np.exp(-wn * tau) * (1 + wn * tau)) / k
    if z < 1:
        wd = wn * np.sqrt(1 - z * z)
        return (1 - np.exp(-z * wn * tau) * (np.cos(wd * tau) + z * wn / wd * np.sin(wd * tau))) / k
    r1, r2 = -wn * (z - np.sqrt(z * z - 1)), -wn * (z + np.sqrt(z * z - 1))
    return (1 + (r2 * np.exp(r1 * tau) - r1 * np.exp(r2 * tau)) / (r1 - r2)) / k


def pulse_analytic(m, d, k, amp):
    t = (np.arange(N) + 1) * DT             # output of step k is the state at (k + 1) dt
    return amp * (step_response(m, d, k, t - K_ON * DT) - step_response(m, d, k, t - K_OFF * DT))


def run(ctrl, force_dir, torque_dir, p_d, q_d, famp, tamp):
    ps, qs = np.empty((N, 3)), np.empty((N, 4))
    for i in range(N):
        on = K_ON <= i < K_OFF
        ps[i], qs[i] = ctrl.step(force_dir * famp * on, torque_dir * tamp * on, p_d, q_d)
    return ps, qs


QD = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])    # eq. 4.6: roll pi/2
PD = np.array([-0.25, 0.0, 0.25])


@pytest.mark.parametrize("zeta", [1.0, 0.3])
def test_translation_and_rotation_match_closed_form(zeta):
    m, k, mo, ko = 3.0, 15.0, 1.5, 7.0
    d = 2 * zeta * np.sqrt(m * k)
    do = 2 * zeta * np.sqrt(mo * ko)
    ctrl = AdmittanceController(mass=m, damping=d, stiffness=k, rot_mass=mo, rot_damping=do,
                                rot_stiffness=ko, dt=DT)
    fdir = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    tdir = np.array([0.3, 0.2, -1.0]) / np.linalg.norm([0.3, 0.2, -1.0])
    # small torque: the quaternion stiffness 2 eta eps K_o = K_o sin(theta) is linear to 3e-5
    ps, qs = run(ctrl, fdir, tdir, PD, QD, 10.0, 0.1)
    x_an = pulse_analytic(m, d, k, 10.0)
    x = (ps - PD) @ fdir
    assert np.abs(x - x_an).max() <= 1e-3 * np.abs(x_an).max()
    assert np.abs((ps - PD) - np.outer(x, fdir)).max() < 1e-12     # stays on the force axis
    th_an = pulse_analytic(mo, do, ko, 0.1)
    rv = np.array([quat_to_rotvec(quat_mul(q, quat_conj(QD))) for q in qs])   # base frame
    th = rv @ tdir
    assert np.abs(th - th_an).max() <= 1e-3 * np.abs(th_an).max()
    np.testing.assert_allclose(np.linalg.norm(qs, axis=1), 1.0, atol=1e-12)


def test_critically_damped_returns_without_overshoot():
    m, d, k = critically_damped(mass=3.0, stiffness=15.0)
    mo, do, ko = critically_damped(mass=1.5, stiffness=7.0)
    ctrl = AdmittanceController(mass=m, damping=d, stiffness=k, rot_mass=mo, rot_damping=do,
                                rot_stiffness=ko, dt=DT)
    ps, qs = run(ctrl, np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), PD, QD, 20.0, 3.0)
    x = ps[K_OFF:, 0] - PD[0]
    th = np.array([quat_to_rotvec(quat_mul(q, quat_conj(QD)))[2] for q in qs[K_OFF:]])
    assert x.max() > 0.5 and th.max() > 0.2           # it did move
    # after release: never crosses the desired pose; decays (e^-6.7 (1 + ...) ~ 1.2 % at 5 s)
    assert x.min() >= -1e-9 and th.min() >= -1e-9
    assert x[-1] < 2e-2 * x.max() and th[-1] < 2e-2 * th.max()
    # monotone return once the peak is passed
    ip = int(np.argmax(x))
    assert np.all(np.diff(x[ip:]) <= 1e-12)


def _rotational_ode(mo, do, Ko, torque_of_t):
    """Right-hand side of M_o dw + D_o w + 2 E^T K_o eps = tau, dq = 1/2 [0, w] * q (base-frame
    w, q = q_cd). E^T = eta I + S(eps) is written out independently of the controller; with it
    the elastic torque is the gradient of V = 2 eps^T K_o eps (dV/dt = (2 E^T K_o eps) . w)."""
    Mi = np.linalg.inv(np.atleast_2d(mo) * np.eye(3))

    def rhs(t, y):
        q, w = y[:4], y[4:]
        eta, eps = q[0], q[1:]
        S = np.array([[0, -eps[2], eps[1]], [eps[2], 0, -eps[0]], [-eps[1], eps[0], 0]])
        Et = eta * np.eye(3) + S
        wd = Mi @ (torque_of_t(t) - do * w - 2 * Et @ (Ko @ eps))
        qd = 0.5 * np.concatenate([[-eps @ w], eta * w + np.cross(w, eps)])
        return np.concatenate([qd, wd])

    return rhs


def test_large_rotation_matches_quaternion_ode_anisotropic():
    # nonlinear rotational law with an anisotropic K_o (where E and E^T differ), integrated
    # accurately by scipy for comparison
    mo, do, Ko = 1.5, 6.4807, np.diag([3.0, 7.0, 20.0])
    ctrl = AdmittanceController(mass=3, damping=13.4, stiffness=15, rot_mass=mo,
                                rot_damping=do, rot_stiffness=Ko, dt=DT)
    tdir = np.array([1.0, 1.0, 0.3]) / np.linalg.norm([1.0, 1.0, 0.3])
    _, qs = run(ctrl, np.zeros(3), tdir, PD, QD, 0.0, 8.0)
    rhs = _rotational_ode(mo, do, Ko, lambda t: 8.0 * tdir if 1.0 <= t < 2.0 else np.zeros(3))
    t_eval = (np.arange(N) + 1) * DT
    sol = solve_ivp(rhs, (0, t_eval[-1]), [1, 0, 0, 0, 0, 0, 0], t_eval=t_eval, rtol=1e-10,
                    atol=1e-12, max_step=DT / 2)
    rv_ref = np.array([quat_to_rotvec(q / np.linalg.norm(q)) for q in sol.y[:4].T])
    rv = np.array([quat_to_rotvec(quat_mul(q, quat_conj(QD))) for q in qs])
    assert np.linalg.norm(rv_ref, axis=1).max() > 0.5          # genuinely large angle
    assert np.abs(rv - rv_ref).max() <= 1e-3 * np.abs(rv_ref).max()


@pytest.mark.parametrize("Ko", [np.diag([1.0, 10.0, 50.0]),
                                np.array([[10.0, 4.0, 0.0], [4.0, 6.0, -2.0], [0.0, -2.0, 30.0]])])
def test_undamped_rotation_conserves_energy_for_anisotropic_stiffness(Ko):
    # D_o = 0, no torque, 1 rad initial offset about a skew axis: the stored energy
    # 1/2 w^T M_o w + 2 eps^T K_o eps must stay constant. With the thesis' printed 2 E K_o
    # (instead of 2 E^T K_o) it grows from 9.35 J to ~1e5 J in 10 s for K_o = diag(1, 10, 50).
    ax = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)
    q0 = np.r_[np.cos(0.5), np.sin(0.5) * ax]
    ctrl = AdmittanceController(np.eye(3), 10, 15, 0.05, 0.0, Ko, tank=None)
    ctrl.reset(position=np.zeros(3), quat=q0, desired_position=np.zeros(3),
               desired_quat=[1, 0, 0, 0])
    e0 = ctrl.energy()
    energies = []
    for _ in range(5000):                                          # 10 s
        ctrl.step(np.zeros(3), np.zeros(3), np.zeros(3), [1, 0, 0, 0])
        energies.append(ctrl.energy())
    assert e0 > 1.0 and np.abs(ctrl.dw).max() > 1.0               # it oscillates
    assert np.abs(np.array(energies) - e0).max() <= 1e-4 * e0


def test_anisotropic_rotation_with_default_tank_stays_bounded():
    # review evidence: D_o = 0.2 with the default tank went 9.35 J -> 220 J (29 rad/s)
    ax = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)
    q0 = np.r_[np.cos(0.5), np.sin(0.5) * ax]
    ctrl = AdmittanceController(np.eye(3), 10, 15, 0.05, 0.2, np.diag([1.0, 10.0, 50.0]))
    ctrl.reset(position=np.zeros(3), quat=q0, desired_position=np.zeros(3),
               desired_quat=[1, 0, 0, 0])
    e0 = ctrl.energy()
    emax = e0
    for _ in range(5000):
        ctrl.step(np.zeros(3), np.zeros(3), np.zeros(3), [1, 0, 0, 0])
        emax = max(emax, ctrl.energy())
    assert emax <= e0 * (1 + 1e-6)
    assert ctrl.energy() < 0.1 * e0                                # damped out


def test_parameters_replaceable_and_desired_pose_moving():
    ctrl = AdmittanceController(mass=3, damping=13.4164, stiffness=15, rot_mass=1.5,
                                rot_damping=6.4807, rot_stiffness=7, dt=DT)
    ref = AdmittanceController(mass=3, damping=13.4164, stiffness=15, rot_mass=1.5,
                               rot_damping=6.4807, rot_stiffness=7, dt=DT)
    f = np.array([0.0, 6.0, 0.0])
    for i in range(3000):
        p_d = PD + np.array([0.1 * np.sin(i * DT), 0.0, 0.05 * i * DT])   # moves every cycle
        p, _ = ctrl.step(f, np.zeros(3), p_d, QD)
        p0, _ = ref.step(f, np.zeros(3), PD, QD)
        # the offset dynamics do not depend on where the desired frame is
        np.testing.assert_allclose(p - p_d, p0 - PD, atol=1e-12)
    assert abs(ctrl.state().offset_position[1] - 6.0 / 15.0) < 1e-3
    # new stiffness and damping every cycle (an estimator's output), checked against an
    # independent exact solution of the same zero-order-hold schedule below
    y0, v0 = ctrl.dp[1], ctrl.dv[1]
    ks, ds, ys = _schedule_run(ctrl, f[1], PD, QD)
    y_ref = _zoh_reference(3.0, ks, ds, f[1], y0, v0)
    err = np.abs(ys - y_ref).max()
    assert err <= 1e-4 * np.abs(ys - ys[0]).max()      # measured 2e-6 (midpoint vs exact)
    lag = np.abs(ys[1:] - y_ref[:-1]).max()       # a one-cycle delay would be detected
    assert lag > 100 * err
    assert ctrl.tank.n_fallback == 0 and ctrl.state().fault is None
    np.testing.assert_allclose(np.diag(ctrl.used_parameters["stiffness"]),
                               [15.0, ks[-1], 15.0], rtol=0, atol=0)


def _schedule_run(ctrl, fy, p_d, q_d, n=1500):
    """Step ``ctrl`` with a force ``fy`` on y while replacing K_p[1,1] and D_p[1,1] every cycle."""
    t = np.arange(n) * DT
    ks = 30.0 + 10.0 * np.sin(2 * np.pi * 1.5 * t)                  # 20..40 N/m
    ds = 2 * np.sqrt(3.0 * ks) * (0.7 + 0.4 * np.cos(2 * np.pi * 0.7 * t))   # zeta 0.3..1.1
    ys = np.empty(n)
    for i in range(n):
        ctrl.stiffness = np.diag([15.0, ks[i], 15.0])
        ctrl.damping = [13.4164, ds[i], 13.4164]
        p, _ = ctrl.step([0.0, fy, 0.0], np.zeros(3), p_d, q_d)
        ys[i] = p[1] - p_d[1]
    return ks, ds, ys


def _zoh_reference(m, ks, ds, f, y0, v0):
    """Exact solution of m y'' + d_i y' + k_i y = f with (k_i, d_i) held over step i
    (matrix exponential of the augmented system) from ``y(0) = y0, y'(0) = v0``."""
    from scipy.linalg import expm

    x = np.array([y0, v0, 1.0])
    out = np.empty(len(ks))
    for i, (k, d) in enumerate(zip(ks, ds, strict=True)):
        A = np.array([[0.0, 1.0, 0.0], [-k / m, -d / m, f / m], [0.0, 0.0, 0.0]])
        x = expm(A * DT) @ x
        out[i] = x[0]
    return out


def test_critically_damped_helper_eq_4_6():
    m, d, k = critically_damped(mass=3.0, stiffness=15.0)
    assert d == pytest.approx(13.4164, abs=1e-4)
    assert critically_damped(mass=1.5, stiffness=7.0)[1] == pytest.approx(6.4807, abs=1e-4)
    m, d, k = critically_damped(damping=[13.4164, 20.0], stiffness=[15.0, 15.0])
    np.testing.assert_allclose(d / (2 * np.sqrt(m * k)), 1.0)
    with pytest.raises(CocarryError):
        critically_damped(mass=3.0)
    with pytest.raises(CocarryError):
        critically_damped(mass=-1.0, stiffness=2.0)


def test_bad_parameters_and_shapes_raise():
    kw = dict(mass=3, damping=13, stiffness=15, rot_mass=1.5, rot_damping=6, rot_stiffness=7)
    with pytest.raises(CocarryError, match="mass"):
        AdmittanceController(**{**kw, "mass": 0})
    with pytest.raises(CocarryError, match="symmetric"):
        AdmittanceController(**{**kw, "stiffness": [[1, 2, 0], [0, 1, 0], [0, 0, 1]]})
    with pytest.raises(CocarryError, match="stiffness"):
        AdmittanceController(**{**kw, "stiffness": -1})
    ctrl = AdmittanceController(**kw)
    with pytest.raises(CocarryError, match="shape|expected"):
        ctrl.step(np.zeros(2), np.zeros(3), PD, QD)
    with pytest.raises(CocarryError, match="unknown"):
        ctrl.set_parameters(spring=3)


def test_full_matrices_equal_rotated_diagonal_case():
    # general (non-diagonal, numpy) path vs diagonal (plain-float) path: rotating every parameter
    # matrix and the wrench by R must rotate the offsets by R (frame equivariance)
    from cocarry.control._math import euler_xyz_to_quat, quat_to_mat

    R = quat_to_mat(euler_xyz_to_quat([0.3, -0.7, 1.1]))
    diag = dict(mass=[3.0, 4.0, 2.0], damping=[13.0, 9.0, 20.0], stiffness=[15.0, 30.0, 8.0],
                rot_mass=[1.5, 1.0, 2.0], rot_damping=[6.5, 3.0, 5.0],
                rot_stiffness=[7.0, 4.0, 9.0])
    full = {k: R @ np.diag(v) @ R.T for k, v in diag.items()}
    a = AdmittanceController(**diag, dt=DT)
    b = AdmittanceController(**full, dt=DT)
    f, tq = np.array([5.0, -3.0, 2.0]), np.array([0.5, 1.0, -0.7])
    for i in range(1500):
        on = i < 600
        a.step(f * on, tq * on, PD, QD)
        b.step(R @ f * on, R @ tq * on, PD, QD)
        np.testing.assert_allclose(b.dp, R @ a.dp, atol=1e-12)
        np.testing.assert_allclose(b.q_cd[1:], R @ a.q_cd[1:], atol=1e-12)
    assert np.abs(a.q_cd[1:]).max() > 1e-3


def test_reset_validates_every_input():
    ctrl = AdmittanceController(mass=3, damping=13, stiffness=15, rot_mass=1.5, rot_damping=6,
                                rot_stiffness=7)
    z = np.zeros(3)
    q1 = [1.0, 0.0, 0.0, 0.0]
    bad = [dict(position=z, desired_position=[np.inf, 0, 0]),       # used to give p_c = nan
           dict(position=[np.nan, 0, 0]),
           dict(position=[0.0, 0.0]),                               # used to raise IndexError
           dict(position=z, desired_position=[1.0, 2.0]),
           dict(quat=[0.0, 0.0, 0.0, 0.0]),                         # used to store nan
           dict(quat=[1.0, 0.0, 0.0]),
           dict(quat=q1, desired_quat=[0.0, 0.0, 0.0, 0.0]),
           dict(quat=q1, desired_quat=[np.nan, 0, 0, 1]),
           dict(desired_position=z),                                 # offset to what?
           dict(desired_quat=q1)]
    for kw in bad:
        with pytest.raises(CocarryError, match="position|quat"):
            ctrl.reset(**kw)
    ctrl.reset(position=[0.1, 0.0, 0.0], quat=[2.0, 0.0, 0.0, 0.0], desired_position=z,
               desired_quat=[0.0, 0.0, 0.0, 3.0])                   # normalised
    np.testing.assert_allclose(ctrl.state().quat, q1)
    np.testing.assert_allclose(ctrl.q_cd, [0.0, 0.0, 0.0, -1.0], atol=1e-15)
    p, q = ctrl.step(z, z, z, [0.0, 0.0, 0.0, 1.0])
    assert np.all(np.isfinite(p)) and np.all(np.isfinite(q)) and ctrl.fault is None


def test_step_never_returns_a_non_finite_command():
    ctrl = AdmittanceController(mass=3, damping=13, stiffness=15, rot_mass=1.5, rot_damping=6,
                                rot_stiffness=7)
    z = np.zeros(3)
    p0, q0 = ctrl.step([1.0, 0, 0], [0, 0, 0.1], PD, QD)
    from cocarry.core.admittance import STATE

    for corrupt in ("dv", "dw", "dp", "q_cd", "p_c", "q_c"):    # corrupted state
        STATE.view(ctrl.core_arrays[1], corrupt)[0] = np.nan
        tank0 = ctrl.tank_level
        p, q = ctrl.step(z, z, PD, QD)
        assert np.all(np.isfinite(p)) and np.all(np.isfinite(q)), corrupt
        assert ctrl.fault is not None and "non-finite" in ctrl.fault
        assert np.isfinite(ctrl.tank_level) and ctrl.tank_level == tank0
        p, q = ctrl.step(z, z, PD, QD)                  # recovers on the next valid sample
        assert ctrl.fault is None and np.all(np.isfinite(p)) and np.all(np.isfinite(q))
        assert np.all(np.isfinite(ctrl.dp)) and np.all(np.isfinite(ctrl.q_cd))


def test_diagonal_fast_path_accepts_and_rejects_like_as_matrix3():
    from cocarry.control._math import as_matrix3
    from cocarry.errors import CocarryError as Err

    values = [np.array(v) for v in ([1.0, 2.0, 3.0], [0.0, 1.0, 2.0], [-1.0, 1.0, 2.0],
                                    [-0.0, 0.0, 0.0], [np.nan, 1.0, 1.0], [np.inf, 1.0, 1.0],
                                    [1e308, 1e308, 1e308], [5e-324, 1.0, 1.0])]
    values += [v.astype(np.float32) for v in values[:3]] + [np.array([1, 2, 3])]
    for name in ("mass", "damping", "stiffness", "rot_mass", "rot_damping", "rot_stiffness"):
        for v in values:
            ctrl = AdmittanceController(mass=3.0, damping=10.0, stiffness=15.0, rot_mass=1.5,
                                        rot_damping=6.0, rot_stiffness=7.0)
            try:
                ref = as_matrix3(v, name, positive_definite=name.endswith("mass"),
                                 allow_indefinite=name.endswith("damping"))
            except Err:
                ref = None
            if ref is None:
                with pytest.raises(Err):
                    ctrl.set_parameters(**{name: v})
            else:
                ctrl.set_parameters(**{name: v})
                assert np.array_equal(getattr(ctrl, name), ref), (name, v)


def test_singular_midpoint_system_takes_numpys_least_squares():
    """A (numerically) singular midpoint system falls back to least squares with numpy's
    default cutoff (rcond = eps * 3), as the Python path's np.linalg.lstsq(..., rcond=None) did;
    this matrix has sigma_min / sigma_max = 4e-16, between numba's default cutoff (eps) and
    numpy's, so the two defaults give 4e-23 vs 2.5e10 for v_x."""
    from cocarry.core.admittance import midpoint_velocities_arrays

    h = 0.002
    M = 1e-3 * np.eye(3)                       # 2M/h = I: A's entries survive 2M/h + D
    D = np.array([[4e-14, 1e-3, 0.0], [0.0, 101.0, 0.0], [0.0, 0.0, 101.0]]) - 2.0 / h * M
    A = 2.0 / h * M + D                        # what the step solves (non-symmetric on purpose)
    assert 0 < A[0, 0] < 1e-13
    K = np.zeros((3, 3))
    z = np.zeros(3)
    f = np.array([1.0, 2.0, 3.0])
    v, _ = midpoint_velocities_arrays(M, D, K, M, np.eye(3), K, f, z, 0.0, 0.0, z, z,
                                      np.array([1.0, 0.0, 0.0, 0.0]), z, h)
    ref = np.linalg.lstsq(A, f, rcond=None)[0]
    assert np.allclose(v, ref, rtol=1e-9, atol=1e-15)
