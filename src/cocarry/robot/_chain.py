"""The UR10e's serial chain read from a compiled MuJoCo model, for the compiled IK.

:func:`chain_from_model` extracts the constant data of the chain base -> joint bodies -> site
(body offsets, hinge axes and anchors, joint reference angles, the site's offset) into the flat
array :data:`cocarry.core.ik.CHAIN` that :func:`cocarry.core.ik.ik_solve` takes; so the IK uses
the model's kinematics, not a second description of the robot.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..core.ik import CHAIN
from ..errors import CocarryError

__all__ = ["Chain", "chain_from_model"]


class Chain:
    """Constant data of a 6-hinge serial chain from a base body to a site (all float64).

    ``pre_R[i], pre_p[i]``: fixed transform from joint body ``i-1`` (the base for ``i = 0``) to
    joint body ``i`` at zero joint angle; ``axis[i], anchor[i]``: hinge axis and anchor in body
    ``i``; ``q0[i]``: the joint's reference angle (MuJoCo ``qpos0``); ``site_R, site_p``: fixed
    transform from the last joint body to the site.
    """

    __slots__ = ("anchor", "array", "axis", "pre_R", "pre_p", "q0", "site_R", "site_p")

    def __init__(self, pre_R, pre_p, axis, anchor, q0, site_R, site_p):
        self.pre_R, self.pre_p, self.axis, self.anchor = pre_R, pre_p, axis, anchor
        self.q0, self.site_R, self.site_p = q0, site_R, site_p
        self.array = CHAIN.new(pre_R=pre_R, pre_p=pre_p, axis=axis, anchor=anchor, q0=q0,
                               site_R=site_R, site_p=site_p)
        """The same data as one flat array (:data:`cocarry.core.ik.CHAIN`)."""


def _local(model, b):
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, model.body_quat[b])
    return R.reshape(3, 3), model.body_pos[b].astype(float)


def chain_from_model(model, base_body: int, joint_ids, site_id: int) -> Chain:
    """Extract the chain base -> joint bodies -> site from a compiled model.

    Raises :class:`~cocarry.errors.CocarryError` when the joints are not single hinges on a
    serial chain of bodies from ``base_body`` to the site's body (other joints on the path, or
    bodies with several joints, cannot be represented).
    """
    joint_ids = [int(j) for j in joint_ids]
    bodies = [int(model.jnt_bodyid[j]) for j in joint_ids]
    for j, b in zip(joint_ids, bodies, strict=True):
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE or model.body_jntnum[b] != 1:
            raise CocarryError(f"IK chain: joint {model.joint(j).name!r} is not the only hinge "
                               "of its body")

    def path(frm: int, to: int) -> list[int]:
        """Bodies strictly after ``frm`` up to and including ``to`` (walking up from ``to``)."""
        out, b = [], to
        while b != frm:
            if b == 0:
                raise CocarryError("IK chain: the joints and the site are not on one serial "
                                   "chain from the base")
            out.append(b)
            b = int(model.body_parentid[b])
        return out[::-1]

    pre_R, pre_p = np.zeros((6, 3, 3)), np.zeros((6, 3))
    prev = base_body
    for i, b in enumerate(bodies):
        R, p = np.eye(3), np.zeros(3)
        between = path(prev, b)
        for k, bb in enumerate(between):
            if k < len(between) - 1 and model.body_jntnum[bb] != 0:
                raise CocarryError(f"IK chain: body {model.body(bb).name!r} between the joints "
                                   "has its own joint")
            Rl, pl = _local(model, bb)
            p = p + R @ pl
            R = R @ Rl
        pre_R[i], pre_p[i] = R, p
        prev = b
    R, p = np.eye(3), np.zeros(3)
    for bb in path(prev, int(model.site_bodyid[site_id])):
        if model.body_jntnum[bb] != 0:
            raise CocarryError(f"IK chain: body {model.body(bb).name!r} between the last joint "
                               "and the site has its own joint")
        Rl, pl = _local(model, bb)
        p = p + R @ pl
        R = R @ Rl
    Rs = np.empty(9)
    mujoco.mju_quat2Mat(Rs, model.site_quat[site_id])
    site_p = p + R @ model.site_pos[site_id]
    site_R = R @ Rs.reshape(3, 3)
    axis = np.array([model.jnt_axis[j] for j in joint_ids], dtype=float)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    anchor = np.array([model.jnt_pos[j] for j in joint_ids], dtype=float)
    q0 = np.array([model.qpos0[model.jnt_qposadr[j]] for j in joint_ids], dtype=float)
    return Chain(np.ascontiguousarray(pre_R), pre_p, axis, anchor, q0,
                 np.ascontiguousarray(site_R), site_p)
