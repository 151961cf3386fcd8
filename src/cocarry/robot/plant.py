"""A minimal MuJoCo plant for the control tests and thesis reproductions.

``Plant`` holds its own :class:`mujoco.MjData`, applies joint torques (zero-order hold over one
control period of ``dt``, split into ``substeps`` physics steps) and exposes ``q``/``qd``. The
full co-carrying simulation backend lives in :mod:`cocarry.robot.sim_backend` (system area).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .._validation import as_vector, positive
from ..errors import CocarryError
from . import ur10e_model as um


class Plant:
    """The UR10e (or an extended model) integrated by MuJoCo under torque control."""

    def __init__(self, model: mujoco.MjModel | None = None, dt: float = 0.002,
                 substeps: int = 4):
        self.model = model if model is not None else um.load_model()
        self.dt = positive(dt, "dt")
        if int(substeps) < 1:
            raise CocarryError("substeps: must be >= 1")
        self.model.opt.timestep = self.dt / int(substeps)
        self.substeps = int(substeps)
        self.data = mujoco.MjData(self.model)
        self.qadr = np.array([self.model.joint(n).qposadr[0] for n in um.JOINT_NAMES])
        self.dadr = np.array([self.model.joint(n).dofadr[0] for n in um.JOINT_NAMES])
        self.act = np.array([self.model.actuator(n).id for n in um.ACTUATOR_NAMES])

    def reset(self, q, qd=None) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qadr] = as_vector(q, "q", 6)
        if qd is not None:
            self.data.qvel[self.dadr] = as_vector(qd, "qd", 6)
        mujoco.mj_forward(self.model, self.data)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self.qadr].copy()

    @property
    def qd(self) -> np.ndarray:
        return self.data.qvel[self.dadr].copy()

    @property
    def t(self) -> float:
        return float(self.data.time)

    def step(self, tau) -> None:
        """Hold ``tau`` (6,) [N m] for one control period (clamped by the actuator ctrlrange)."""
        self.data.ctrl[self.act] = tau
        mujoco.mj_step(self.model, self.data, nstep=self.substeps)

    def site_pose(self, site: str = um.FLANGE_SITE):
        sid = self.model.site(site).id
        return (self.data.site_xpos[sid].copy(),
                self.data.site_xmat[sid].reshape(3, 3).copy())
