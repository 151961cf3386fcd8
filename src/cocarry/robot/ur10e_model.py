"""The UR10e as a MuJoCo model, generated from the published DH and inertial table.

Nothing is downloaded: the MJCF is written here from the numbers in
``shared/reference/ur10e.md`` (Universal Robots' "DH parameters for calculations of kinematics
and dynamics"). Geometry is primitive capsules/cylinders for visualisation only (no collisions by
default).

Frame convention (important)
----------------------------
Every link body ``<name>_link`` *is* the classic-DH frame ``i`` of the table, so the link inertials
(given in DH frame ``i``) are used verbatim. Classic DH composes
``T_{i-1,i} = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``: the joint rotates about ``z_{i-1}``
*before* the constant offset ``C_i = Tz(d_i) Tx(a_i) Rx(alpha_i)``. MuJoCo applies a joint *after*
the body offset, so body ``i`` is placed at ``C_i`` and its hinge axis/anchor are ``z_{i-1}``
expressed in frame ``i`` (``R_x(alpha)^T e_z`` through ``-C_i^{-1}`` origin); then
``C_i * Rot(C_i^{-1} z, theta) = Rz(theta) C_i`` exactly. The base body is DH frame 0 (the UR
controller's ``base`` frame; ROS' ``base_link`` is this frame turned by pi about z). The flange
body is DH frame 6 (z out of the tool flange, like UR's ``tool0``).

Names other modules rely on (see docs/control.md)
-------------------------------------------------
``BASE_BODY``      ``"base"``       DH frame 0 (fixed to its parent, world by default)
``JOINT_NAMES``    ``shoulder_pan_joint`` ... ``wrist_3_joint`` (hinges, in DH order)
``ACTUATOR_NAMES`` ``shoulder_pan`` ... ``wrist_3`` (torque motors, gear 1, ``ctrlrange`` = limit)
``FLANGE_BODY``    ``"flange"``     massless body welded to ``wrist_3_link`` (DH frame 6); attach
                   tools/carried objects as children of this body so the F/T sensor measures them
``FLANGE_SITE``    ``"flange"``     site at the flange origin (F/T sensor site)
``TCP_SITE``       ``"tcp"``        site at the tool centre point (flange + ``tcp_offset``)
``FT_FORCE_SENSOR``/``FT_TORQUE_SENSOR`` ``"ft_force"``/``"ft_torque"``: MuJoCo force/torque
                   sensors at ``FLANGE_SITE``: the wrench the flange body's subtree (tool, payload,
                   carried object, and anything pushing on them) exerts through the flange,
                   expressed in the flange frame (see :func:`ft_sign_note`)
``PAYLOAD_BODY``   ``"payload"``    optional payload body (only when ``payload_mass > 0``)
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from .._validation import as_vector, positive
from ..errors import CocarryError

__all__ = [
    "ACTUATOR_NAMES",
    "ARMATURE",
    "BASE_BODY",
    "DH_A",
    "DH_ALPHA",
    "DH_D",
    "FLANGE_BODY",
    "FLANGE_SITE",
    "FT_FORCE_RANGE",
    "FT_FORCE_SENSOR",
    "FT_TORQUE_RANGE",
    "FT_TORQUE_SENSOR",
    "JOINT_NAMES",
    "JOINT_RANGE",
    "LINK_COM",
    "LINK_INERTIA",
    "LINK_MASS",
    "LINK_NAMES",
    "MAX_JOINT_SPEED",
    "MAX_TORQUE",
    "PAYLOAD_BODY",
    "TCP_SITE",
    "ModelOptions",
    "build_spec",
    "build_xml",
    "load_model",
]

# --- Classic DH table (ur10e.md) ------------------------------------------------------------
DH_A = np.array([0.0, -0.6127, -0.57155, 0.0, 0.0, 0.0])
DH_D = np.array([0.1807, 0.0, 0.0, 0.17415, 0.11985, 0.11655])
DH_ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])

# --- Inertials: mass [kg], CoM in DH frame i [m], inertia about CoM in DH frame i axes ------
LINK_MASS = np.array([7.369, 13.051, 3.989, 2.1, 1.98, 0.615])
LINK_COM = np.array([
    [0.021, 0.0, 0.027],
    [0.38, 0.0, 0.158],
    [0.24, 0.0, 0.068],
    [0.0, 0.007, 0.018],
    [0.0, 0.007, 0.018],
    [0.0, 0.0, -0.026],
])
# columns: ixx, ixy, ixz, iyy, iyz, izz
LINK_INERTIA = np.array([
    [0.03408, 0.00002, -0.00425, 0.03529, 0.00008, 0.02156],
    [0.02814, 0.00005, -0.01561, 0.77068, 0.00002, 0.76943],
    [0.01014, 0.00008, 0.00916, 0.30928, 0.0, 0.30646],
    [0.00296, -0.00001, 0.0, 0.00222, -0.00024, 0.00258],
    [0.00296, -0.00001, 0.0, 0.00222, -0.00024, 0.00258],
    [0.00040, 0.0, 0.0, 0.00041, 0.0, 0.00034],
])

LINK_NAMES = ("shoulder", "upper_arm", "forearm", "wrist_1", "wrist_2", "wrist_3")
JOINT_NAMES = tuple(f"{n}_joint" for n in
                    ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"))
ACTUATOR_NAMES = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
MAX_TORQUE = np.array([330.0, 330.0, 150.0, 56.0, 56.0, 56.0])
MAX_JOINT_SPEED = np.deg2rad([120.0, 120.0, 180.0, 180.0, 180.0, 180.0])
FT_FORCE_RANGE = 100.0
"""Per-axis range of the e-Series wrist force/torque sensor [N] (ur10e.md)."""
FT_TORQUE_RANGE = 10.0
"""Per-axis range of the wrist torque channels [N m] (ur10e.md)."""
# +-2 pi on every joint; the elbow restricted to +-pi as in practice (self-collision).
JOINT_RANGE = np.array([[-2 * np.pi, 2 * np.pi]] * 6)
JOINT_RANGE[2] = [-np.pi, np.pi]
# Reflected rotor inertia (armature) [kg m^2]. NOT in the published table: an engineering
# estimate (rotor inertia x gear ratio^2 of 101:1 strain-wave gears; sizes 4/4/3/2/2/2). It does
# not change kinematics or gravity; it makes the discrete 500 Hz joint PD well-posed on the light
# wrist links. Pass ``armature=0`` for the bare table.
ARMATURE = np.array([2.5, 2.5, 1.0, 0.3, 0.3, 0.3])

BASE_BODY = "base"
FLANGE_BODY = "flange"
FLANGE_SITE = "flange"
TCP_SITE = "tcp"
PAYLOAD_BODY = "payload"
FT_FORCE_SENSOR = "ft_force"
FT_TORQUE_SENSOR = "ft_torque"

_LINK_RADIUS = (0.075, 0.075, 0.06, 0.045, 0.045, 0.045)


@dataclass
class ModelOptions:
    """Options of the generated model (all SI).

    payload_mass:  tool / carried mass rigidly on the flange [kg] (0 = none)
    payload_com:   its centre of mass in the flange frame [m]
    payload_inertia: (3,) principal inertia about the CoM, flange axes [kg m^2] (default: a
                   small sphere-like value so MuJoCo accepts a point-like mass)
    tcp_offset:    TCP position in the flange frame [m]
    armature:      (6,) reflected rotor inertia [kg m^2] (default :data:`ARMATURE`)
    joint_damping: (6,) viscous joint friction [N m s/rad] (default 0)
    timestep:      MuJoCo physics step [s]
    collisions:    give the robot geoms collision flags (default off: visual only)
    """

    payload_mass: float = 0.0
    payload_com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    payload_inertia: np.ndarray | None = None
    tcp_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    armature: np.ndarray = field(default_factory=lambda: ARMATURE.copy())
    joint_damping: np.ndarray = field(default_factory=lambda: np.zeros(6))
    timestep: float = 0.002
    collisions: bool = False

    def validated(self) -> ModelOptions:
        o = ModelOptions(
            payload_mass=positive(self.payload_mass, "payload_mass", allow_zero=True),
            payload_com=as_vector(self.payload_com, "payload_com", 3),
            payload_inertia=None if self.payload_inertia is None else
            as_vector(self.payload_inertia, "payload_inertia", 3),
            tcp_offset=as_vector(self.tcp_offset, "tcp_offset", 3),
            armature=_nonneg6(self.armature, "armature"),
            joint_damping=_nonneg6(self.joint_damping, "joint_damping"),
            timestep=positive(self.timestep, "timestep"),
            collisions=bool(self.collisions),
        )
        if o.payload_inertia is not None and np.any(o.payload_inertia <= 0):
            raise CocarryError("payload_inertia: principal inertias must be > 0")
        return o


def _nonneg6(v, name):
    arr = np.broadcast_to(as_vector(np.atleast_1d(v), name), (6,)).astype(float)
    if np.any(arr < 0):
        raise CocarryError(f"{name}: must be >= 0, got {arr}")
    return arr


def _f(v) -> str:
    return " ".join(f"{float(x):.10g}" for x in np.atleast_1d(v))


def build_xml(options: ModelOptions | None = None, **kwargs) -> str:
    """The MJCF text of the UR10e (see :class:`ModelOptions` for the keyword arguments)."""
    if options is None:
        options = ModelOptions(**kwargs)
    elif kwargs:
        raise CocarryError("build_xml: give either options or keyword arguments, not both")
    o = options.validated()
    col = 'contype="1" conaffinity="1"' if o.collisions else 'contype="0" conaffinity="0"'
    lines = [
        '<mujoco model="ur10e">',
        '  <compiler angle="radian" autolimits="true"/>',
        f'  <option timestep="{o.timestep:.10g}" gravity="0 0 -9.81" integrator="implicitfast"/>',
        '  <default><geom type="capsule" rgba="0.6 0.65 0.7 1" group="1" '
        f'{col}/></default>',
        "  <worldbody>",
        f'    <body name="{BASE_BODY}">',
        '      <geom type="cylinder" size="0.075 0.045" pos="0 0 0.045" rgba="0.3 0.3 0.35 1"/>',
    ]
    indent = "      "
    closes = []
    for i in range(6):
        a, d, al = DH_A[i], DH_D[i], DH_ALPHA[i]
        ca, sa = np.cos(al), np.sin(al)
        body_quat = [np.cos(al / 2), np.sin(al / 2), 0.0, 0.0]
        axis = [0.0, sa, ca]                      # z_{i-1} in frame i
        anchor = [-a, -sa * d, -ca * d]           # origin of frame i-1 in frame i
        ixx, ixy, ixz, iyy, iyz, izz = LINK_INERTIA[i]
        lo, hi = JOINT_RANGE[i]
        name = LINK_NAMES[i]
        lines += [
            f'{indent}<body name="{name}_link" pos="{_f([a, 0.0, d])}" quat="{_f(body_quat)}">',
            f'{indent}  <inertial pos="{_f(LINK_COM[i])}" mass="{LINK_MASS[i]:.10g}" '
            f'fullinertia="{_f([ixx, iyy, izz, ixy, ixz, iyz])}"/>',
            f'{indent}  <joint name="{JOINT_NAMES[i]}" type="hinge" pos="{_f(anchor)}" '
            f'axis="{_f(axis)}" range="{lo:.10g} {hi:.10g}" armature="{o.armature[i]:.10g}" '
            f'damping="{o.joint_damping[i]:.10g}"/>',
        ]
        # visual geometry: a capsule from the joint anchor to the frame origin (the link), plus
        # a short cylinder on the joint axis (the motor housing)
        r = _LINK_RADIUS[i]
        if np.linalg.norm(anchor) > 1e-6:
            lines.append(f'{indent}  <geom size="{r * 0.8:.4g}" fromto="{_f(anchor)} 0 0 0"/>')
        ax = np.asarray(axis)
        lines.append(
            f'{indent}  <geom type="cylinder" size="{r:.4g} {r * 0.9:.4g}" '
            f'fromto="{_f(np.asarray(anchor) - 0.9 * r * ax)} '
            f'{_f(np.asarray(anchor) + 0.9 * r * ax)}" rgba="0.2 0.45 0.75 1"/>'
        )
        closes.append(f"{indent}</body>")
        indent += "  "
    # flange (DH frame 6) with the F/T sensor site, TCP site, optional payload
    lines += [
        f'{indent}<body name="{FLANGE_BODY}">',
        f'{indent}  <site name="{FLANGE_SITE}" size="0.01" rgba="1 0.5 0 1"/>',
        f'{indent}  <site name="{TCP_SITE}" pos="{_f(o.tcp_offset)}" size="0.008" '
        'rgba="0 1 0 1"/>',
    ]
    if o.payload_mass > 0:
        inert = o.payload_inertia
        if inert is None:
            inert = np.full(3, 0.4 * o.payload_mass * 0.02**2)   # 2 cm sphere
        lines += [
            f'{indent}  <body name="{PAYLOAD_BODY}">',
            f'{indent}    <inertial pos="{_f(o.payload_com)}" mass="{o.payload_mass:.10g}" '
            f'diaginertia="{_f(inert)}"/>',
            f'{indent}  </body>',
        ]
    lines.append(f"{indent}</body>")
    lines += list(reversed(closes))
    lines += ["    </body>", "  </worldbody>", "  <actuator>"]
    for j, (jn, an) in enumerate(zip(JOINT_NAMES, ACTUATOR_NAMES, strict=True)):
        lim = MAX_TORQUE[j]
        lines.append(f'    <motor name="{an}" joint="{jn}" gear="1" ctrlrange="{-lim:g} {lim:g}"/>')
    lines += [
        "  </actuator>",
        "  <sensor>",
        f'    <force name="{FT_FORCE_SENSOR}" site="{FLANGE_SITE}"/>',
        f'    <torque name="{FT_TORQUE_SENSOR}" site="{FLANGE_SITE}"/>',
        "  </sensor>",
        "</mujoco>",
    ]
    return "\n".join(lines) + "\n"


def build_spec(options: ModelOptions | None = None, **kwargs) -> mujoco.MjSpec:
    """An editable :class:`mujoco.MjSpec` of the UR10e.

    Extend it before compiling, e.g. to carry a bar through the F/T sensor::

        spec = build_spec()
        bar = spec.body(FLANGE_BODY).add_body(name="bar", pos=[0, 0, 0.05])
        bar.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.015, 0.5, 0], mass=3.0, ...)
        model = spec.compile()

    To mount the robot elsewhere set ``spec.body(BASE_BODY).pos/quat``.
    """
    return mujoco.MjSpec.from_string(build_xml(options, **kwargs))


def load_model(options: ModelOptions | None = None, **kwargs) -> mujoco.MjModel:
    """Compile the UR10e model (:class:`mujoco.MjModel`)."""
    return mujoco.MjModel.from_xml_string(build_xml(options, **kwargs))


def ft_sign_note() -> str:
    """How the flange F/T sensors read (checked in tests/robot/test_model.py)."""
    return ("ft_force/ft_torque are MuJoCo force/torque sensors on the flange site: the wrench "
            "transmitted from wrist_3_link to the flange subtree, in the flange frame. A payload "
            "of mass m at rest reads +m*g along the flange-frame direction of world 'up'.")
