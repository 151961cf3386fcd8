"""Batch closed-loop data: a simulated human leading an ideal admittance-controlled robot.

The robot is an ideal position-controlled point (it tracks its command exactly) running a per-axis
admittance ``M_a ẍ_c + D_a ẋ_c = f_measured``; its commanded position is ``x = x_c + p(t)`` where
``p`` is the optional perturbation probe. The human (:class:`~cocarry.human.HumanArm`) reacts to
the object's motion with its impedance and pulls it towards its intention. This is the data
source of the impedance experiments and tests; the full MuJoCo loop lives in ``cocarry.system``.
"""

from __future__ import annotations

import numpy as np

from .. import DEFAULT_DT
from .._validation import as_vector, positive
from ..errors import CocarryError
from ..trajectories.trajectory import Trajectory
from .arm import HumanArm

__all__ = ["simulate_interaction", "task_intention"]


def task_intention(start, goal, t_start: float, move_time: float, duration: float,
                   dt: float = DEFAULT_DT):
    """A minimum-jerk point-to-point intention from ``start`` to ``goal`` (3,) [m], moving during
    ``[t_start, t_start + move_time]``, at rest elsewhere, sampled over ``[0, duration]``."""
    from ..trajectories.minjerk import flash_hogan

    start = as_vector(start, "start", 3)
    goal = as_vector(goal, "goal", 3)
    positive(move_time, "move_time")
    positive(duration, "duration")
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    m = flash_hogan(start, goal, move_time, t=np.clip(t - t_start, 0.0, move_time))
    moving = ((t > t_start) & (t < t_start + move_time))[:, None]
    return Trajectory(t=t, position=m.position, velocity=np.where(moving, m.velocity, 0.0),
                      acceleration=np.where(moving, m.acceleration, 0.0))


def simulate_interaction(arm: HumanArm, duration: float, *, probe=None,
                         admittance_mass: float = 8.0, admittance_damping: float = 40.0,
                         x0=None, position_noise: float = 0.0, dt: float | None = None,
                         seed: int | None = 0) -> Trajectory:
    """Simulate ``duration`` seconds of co-carrying; returns the *recorded* data.

    Returns a :class:`~cocarry.trajectories.Trajectory` with ``position`` (measured robot/object
    position, plus ``position_noise`` [m] white noise if given), ``velocity``/``acceleration``
    (true), ``force`` (the wrist-sensor reading: human force + the arm's sensor noise), and
    ``extras`` ``fx_true..``, ``xh_x..`` (intention), ``probe_x..``. ``meta['truth']`` holds the
    true parameters at the start and ``meta['truth_end']`` at the end.
    """
    dt = arm.dt if dt is None else positive(dt, "dt")
    duration = positive(duration, "duration")
    ma = positive(admittance_mass, "admittance_mass")
    da = positive(admittance_damping, "admittance_damping", allow_zero=True)
    n = int(round(duration / dt)) + 1
    if n < 3:
        raise CocarryError("duration: need at least 3 samples")
    t = np.arange(n) * dt
    if probe is not None:
        pp, pv, pa = probe.sample(t)
    else:
        pp = pv = pa = np.zeros((n, 3))
    xc = arm.intention(0.0)[0].copy() if x0 is None else as_vector(x0, "x0", 3).copy()
    arm.reset()
    X, V, A, F, FT = (np.empty((n, 3)) for _ in range(5))
    xprev = xc.copy()                 # x_c at k-1 (start at rest)
    noise_free = np.zeros(3)
    for k in range(n):
        if arm.grip is None:
            # implicit central-difference (Verlet) step, so that the recorded velocity and
            # acceleration are exactly the central differences of the recorded positions and
            # the human reacts to exactly that motion. The arm is affine in (v, a):
            # f = g0 − D_h v_c − M_h a_c with g0 the force for the probe's v, a alone.
            p = arm.parameters(t[k])
            Mh, Dh = p["mass"], p["damping"]
            g0 = arm.force(t[k], xc + pp[k], pv[k], pa[k])
            e = arm.measure(noise_free)
            # (M_a + M_h) a_c + (D_a + D_h) v_c = g0 + e, a_c = (X+ − 2x + X−)/dt²,
            # v_c = (X+ − X−)/(2dt)  →  linear in X+
            Am = (ma * np.eye(3) + Mh) / dt**2 + (da * np.eye(3) + Dh) / (2 * dt)
            rhs = (g0 + e + (ma * np.eye(3) + Mh) @ (2 * xc - xprev) / dt**2
                   + (da * np.eye(3) + Dh) @ xprev / (2 * dt))
            xnext = np.linalg.solve(Am, rhs)
            vc = (xnext - xprev) / (2 * dt)
            ac = (xnext - 2 * xc + xprev) / dt**2
            x, v, a = xc + pp[k], vc + pv[k], ac + pa[k]
            f_true = g0 - Dh @ vc - Mh @ ac
            f_meas = f_true + e
            xprev, xc = xc, xnext
        else:
            # five-parameter arm (internal state): explicit step, one-sample lag in a_c
            vc = (xc - xprev) / dt
            x, v = xc + pp[k], vc + pv[k]
            f_true, f_meas = arm.sense(t[k], x, v, pa[k])
            ac = (f_meas - da * vc) / ma
            a = ac + pa[k]
            xprev, xc = xc, xc + dt * (vc + dt * ac)
        X[k], V[k], A[k], F[k], FT[k] = x, v, a, f_meas, f_true
    xh, _ = arm.intention.sample(t)
    rng = np.random.default_rng(seed)
    Xm = X + rng.standard_normal(X.shape) * position_noise if position_noise > 0 else X
    extras = {}
    for j, ax in enumerate("xyz"):
        extras[f"f{ax}_true"] = FT[:, j]
        extras[f"xh_{ax}"] = xh[:, j]
        extras[f"probe_{ax}"] = pp[:, j]
    meta = {"source": "simulate_interaction", "truth": arm.truth(0.0),
            "truth_end": arm.truth(float(t[-1])), "dt": dt,
            "admittance": {"mass": ma, "damping": da}}
    return Trajectory(t=t, position=Xm, velocity=V, acceleration=A, force=F, extras=extras,
                      meta=meta)
