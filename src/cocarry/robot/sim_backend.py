"""The simulated UR10e behind the :class:`~cocarry.robot.backend.RobotBackend` interface.

``command_pose`` runs inverse kinematics (warm-started damped least squares,
:class:`cocarry.robot.kinematics.IKSolver`) to a joint target; ``wait_period`` runs the joint PD
with gravity compensation on the MuJoCo plant for one control period (``substeps`` physics steps;
the PD is a MuJoCo affine servo evaluated at every physics step)
and advances time by ``dt``. ``read`` returns the state with the flange force/torque sensor's
wrench, rotated to the base frame and signed as the *external* wrench on the tool (a payload of
mass ``m`` at rest reads ``-m g`` along base z), like the UR's ``getActualTCPForce``.

Anything else in the world (the simulated human) acts through ``world_hook(model, data, t)``,
called once per control period before the physics steps, so the backend stays independent of
what it carries.

Gravity compensation: in the co-carrying scene the link bodies have ``gravcomp = 1`` (the engine
applies the links' ``g(q)`` exactly); the payload's holding torque ``J_comᵀ m g`` is computed
here from the configured payload (mass and centre of mass in the flange frame), as the real
robot does from its payload setting. For a model without link ``gravcomp`` the full ``g(q)`` is
computed with ``mj_rne`` instead.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from .. import DEFAULT_DT
from .._validation import as_vector, positive
from ..errors import CocarryError
from ..geometry import quat_to_mat
from .backend import RobotState

__all__ = ["DEFAULT_KD", "DEFAULT_KP", "SimBackend"]

DEFAULT_KP = np.array([8000.0, 8000.0, 4000.0, 1500.0, 1500.0, 800.0])
"""Joint PD stiffness [N·m/rad]. The thesis' gains (400, 400, 150, 100, 80, 40) left its end
effector visibly behind the compliant frame (thesis §4.2, ch. 7); these track within about a
millimetre. The PD runs at every physics step (``dt / substeps``), where ``ω·h`` stays below 0.05
for every joint with the model's armature."""
DEFAULT_KD = np.array([300.0, 300.0, 120.0, 30.0, 30.0, 18.0])
"""Joint PD damping [N·m·s/rad] (about critical for the joint inertias at the home pose)."""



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
    world_hook:
        Optional ``hook(model, data, t)`` applying other forces (e.g. the human) each period.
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
                 world_hook: Callable | None = None, acceleration_feedforward: bool = False):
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
        self.world_hook = world_hook
        self._noise = None if wrench_noise is None else np.asarray(wrench_noise, float)
        if self._noise is not None and (self._noise.ndim != 2 or self._noise.shape[1] != 6):
            raise CocarryError(f"wrench_noise: expected shape (n, 6), got {self._noise.shape}")
        self.max_torque = um.MAX_TORQUE.copy()
        self._setup_servo(model)
        # kinematics on a private copy of the bare arm model (the IK target is the flange)
        self._ik = IKSolver(RobotModel(um.load_model(), site=um.FLANGE_SITE))
        self._ik_max_step = um.MAX_JOINT_SPEED * self.dt * 1.5
        self.acceleration_feedforward = bool(acceleration_feedforward)
        self._dyn = RobotModel(um.load_model(), site=um.FLANGE_SITE) \
            if self.acceleration_feedforward else None
        self._qdd_des = np.zeros(6)
        self._flange_site = model.site(um.FLANGE_SITE).id
        self._flange_body = model.body(um.FLANGE_BODY).id
        self._fs_adr = model.sensor(um.FT_FORCE_SENSOR).adr[0]
        self._ts_adr = model.sensor(um.FT_TORQUE_SENSOR).adr[0]
        self._link_gravcomp = bool(np.all(model.body_gravcomp[
            [model.body(f"{n}_link").id for n in um.LINK_NAMES]] == 1.0))
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))
        self._g = np.array([0.0, 0.0, -9.81])
        self._q_des = np.zeros(6)
        self._qd_des = np.zeros(6)
        self._cycle = 0
        self._started = False
        self._stopped = False
        self.ik_failures = 0
        self.torque_saturated = 0
        self.last_ik_error = 0.0
        self.tau = np.zeros(6)

    def _setup_servo(self, model) -> None:
        """Turn the six torque motors into MuJoCo affine servos: ``τ = u − Kp q − Kd q̇`` with
        ``u = Kp q_d + Kd q̇_d + τ_g`` set once per period. The PD then runs inside every
        physics step in C (and its damping is integrated implicitly by ``implicitfast``),
        instead of in Python per sub-step; torques are clipped to the UR10e's limits."""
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
        self._act = ids

    # ------------------------------------------------------------------ interface
    def start(self) -> RobotState:
        """Reset the physics, put the arm at the IK solution of the home pose, at rest."""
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
        # hold the arm from the first instant (gravity torque, and the world's forces), so the
        # first sensor reading is the arm at rest, not a free fall
        if self.world_hook is not None:
            self.world_hook(m, d, d.time)
        d.ctrl[self._act] = self.kp * res.q + self.gravity_torque()
        mujoco.mj_forward(m, d)
        self._q_des[:] = res.q
        self._qd_des[:] = 0.0
        self._qdd_des[:] = 0.0
        self._cycle = 0
        self._started = True
        self._stopped = False
        self.ik_failures = 0
        self.torque_saturated = 0
        # the simulated sensor has no offset, so zeroing it changes nothing: the raw reading
        # contains the payload's weight, as on a UR zeroed before the payload was attached
        return self.read()

    def read(self) -> RobotState:
        """The newest state (base frame; wrench = external wrench on the tool at the TCP)."""
        d = self.data
        R = d.site_xmat[self._flange_site].reshape(3, 3)
        s = d.sensordata
        f = -(R @ s[self._fs_adr:self._fs_adr + 3])
        tq = -(R @ s[self._ts_adr:self._ts_adr + 3])
        wrench = np.concatenate([f, tq])
        if self._noise is not None:
            wrench += self._noise[self._cycle % len(self._noise)]
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, d.site_xmat[self._flange_site])
        return RobotState(t=float(d.time), q=d.qpos[:6].copy(), qd=d.qvel[:6].copy(),
                          tcp_position=d.site_xpos[self._flange_site].copy(), tcp_quat=quat,
                          wrench=wrench)

    def command_pose(self, position, quat) -> None:
        """IK to the compliant pose; the joint target moves at most the joint-speed limit."""
        if not self._started or self._stopped:
            raise CocarryError("command_pose: backend is not running (call start first)")
        R = quat_to_mat(quat)
        res = self._ik.solve(position, R, self._q_des, max_iterations=4,
                             max_joint_step=self._ik_max_step)
        self.last_ik_error = res.position_error
        if res.position_error > 5e-3 or res.orientation_error > 0.05:
            self.ik_failures += 1
        qd = (res.q - self._q_des) / self.dt
        if self.acceleration_feedforward:
            self._qdd_des[:] = (qd - self._qd_des) / self.dt
        self._qd_des[:] = qd
        self._q_des[:] = res.q

    @property
    def q_desired(self) -> np.ndarray:
        """The IK joint target (6,) [rad] of the last :meth:`command_pose`."""
        return self._q_des.copy()

    def gravity_torque(self) -> np.ndarray:
        """Joint torques holding the arm (payload share, or full g(q) without link gravcomp)."""
        m, d = self.model, self.data
        if not self._link_gravcomp:
            rne = np.zeros(m.nv)
            qvel = d.qvel.copy()
            d.qvel[:] = 0.0
            mujoco.mj_rne(m, d, 0, rne)
            d.qvel[:] = qvel
            return rne[:6]
        if self.payload_mass <= 0:
            return np.zeros(6)
        R = d.xmat[self._flange_body].reshape(3, 3)
        point = d.xpos[self._flange_body] + R @ self.payload_com
        mujoco.mj_jac(m, d, self._jacp, self._jacr, point, self._flange_body)
        return -(self._jacp[:, :6].T @ (self.payload_mass * self._g))

    def wait_period(self) -> None:
        """Advance the physics by ``dt``: joint PD + gravity at every physics step."""
        if not self._started or self._stopped:
            raise CocarryError("wait_period: backend is not running (call start first)")
        m, d = self.model, self.data
        if self.world_hook is not None:
            self.world_hook(m, d, d.time)
        u = self.kp * self._q_des + self.kd * self._qd_des + self.gravity_torque()
        if self._dyn is not None:
            u += self._dyn.mass_matrix(d.qpos[:6]) @ self._qdd_des
        d.ctrl[self._act] = u
        step = mujoco.mj_step
        for _ in range(self.substeps):
            step(m, d)
        tau = d.actuator_force[self._act]
        if np.max(np.abs(tau) - self.max_torque) >= -1e-9:
            self.torque_saturated += 1
        self.tau = tau.copy()
        # sensors are computed at the start of mj_step; refresh them for the new state
        mujoco.mj_forward(m, d)
        self._cycle += 1

    def stop(self) -> None:
        """Hold the current position (idempotent)."""
        if self._started and not self._stopped:
            self._q_des[:] = self.data.qpos[:6]
            self._qd_des[:] = 0.0
            self._qdd_des[:] = 0.0
        self._stopped = True
