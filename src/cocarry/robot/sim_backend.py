"""The simulated UR10e behind the :class:`~cocarry.robot.backend.RobotBackend` interface.

``command_pose`` runs inverse kinematics (warm-started damped least squares) to a joint target;
``wait_period`` runs the joint PD with gravity compensation on the MuJoCo plant for one control
period (``substeps`` physics steps; the PD is a MuJoCo affine servo evaluated at every physics
step) and advances time by ``dt``. ``read`` returns the state with the flange force/torque
sensor's wrench, rotated to the base frame and signed as the *external* wrench on the tool (a
payload of mass ``m`` at rest reads ``-m g`` along base z), like the UR's ``getActualTCPForce``.
The computation is :mod:`cocarry.core.plant` (compiled; the simulation's own loop calls the same
functions); this class validates, owns the arrays and the MuJoCo data, and starts a run.

The simulated human (:class:`cocarry.human.HumanCoupling`, ``human=``) acts on the hand body once
per control period, before the physics steps, so the backend stays independent of what it
carries.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .. import DEFAULT_DT, GRAVITY
from .._validation import as_vector, positive
from ..core import plant as core
from ..core.mujoco_c import disableflags_view, time_view
from ..core.quat import quat_to_mat
from ..core.state import ROBOT_STATE
from ..errors import CocarryError
from .backend import RobotState

__all__ = ["DEFAULT_KD", "DEFAULT_KP", "SimBackend"]

DEFAULT_KP = np.array([8000.0, 8000.0, 4000.0, 1500.0, 1500.0, 800.0])
"""Joint PD stiffness [N·m/rad]. The thesis' gains (400, 400, 150, 100, 80, 40) left its end
effector visibly behind the compliant frame (thesis §4.2, ch. 7); these track within about a
millimetre. The PD runs at every physics step (``dt / substeps``), where ``ω·h`` stays below 0.05
for every joint with the model's armature."""
DEFAULT_KD = np.array([300.0, 300.0, 120.0, 30.0, 30.0, 18.0])
"""Joint PD damping [N·m·s/rad] (about critical for the joint inertias at the home pose)."""

_P, _S, _R = core.PLANT_PARAMS, core.PLANT_STATE, ROBOT_STATE
_NO_HUMAN = tuple(np.zeros(8) for _ in range(5))


class SimBackend:
    """MuJoCo UR10e: IK → joint PD + gravity → physics, at ``dt`` per cycle.

    Parameters
    ----------
    model:
        A compiled model containing the UR10e of :mod:`cocarry.robot.ur10e_model` (e.g. the
        co-carrying scene of :func:`cocarry.system.scene.build_scene`). Its timestep should be
        ``dt / substeps``.
    home_position, home_quat:
        TCP (flange) start pose in the base frame; ``start`` solves IK for it.
    q_seed:
        Joint angles to start the IK from (selects the arm configuration).
    dt, substeps:
        Control period [s] and physics steps per period.
    payload_mass, payload_com:
        The configured payload (kg, flange-frame centre of mass [m]) used for gravity
        compensation.
    kp, kd:
        Joint PD gains (default :data:`DEFAULT_KP`, :data:`DEFAULT_KD`).
    wrench_noise:
        Optional ``(n, 6)`` sensor error added to the wrench read at cycle ``k`` (row ``k % n``).
    wrench_bias:
        Optional ``(m, 4)`` rows ``[t, fx, fy, fz]``: a force offset of the sensor [N, base
        frame] added from time ``t`` [s] on (an F/T offset step).
    human:
        Optional :class:`cocarry.human.HumanCoupling` applying the simulated human's force.
    acceleration_feedforward:
        Add ``M_arm(q) q̈_d`` to the servo input, with ``q̈_d`` the finite difference of the IK
        joint velocity and ``M_arm`` the *bare arm's* joint inertia (no payload, no human: what a
        real controller knows). The PD alone is a ~6–8 Hz loop on the base joints; the
        admittance's own acceleration fed forward lets it track a light admittance (default
        off, as the thesis).
    """

    def __init__(self, model: mujoco.MjModel, home_position, home_quat, *, q_seed=None,
                 dt: float = DEFAULT_DT, substeps: int = 4, payload_mass: float = 0.0,
                 payload_com=(0.0, 0.0, 0.0), kp=None, kd=None, wrench_noise=None,
                 wrench_bias=None, human=None, acceleration_feedforward: bool = False):
        from . import ur10e_model as um
        from .kinematics import IKSolver, RobotModel

        self.dt = positive(dt, "dt")
        if int(substeps) != substeps or substeps < 1:
            raise CocarryError(f"substeps: expected a positive integer, got {substeps!r}")
        self.substeps = int(substeps)
        if abs(model.opt.timestep * self.substeps - self.dt) > 1e-9:
            raise CocarryError(f"model timestep {model.opt.timestep} s x substeps "
                               f"{self.substeps} != dt {self.dt} s")
        self.model = model
        self.data = mujoco.MjData(model)
        self.home_position = as_vector(home_position, "home_position", 3)
        self.home_quat = as_vector(home_quat, "home_quat", 4) / np.linalg.norm(home_quat)
        self.q_seed = (np.array([2.773, -1.697, 2.09, -0.393, 1.202, 0.0]) if q_seed is None
                       else as_vector(q_seed, "q_seed", 6))
        self.payload_mass = positive(payload_mass, "payload_mass", allow_zero=True)
        self.payload_com = as_vector(payload_com, "payload_com", 3)
        self.kp = DEFAULT_KP.copy() if kp is None else as_vector(kp, "kp", 6)
        self.kd = DEFAULT_KD.copy() if kd is None else as_vector(kd, "kd", 6)
        noise = np.zeros((0, 6)) if wrench_noise is None else np.asarray(wrench_noise, float)
        if noise.ndim != 2 or noise.shape[1] != 6 or not np.all(np.isfinite(noise)):
            raise CocarryError(f"wrench_noise: expected a finite (n, 6) array, got shape "
                               f"{noise.shape}")
        bias = np.zeros((0, 4)) if wrench_bias is None else np.asarray(wrench_bias, float)
        if bias.ndim != 2 or bias.shape[1] != 4 or not np.all(np.isfinite(bias)):
            raise CocarryError(f"wrench_bias: expected finite rows [t, fx, fy, fz], got shape "
                               f"{bias.shape}")
        self.max_torque = um.MAX_TORQUE.copy()
        self.acceleration_feedforward = bool(acceleration_feedforward)
        act = self._setup_servo(model)
        # kinematics on a private copy of the bare arm model (the IK target is the flange)
        self._ik = IKSolver(RobotModel(um.load_model(), site=um.FLANGE_SITE))
        ik, rob = self._ik, self._ik.robot
        self._flange_site = model.site(um.FLANGE_SITE).id
        self._flange_body = model.body(um.FLANGE_BODY).id
        gravcomp = bool(np.all(model.body_gravcomp[
            [model.body(f"{n}_link").id for n in um.LINK_NAMES]] == 1.0))
        contact_free = bool(np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
                            and model.npair == 0 and model.nflex == 0)
        step2 = (model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4
                 and not model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP
                 and mujoco.get_mjcb_control() is None and mujoco.get_mjcb_passive() is None)
        self.p = _P.new(
            dt=self.dt, substeps=self.substeps, flange_site=self._flange_site,
            flange_body=self._flange_body, fs_adr=model.sensor(um.FT_FORCE_SENSOR).adr[0],
            ts_adr=model.sensor(um.FT_TORQUE_SENSOR).adr[0], gravcomp=gravcomp, nv=model.nv,
            nq=model.nq, step2=step2, nosens=model.nplugin == 0,
            sensbit=int(mujoco.mjtDisableBit.mjDSBL_SENSOR),
            nocoll=int(mujoco.mjtDisableBit.mjDSBL_CONTACT) if contact_free else 0,
            payload_mass=self.payload_mass, payload_com=self.payload_com, gravity=GRAVITY,
            kp=self.kp, kd=self.kd, max_torque=self.max_torque, act=act,
            ik_step=um.MAX_JOINT_SPEED * self.dt * 1.5, q_min=rob.q_min, q_max=rob.q_max,
            ik_tp2=ik.tol_position ** 2, ik_to2=ik.tol_orientation ** 2,
            ik_lambda_min=ik.lambda_min, ik_lambda_max=ik.lambda_max,
            ik_w_threshold=ik.w_threshold, ik_max_step=ik.max_step, ik_iterations=4,
            fail_position=5e-3, fail_orientation=0.05, acc_ff=self.acceleration_feedforward,
            chain=rob.chain.array, noise=noise.shape, bias=bias.shape)
        _P.set(self.p, "noise", noise)
        _P.set(self.p, "bias", bias[np.argsort(bias[:, 0], kind="stable")])
        self.s = _S.new()
        arm_ptrs = (0, 0)
        self._arm = None
        if self.acceleration_feedforward:
            arm_model = um.load_model()
            self._arm = (arm_model, mujoco.MjData(arm_model))
            arm_ptrs = (arm_model._address, self._arm[1]._address)
        d = self.data
        self.mj = core.MJ(
            ptr=np.array([model._address, d._address, *arm_ptrs], np.int64),
            time=time_view(d), flags=disableflags_view(model), qpos=d.qpos, qvel=d.qvel,
            ctrl=d.ctrl, sensordata=d.sensordata, actuator_force=d.actuator_force,
            site_xpos=d.site_xpos, site_xmat=d.site_xmat, xpos=d.xpos, xmat=d.xmat,
            xfrc=d.xfrc_applied, body_mass=model.body_mass,
            arm_qpos=self._arm[1].qpos if self._arm else np.zeros(6))
        self.human = human
        self._st = _R.new()
        self._started = False
        self._stopped = False

    def _setup_servo(self, model) -> np.ndarray:
        """Turn the six torque motors into MuJoCo affine servos: ``τ = u − Kp q − Kd q̇`` with
        ``u = Kp q_d + Kd q̇_d + τ_g`` set once per period, clipped to the UR10e's torque
        limits; the PD then runs inside every physics step (its damping integrated implicitly by
        ``implicitfast``). Returns the actuator ids."""
        from . import ur10e_model as um

        ids = np.array([model.actuator(n).id for n in um.ACTUATOR_NAMES])
        model.actuator_gaintype[ids] = mujoco.mjtGain.mjGAIN_FIXED
        model.actuator_gainprm[ids, :] = 0.0
        model.actuator_gainprm[ids, 0] = 1.0
        model.actuator_biastype[ids] = mujoco.mjtBias.mjBIAS_AFFINE
        model.actuator_biasprm[ids, :] = 0.0
        model.actuator_biasprm[ids, 1] = -self.kp
        model.actuator_biasprm[ids, 2] = -self.kd
        model.actuator_ctrllimited[ids] = 0
        model.actuator_forcelimited[ids] = 1
        model.actuator_forcerange[ids, 0] = -self.max_torque
        model.actuator_forcerange[ids, 1] = self.max_torque
        return ids

    def _human_arrays(self):
        return (*self.human.core_arrays, True) if self.human is not None else (*_NO_HUMAN, False)

    # ------------------------------------------------------------------ interface
    def start(self) -> RobotState:
        """Reset the physics, put the arm at the IK solution of the home pose, at rest."""
        from ..core.human import coupling_apply

        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        R = quat_to_mat(self.home_quat)
        res = self._ik.solve(self.home_position, R, self.q_seed, max_iterations=300)
        if not res.success:
            raise CocarryError(f"robot home pose {self.home_position.tolist()} is not reachable "
                               f"(IK error {res.position_error:.3g} m)")
        d.qpos[:6] = res.q
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        self.s[:] = 0.0
        _S.set(self.s, "q_des", res.q)
        if self.human is not None:
            # hold the arm from the first instant (the human's force too), so the first sensor
            # reading is the arm at rest, not a free fall
            self.human.reset()
            cp, cs, ap, as_, ip = self.human.core_arrays
            coupling_apply(self.mj, cp, cs, ap, as_, ip, float(d.time))
        core.plant_hold(self.mj, self.p, self.s)
        self._started = True
        self._stopped = False
        # the simulated sensor has no offset, so zeroing it changes nothing: the raw reading
        # contains the payload's weight, as on a UR zeroed before the payload was attached
        return self.read()

    def read(self) -> RobotState:
        """The newest state (base frame; wrench = external wrench on the tool at the TCP)."""
        st = self._st
        core.plant_read(self.mj, self.p, self.s, st)
        g = _R.get
        return RobotState(t=g(st, "t"), q=g(st, "q"), qd=g(st, "qd"),
                          tcp_position=g(st, "tcp_position"), tcp_quat=g(st, "tcp_quat"),
                          wrench=g(st, "wrench"))

    def command_pose(self, position, quat) -> None:
        """IK to the compliant pose; the joint target moves at most the joint-speed limit."""
        if not self._started or self._stopped:
            raise CocarryError("command_pose: backend is not running (call start first)")
        pos = np.array(position, dtype=float)
        q = np.array(quat, dtype=float)
        if pos.shape != (3,) or q.shape != (4,):
            raise CocarryError(f"command_pose: expected position (3,) and quat (4,), got "
                               f"{pos.shape} and {q.shape}")
        core.plant_command(self.mj, self.p, self.s, pos, q)

    def wait_period(self) -> None:
        """Advance the physics by ``dt``: the human's force, then joint PD + gravity at every
        physics step."""
        if not self._started or self._stopped:
            raise CocarryError("wait_period: backend is not running (call start first)")
        core.plant_wait(self.mj, self.p, self.s, *self._human_arrays())

    def stop(self) -> None:
        """Hold the current position (idempotent)."""
        if self._started and not self._stopped:
            _S.set(self.s, "q_des", self.data.qpos[:6])
            _S.set(self.s, "qd_des", 0.0)
            _S.set(self.s, "qdd_des", 0.0)
        self._stopped = True

    # ------------------------------------------------------------------ inspection
    @property
    def q_desired(self) -> np.ndarray:
        """The IK joint target (6,) [rad] of the last :meth:`command_pose`."""
        return _S.get(self.s, "q_des")

    @property
    def ik_failures(self) -> int:
        """Cycles whose IK missed the pose by more than 5 mm / 0.05 rad."""
        return int(_S.get(self.s, "ik_failures"))

    @property
    def torque_saturated(self) -> int:
        """Cycles in which a joint torque reached its limit."""
        return int(_S.get(self.s, "torque_saturated"))

    @property
    def last_ik_error(self) -> float:
        """Position error [m] of the last IK solve."""
        return _S.get(self.s, "last_ik_error")

    @property
    def tau(self) -> np.ndarray:
        """Actuator torques (6,) [N·m] of the last physics step."""
        return _S.get(self.s, "tau")

    def gravity_torque(self) -> np.ndarray:
        """Joint torques holding the arm (payload share, or full g(q) without link gravcomp)."""
        return core.plant_gravity(self.mj, self.p)
