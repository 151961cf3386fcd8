"""Energy tank: a non-passive parameter schedule diverges without it and stays bounded with it."""

from __future__ import annotations

import numpy as np
import pytest

from cocarry.control import AdmittanceController, EnergyTank, RateLimiter
from cocarry.errors import CocarryError

DT = 0.002
QD = np.array([1.0, 0, 0, 0])
PD = np.array([0.5, 0.0, 0.5])


def _ctrl(tank, **kw):
    base = dict(mass=3.0, damping=13.4164, stiffness=15.0, rot_mass=1.5, rot_damping=6.4807,
                rot_stiffness=7.0)
    base.update(kw)
    return AdmittanceController(**base, dt=DT, tank=tank)


def _negative_damping_run(tank, n=5000):
    ctrl = _ctrl(tank)
    ctrl.damping = -20.0            # variable damping's lower bound b_lb = -20
    ctrl.rot_damping = -2.0
    x, h, t_lvl, work = [], [], [], []
    W = 0.0
    p_prev = PD.copy()
    for i in range(n):
        f = np.array([10.0, 0.0, -5.0]) if i < 50 else np.zeros(3)
        tq = np.array([0.0, 0.5, 0.0]) if i < 50 else np.zeros(3)
        p, _ = ctrl.step(f, tq, PD, QD)
        W += f @ (p - p_prev)       # exact for the midpoint rule: f . v_mid dt
        p_prev = p
        q_cd = ctrl.q_cd
        x.append(np.linalg.norm(p - PD))
        h.append(ctrl.energy())
        t_lvl.append(ctrl.tank_level)
        work.append(W)
        assert np.all(np.isfinite(q_cd))
    return ctrl, np.array(x), np.array(h), np.array(t_lvl), np.array(work)


def test_negative_damping_diverges_without_tank():
    ctrl, x, _, _, _ = _negative_damping_run(None)
    # eigenvalues of 3 s^2 - 20 s + 15: +5.8 and +0.87 1/s -> exponential growth
    assert x[-1] > 1e6 * x[60]
    assert ctrl.used_parameters["damping"][0, 0] == -20.0


def test_negative_damping_bounded_with_tank_and_tank_is_logged():
    tank = EnergyTank(initial=1.0, t_max=2.0)
    ctrl, x, h, lvl, work = _negative_damping_run(tank)
    assert x.max() < 0.5                        # bounded (the pulse alone moves ~0.1 m)
    assert x[-1] < 0.05                         # and it settles: passive damping takes over
    assert tank.n_fallback > 0                  # the tank did run empty and fall back
    assert lvl.min() >= tank.t_min - 1e-12 and lvl.max() <= tank.t_max + 1e-12
    # passivity of (offset dynamics + tank): stored energy never exceeds what was put in
    # (+ the rotational pulse's work: 0.5 N m through < 0.01 rad)
    assert np.all(h + lvl <= 1.0 + work + 0.5 * 0.01 + 1e-9)
    st = ctrl.state()
    assert st.tank_level == pytest.approx(lvl[-1])


def test_constant_passive_parameters_untouched_by_tank():
    a, b = _ctrl(EnergyTank()), _ctrl(None)
    for i in range(1500):
        f = np.array([5.0, 0, 0]) * (i < 500)
        pa, qa = a.step(f, [0, 0, 0.4 * (i < 500)], PD, QD)
        pb, qb = b.step(f, [0, 0, 0.4 * (i < 500)], PD, QD)
        assert np.array_equal(pa, pb) and np.array_equal(qa, qb)
    assert a.tank.n_fallback == 0 and a.tank_level == pytest.approx(2.0)


def test_stiffness_pumping_needs_the_tank():
    # parametric pumping: raise K at the turning points (|x| largest), drop it while moving
    # away; the spring gains 1/2 dK x^2 every half period. Diverges unless tanked.
    def run(tank):
        ctrl = _ctrl(tank, damping=1.0, stiffness=15.0)
        ctrl.step(np.array([20.0, 0, 0]), np.zeros(3), PD, QD)
        h0 = ctrl.energy() + ctrl.tank_level if tank is not None else ctrl.energy()
        peak = 0.0
        for _ in range(8000):
            x, v = ctrl.dp[0], ctrl.dv[0]
            ctrl.stiffness = 5.0 if x * v > 0 else 60.0      # soft when moving away
            p, _ = ctrl.step(np.zeros(3), np.zeros(3), PD, QD)
            peak = max(peak, abs(p[0] - PD[0]))
        return peak, abs(ctrl.dp[0]) + abs(ctrl.dv[0]), h0

    peak_free, end_free, _ = run(None)
    peak_tank, end_tank, e0 = run(EnergyTank(initial=0.05, t_max=0.1, t_enable=0.02))
    assert end_free > 1.0                        # blew up
    # passivity bound: 1/2 K_min x^2 <= H + T <= H0 + T0 (the tank only recycles dissipation)
    assert peak_tank <= np.sqrt(2 * e0 / 5.0) + 1e-9
    assert end_tank < 1.0


def test_rate_limiter_bounds_parameter_change():
    ctrl = AdmittanceController(mass=3, damping=10, stiffness=15, rot_mass=1.5, rot_damping=6,
                                rot_stiffness=7, dt=DT,
                                rate_limiter=RateLimiter(damping=1000.0, stiffness=100.0))
    ctrl.damping = 500.0
    ctrl.stiffness = 15.0 + 100.0
    prev = ctrl.used_parameters
    for _ in range(200):
        ctrl.step(np.zeros(3), np.zeros(3), PD, QD)
        cur = ctrl.used_parameters
        assert np.abs(cur["damping"] - prev["damping"]).max() <= 1000.0 * DT + 1e-9
        assert np.abs(cur["stiffness"] - prev["stiffness"]).max() <= 100.0 * DT + 1e-9
        prev = cur
    assert cur["damping"][0, 0] == pytest.approx(10 + 1000 * 0.4)
    assert cur["stiffness"][0, 0] == pytest.approx(15 + 100 * 0.4)


def test_tank_settings_validated():
    with pytest.raises(CocarryError):
        EnergyTank(t_min=1.0, t_enable=0.5)
    with pytest.raises(CocarryError):
        EnergyTank(fill_fraction=2.0)


def test_rate_limiter_rejects_bad_rates():
    for bad in (-100.0, 0.0, float("nan"), float("inf"), "fast"):
        with pytest.raises(CocarryError, match="mass"):
            RateLimiter(mass=bad)
    with pytest.raises(CocarryError, match="rot_stiffness"):
        RateLimiter(rot_stiffness=-1.0)
    assert RateLimiter(mass=None).limit("mass", np.eye(3), 5 * np.eye(3), DT) is not None
    # review evidence: RateLimiter(mass=-100) drove the used mass to -7 kg in 50 steps
    ctrl = _ctrl("default", mass=3.0)
    ctrl.rate_limiter = RateLimiter(mass=100.0)
    ctrl.mass = 3.0001
    for _ in range(50):
        ctrl.step([1.0, 0, 0], np.zeros(3), PD, QD)
    np.testing.assert_allclose(np.diag(ctrl.used_parameters["mass"]), 3.0001)


def test_rate_limited_full_matrices_stay_positive_definite():
    # both endpoints positive definite, but clamping every element by the same step gives an
    # indefinite matrix (eigenvalue -0.064): the limiter must stay on the segment between them
    cur = np.array([[6.349, 2.553, -3.646], [2.553, 1.908, -2.218], [-3.646, -2.218, 2.753]])
    req = np.array([[6.395, -2.67, 3.51], [-2.67, 1.72, -2.221], [3.51, -2.221, 2.895]])
    rate = 2.67 / DT
    assert np.linalg.eigvalsh(cur)[0] > 0 and np.linalg.eigvalsh(req)[0] > 0
    assert np.linalg.eigvalsh(cur + np.clip(req - cur, -2.67, 2.67))[0] < 0   # the trap
    lim = RateLimiter(mass=rate, stiffness=rate)
    for name in ("mass", "stiffness"):
        m, n = cur.copy(), 0
        while not np.array_equal(m, req):
            new = lim.limit(name, m, req, DT)
            assert np.abs(new - m).max() <= rate * DT * (1 + 1e-12)          # rate respected
            assert np.linalg.eigvalsh(new)[0] > 0
            np.testing.assert_allclose(new, new.T)
            m, n = new, n + 1
            assert n < 10
    # through the controller: the used rotational stiffness stays PSD every cycle
    ctrl = _ctrl("default", rot_stiffness=cur, rate_limiter=RateLimiter(rot_stiffness=rate))
    ctrl.rot_stiffness = req
    for _ in range(5):
        ctrl.step(np.zeros(3), [0.1, 0, 0], PD, QD)
        assert np.linalg.eigvalsh(ctrl.used_parameters["rot_stiffness"])[0] >= 0
    np.testing.assert_allclose(ctrl.used_parameters["rot_stiffness"], req)
