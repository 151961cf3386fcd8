"""The simulation's 500 Hz loop, compiled: read → controller → IK → human + physics → log.

:func:`run_cycles` runs cycles ``k0 .. k1 − 1`` of a run (the Python caller runs it in chunks and
reports progress between them; all state lives in the arrays, so a chunk boundary changes
nothing). Row ``k`` of the log holds the state at ``t_k``, what the controller computed from it,
and the human during ``[t_k, t_k+1)``. The loop stops after the cycle in which the controller
reports a fault or the physics diverges.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types

from .clock import now_ns
from .entry import ADM_STEP, EST_RESET, EST_STEP, PRED_RESET, PRED_STEP
from .human import ARM_STATE, COUPLING_STATE, intention_at
from .jit import jit
from .log import LOG
from .pipeline import CONTROLLER, CYCLE_OUT, controller_step
from .plant import PLANT_STATE, plant_command, plant_read, plant_wait
from .small import put
from .state import ROBOT_STATE

__all__ = ["PHYSICS_DIVERGED", "loop_cached", "loop_signature", "run_cycles"]

PHYSICS_DIVERGED = 100
"""The stop code of :func:`run_cycles` when a joint angle became non-finite."""

_L = LOG.ix
_O = CYCLE_OUT.ix
_R = ROBOT_STATE.ix
_PS = PLANT_STATE.ix
_AS = ARM_STATE.ix
_CS = COUPLING_STATE.ix
_STATE_SIZE = ROBOT_STATE.size
_OUT_SIZE = CYCLE_OUT.size


@jit
def run_cycles(k0, k1, C, F, mj, plant_p, plant_s, cp, cs, ap, as_, ip, L, status):
    """Cycles ``k0 .. k1 − 1`` into the log rows ``L[k]`` (:data:`LOG`); returns the number of
    the last cycle run + 1 and writes the stop code to ``status[0]`` (0: ran to ``k1``; a
    controller fault code; :data:`PHYSICS_DIVERGED`)."""
    st = np.zeros(_STATE_SIZE)
    out = np.zeros(_OUT_SIZE)
    xh = np.empty(3)
    vh = np.empty(3)
    status[0] = 0
    for k in range(k0, k1):
        plant_read(mj, plant_p, plant_s, st)
        t0 = now_ns()
        fault = controller_step(C, F, st, out)
        t1 = now_ns()
        plant_command(mj, plant_p, plant_s, out[_O.p_c], out[_O.q_c])
        diverged = plant_wait(mj, plant_p, plant_s, cp, cs, ap, as_, ip, True)
        row = L[k]
        row[_L.t] = st[_R.t]
        put(row[_L.tcp], st[_R.tcp_position])
        put(row[_L.tcp_quat], st[_R.tcp_quat])
        put(row[_L.q], st[_R.q])
        put(row[_L.wrench_raw], st[_R.wrench])
        put(row[_L.force], out[_O.force])
        put(row[_L.torque], out[_O.torque])
        put(row[_L.p_c], out[_O.p_c])
        put(row[_L.q_c], out[_O.q_c])
        put(row[_L.p_d], out[_O.p_d])
        put(row[_L.x_hat], out[_O.x_hat])
        put(row[_L.adm_mass], out[_O.adm_mass])
        put(row[_L.adm_damping], out[_O.adm_damping])
        put(row[_L.adm_stiffness], out[_O.adm_stiffness])
        row[_L.tank] = out[_O.tank]
        row[_L.speed_limited] = out[_O.speed_limited]
        row[_L.ctrl_us] = (t1 - t0) * 1e-3
        put(row[_L.q_ik], plant_s[_PS.q_des])
        put(row[_L.hand], cs[_CS.last_x])
        intention_at(ip, st[_R.t], xh, vh)
        put(row[_L.hand_intended], xh)
        put(row[_L.human_force], cs[_CS.interaction])
        for i in range(3):
            row[_L.human_mass][i] = as_[_AS.mass][4 * i]
            row[_L.human_damping][i] = as_[_AS.damping][4 * i]
            row[_L.human_stiffness][i] = as_[_AS.stiffness][4 * i]
        if fault != 0:
            status[0] = fault
            return k + 1
        if diverged:
            status[0] = PHYSICS_DIVERGED
            return k + 1
    return k1


def loop_signature(mj) -> tuple:
    """The argument types of :func:`run_cycles` for the MuJoCo arrays ``mj``
    (:class:`~cocarry.core.plant.MJ`), built without a predictor, estimator or admittance object:
    every array is float64 (the log 2-D, the status int64) and the stages are function pointers
    of the entry signatures (:mod:`.entry`), the same for every kind. ``run_cycles.compile`` of
    it compiles the loop before any stage's entry exists (a cold start compiles the entries in
    another process meanwhile: :func:`cocarry.system.runner.prepare`)."""
    a = types.float64[::1]
    ctrl = numba.typeof(CONTROLLER(*[np.zeros(1)] * len(CONTROLLER._fields)))
    fns = types.Tuple([types.FunctionType(sig) for sig in
                       (PRED_STEP, PRED_RESET, EST_STEP, EST_RESET, ADM_STEP)])
    return (types.int64, types.int64, ctrl, fns, numba.typeof(mj), a, a, a, a, a, a, a,
            types.float64[:, ::1], types.int64[::1])


def loop_cached(mj) -> bool:
    """Whether numba's disk cache holds :func:`run_cycles` for these arrays (loaded if so)."""
    if not isinstance(run_cycles, numba.core.registry.CPUDispatcher) or run_cycles._cache is None:
        return True
    sig = loop_signature(mj)
    if sig in run_cycles.overloads:
        return True
    cres = run_cycles._cache.load_overload(sig, run_cycles.targetctx)   # as Dispatcher.compile
    if cres is None:
        return False
    run_cycles.add_overload(cres)
    return True
