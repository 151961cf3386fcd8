"""The co-carrying scene in MuJoCo: UR10e + carried object + the human's hand.

Layout (all children of the UR10e's ``flange`` body, so the flange force/torque sensor measures
everything the object transmits)::

    wrist_3_link ── flange (F/T sensor site, TCP) ── object ── hand (point mass M_h, site "hand")

* ``object`` — a bar (solid cylinder) or box of ``length`` along the tool z axis, mass ``m``
  with its centre of mass at ``length/2``; or a massless link (the thesis' assumption, §7).
* ``hand`` — the human's grip at the far end: a point mass equal to the human's arm mass (the
  mean of the per-axis values; the per-axis remainder is applied as a force). It is rigidly
  attached to the object: the human grips the object, so the hand moves with it.

The human acts on ``hand`` through ``xfrc_applied`` with the muscle force
``K_h (x_h − x) + D_h (ẋ_h − ẋ)`` of :class:`cocarry.human.HumanArm` plus the support of the arm's
own weight ``M_h g``; the point mass provides the ``− M_h ẍ`` term of the arm model exactly (inside
the physics step, no delayed acceleration). The force the human applies to the object is then
read by a MuJoCo force sensor at the hand site (``hand_force``): the physics engine, not a
formula, produces both the interaction force and the wrench the robot measures, including the
object's weight and inertia and the torque from forces off the tool axis.

Robot gravity: the link bodies carry ``gravcomp = 1`` (the engine applies ``g(q)`` of the links
exactly, like the thesis' online gravity block); the payload's share ``J_comᵀ m g`` is computed in
the backend from the *configured* payload (like the UR's payload setting), so a wrong payload
setting shows up as a PD error, as on the real robot.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..errors import CocarryError
from ..human.coupling import HAND_BODY, HAND_FORCE_SENSOR, HAND_SITE

__all__ = ["HAND_BODY", "HAND_FORCE_SENSOR", "HAND_SITE", "OBJECT_BODY", "SceneSpec",
           "build_scene", "scene_spec", "spec_of"]

OBJECT_BODY = "object"


@dataclass(frozen=True)
class SceneSpec:
    """What the scene needs to know (SI units)."""

    object_kind: str = "bar"         # bar | box | massless
    length: float = 1.0              # TCP -> hand along tool z [m]
    mass: float = 3.0                # object mass [kg] (ignored for massless)
    radius: float = 0.02             # bar radius / box half width [m]
    hand_mass: float = 2.0           # human arm point mass [kg]
    timestep: float = 0.0005         # physics step [s]


def _object_inertia(kind: str, m: float, length: float, r: float) -> np.ndarray:
    """Principal inertia about the centre of mass (tool axes; z along the object)."""
    if kind == "bar":   # solid cylinder
        ixx = m * (3 * r * r + length * length) / 12.0
        return np.array([ixx, ixx, 0.5 * m * r * r])
    # box 2r x 2r x length
    w = 2 * r
    ixx = m * (w * w + length * length) / 12.0
    return np.array([ixx, ixx, m * (2 * w * w) / 12.0])


def spec_of(scen) -> SceneSpec:
    """The :class:`SceneSpec` of a :class:`~cocarry.system.scenario.Scenario` (its object, the
    human's mean arm mass as the hand's point mass, the physics step ``dt / substeps``)."""
    obj, hum = scen["object"], scen["human"]
    return SceneSpec(object_kind=obj["kind"], length=obj["length"], mass=obj["mass"],
                     radius=obj["radius"], hand_mass=float(np.mean(hum["mass"])),
                     timestep=scen.dt / scen["robot"]["substeps"])


def build_scene(spec: SceneSpec) -> mujoco.MjModel:
    """Compile the co-carrying model (see the module docstring)."""
    ms = scene_spec(spec)
    try:
        model = ms.compile()
    except Exception as exc:  # mujoco raises ValueError with the compiler's message
        raise CocarryError(f"scene: MuJoCo could not compile the model ({exc})") from None
    if not (np.any(model.geom_contype) or np.any(model.geom_conaffinity)) and model.npair == 0:
        # nothing can touch anything (the object is held, the human is a force): skip the
        # collision detection, ~12 % of mj_step; simulated values are bit-identical
        # (tests/system/test_physics.py)
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return model


def scene_spec(spec: SceneSpec) -> mujoco.MjSpec:
    """The co-carrying model as an uncompiled :class:`mujoco.MjSpec` (what :func:`build_scene`
    compiles; ``.to_xml()`` of its compiled form is the scene's MJCF, which the Rerun recording
    logs)."""
    from ..robot import ur10e_model as um

    if spec.object_kind not in ("bar", "box", "massless"):
        raise CocarryError(f"object kind: expected bar, box or massless, got {spec.object_kind!r}")
    if not (spec.length > 0 and spec.radius > 0 and spec.hand_mass > 0 and spec.mass >= 0):
        raise CocarryError(f"scene: bad dimensions {spec}")
    ms = um.build_spec(um.ModelOptions(timestep=spec.timestep))
    ms.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # link gravity compensated by the engine (exact g(q) of the links, see module docstring)
    for name in um.LINK_NAMES:
        ms.body(f"{name}_link").gravcomp = 1.0
    flange = ms.body(um.FLANGE_BODY)
    obj = flange.add_body(name=OBJECT_BODY)
    L, r = spec.length, spec.radius
    if spec.object_kind == "massless":
        obj.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, L],
                     size=[0.6 * r, 0, 0], mass=0.0, contype=0, conaffinity=0,
                     rgba=[0.85, 0.85, 0.85, 0.5])
    else:
        obj.explicitinertial = True
        obj.mass = spec.mass
        obj.ipos = [0, 0, L / 2]
        obj.inertia = _object_inertia(spec.object_kind, spec.mass, L, r)
        gtype = (mujoco.mjtGeom.mjGEOM_CYLINDER if spec.object_kind == "bar"
                 else mujoco.mjtGeom.mjGEOM_BOX)
        size = [r, L / 2, 0] if spec.object_kind == "bar" else [r, r, L / 2]
        obj.add_geom(type=gtype, pos=[0, 0, L / 2], size=size, mass=0.0, contype=0,
                     conaffinity=0, rgba=[0.85, 0.55, 0.2, 1])
    hand = obj.add_body(name=HAND_BODY, pos=[0, 0, L])
    hand.explicitinertial = True
    hand.mass = spec.hand_mass
    hand.ipos = [0, 0, 0]          # the grip point (MjSpec does not reset it to the origin)
    hand.inertia = [1e-5, 1e-5, 1e-5]
    hand.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.045, 0, 0], mass=0.0,
                  contype=0, conaffinity=0, rgba=[0.95, 0.75, 0.6, 1])
    hand.add_site(name=HAND_SITE, size=[0.01, 0, 0])
    ms.add_sensor(name=HAND_FORCE_SENSOR, type=mujoco.mjtSensor.mjSENS_FORCE,
                  objtype=mujoco.mjtObj.mjOBJ_SITE, objname=HAND_SITE)
    # a floor and light for the animation
    ms.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05], pos=[0, 0, -0.01],
                          rgba=[0.92, 0.92, 0.9, 1], contype=0, conaffinity=0)
    ms.worldbody.add_light(pos=[0.5, -1.0, 3.0], dir=[0, 0.3, -1])
    ms.visual.headlight.ambient = [0.35, 0.35, 0.35]
    ms.visual.headlight.diffuse = [0.6, 0.6, 0.6]
    ms.visual.global_.offwidth = 640
    ms.visual.global_.offheight = 480
    return ms
