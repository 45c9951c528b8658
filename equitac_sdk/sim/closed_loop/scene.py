"""The MuJoCo scene of the closed-loop tasks, built in code with MjSpec.

One builder for every task: the UR5 from the shipped URDF (the same joint
origins, axes and limits RobotKinematics loads, so MuJoCo and Pinocchio agree
on the TCP to 1e-6 m; tests/test_closed_loop_scene.py checks it), joint
position actuators, a parallel gripper whose pad centre is the TCP
(TcpConfig default: 0.15 m out along tool0 z, z = finger normal), and below
the TCP a body on two slide joints along TCP x, y (the in-hand slip, issue 23)
and a hinge about TCP z: the held object, at T_tcp_held = Trans(d) @ Rot_z(theta).
The hinge angle is the in-hand yaw, the slides the object's shift on the pad;
their dry friction (the grip: friction coefficient times grip force) and
damping hold the object against gravity and contacts, a poke is a torque on
the hinge and a slip push a force on the slides. The task adds the held
object's geometry (in TCP coordinates at hinge 0) and its fixtures (mocap
bodies, moved at reset). Nothing here knows about success or experts.

Units: m, rad, kg, N m. World = UR5 base_link (z up), table top at z = 0.
Collision groups: the arm and the gripper collide with nothing; the held
object (contype 2) collides with fixtures (contype 1) only.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from equitac_sdk.errors import ConfigError
from equitac_sdk.kinematics import TcpConfig, ur5_urdf_text

#: Physics substeps per env step (1/30 s): timestep = 1/30/16 s = 2.08 ms.
SUBSTEPS_PER_STEP = 16
ENV_DT_S = 1.0 / 30.0
#: Joint position servo gains (N m / rad, N m s / rad) and armature (kg m^2), per UR5 joint.
ARM_KP = (4000.0, 4000.0, 3000.0, 800.0, 800.0, 600.0)
ARM_KV = (120.0, 120.0, 80.0, 20.0, 20.0, 12.0)
ARM_ARMATURE_KG_M2 = (0.4, 0.4, 0.3, 0.06, 0.06, 0.04)
#: Nominal UR5 link masses (kg), ROS-Industrial ur_description.
UR5_LINK_MASS_KG = {"shoulder_link": 3.7, "upper_arm_link": 8.393, "forearm_link": 2.275,
                    "wrist_1_link": 1.219, "wrist_2_link": 1.219, "wrist_3_link": 0.1879}
ARM_JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
              "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
#: Collision bits of the held object and of the fixtures.
HELD_CONTYPE, FIXTURE_CONTYPE = 2, 1

_GREY = [0.72, 0.74, 0.78, 1.0]
_DARK = [0.2, 0.2, 0.22, 1.0]


@dataclass(frozen=True)
class HingeParams:
    """The in-hand hinge about TCP z: dry friction (N m), viscous damping (N m s/rad), range (rad).

    MuJoCo's dry friction is a soft constraint: with a light object and the
    default solver settings the object creeps under gravity (measured: 16 deg
    of a brush in 4 s). The armature and the stiff friction solver settings
    below hold it (creep < 0.03 deg in 4 s at 37 deg); the armature stands for
    the grasped object's rotational inertia in the pads.
    """

    frictionloss_nm: float
    damping_nms_per_rad: float
    range_rad: float = math.radians(95.0)
    armature_kg_m2: float = 1e-3
    solref_friction: tuple = (0.004, 1.0)
    solimp_friction: tuple = (0.99, 0.999, 0.001, 0.5, 2.0)


@dataclass(frozen=True)
class SlideParams:
    """The in-hand slides along TCP x and y: dry friction (N), damping (N s/m), range (m), armature (kg).

    The friction is the grip's tangential hold (a friction coefficient of 0.6 on a 10 N grasp: 6 N),
    far above the held objects' weight (0.1-0.5 N), so gravity and the tasks' light contacts do not
    slide the object; a slip push (conditions "slip", "slip_turn") exceeds it for a moment. The
    armature stands for the object's mass held in the pads, as the hinge's does for its inertia.
    """

    frictionloss_n: float = 6.0
    damping_ns_per_m: float = 20.0
    range_m: float = 0.008
    armature_kg: float = 0.05
    solref_friction: tuple = (0.004, 1.0)
    #: MuJoCo's dry friction is soft: the object creeps at a speed proportional to (1 - impedance) times its
    #: weight; the hinge's 0.99 let the teacup slide 1.5 mm in 10 s, MuJoCo's largest impedance 0.9999 holds it
    #: (tests/test_closed_loop_slip.py: creep < 0.05 mm in 10 s)
    solimp_friction: tuple = (0.9999, 0.9999, 0.001, 0.5, 2.0)


@dataclass
class Scene:
    """A compiled scene and the indices the env needs (read-only after build)."""

    model: mujoco.MjModel
    arm_qpos_adr: np.ndarray
    arm_dof_adr: np.ndarray
    arm_actuators: np.ndarray
    hinge_qpos_adr: int
    hinge_dof_adr: int
    slide_qpos_adr: np.ndarray  # (2,) qpos addresses of the slides along TCP x, y
    slide_dof_adr: np.ndarray   # (2,) their dof addresses
    tcp_site: int
    held_body: int
    held_geoms: frozenset
    fixture_geoms: dict = field(default_factory=dict)  # geom id -> fixture name
    mocap: dict = field(default_factory=dict)          # fixture name -> mocap index
    sites: dict = field(default_factory=dict)          # site name -> id


#: Cameras: name -> (position, point looked at), m, world. "side" looks along TCP z
#: (world -x), so the in-hand yaw is a rotation in its image.
CAMERAS = {"overview": ((1.0, -0.45, 0.6), (0.42, 0.08, 0.12)),
           "closeup": ((0.78, -0.2, 0.34), (0.48, 0.1, 0.14)),
           "side": ((1.05, 0.1, 0.2), (0.48, 0.1, 0.16))}


def look_at_xyaxes(pos, target) -> list:
    """MuJoCo camera xyaxes (image x and y axes in the world) for a camera at pos looking at target."""
    f = np.asarray(target, float) - np.asarray(pos, float)
    f /= np.linalg.norm(f)
    x = np.cross(f, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    return list(x) + list(y)


def _rpy_quat_wxyz(rpy) -> np.ndarray:
    R = np.asarray(pin.rpy.rpyToMatrix(*(float(v) for v in rpy)))
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, R.reshape(-1))
    return q


def _floats(text, n=3):
    vals = [float(v) for v in (text or " ".join(["0"] * n)).split()]
    if len(vals) != n:
        raise ConfigError(f"URDF value {text!r} has {len(vals)} numbers; expected {n}")
    return vals


def _add_arm(spec: mujoco.MjSpec, tcp: TcpConfig):
    """UR5 chain from the shipped URDF; returns the TCP body."""
    root = ET.fromstring(ur5_urdf_text())
    by_child: dict[str | None, list] = {}
    for j in root.findall("joint"):
        parent_el = j.find("parent")
        by_child.setdefault(None if parent_el is None else parent_el.get("link"), []).append(j)
    bodies = {"base_link": spec.worldbody}
    spec.worldbody.add_geom(name="ur5_base", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.06, 0.045, 0],
                            pos=[0, 0, 0.045], rgba=_DARK, contype=0, conaffinity=0, mass=4.0)
    stack = ["base_link"]
    while stack:
        parent = stack.pop()
        for j in by_child.get(parent, []):
            child = j.find("child").get("link")
            origin = j.find("origin")
            xyz = _floats(origin.get("xyz")) if origin is not None else [0, 0, 0]
            rpy = _floats(origin.get("rpy")) if origin is not None else [0, 0, 0]
            mass = UR5_LINK_MASS_KG.get(child)
            # gravity compensation on the arm, as a UR controller does (the held object gets none)
            body = bodies[parent].add_body(name=child, pos=xyz, quat=_rpy_quat_wxyz(rpy), gravcomp=1.0)
            if j.get("type") == "revolute":
                lim = j.find("limit")
                k = ARM_JOINTS.index(j.get("name"))
                body.add_joint(name=j.get("name"), type=mujoco.mjtJoint.mjJNT_HINGE,
                               axis=_floats(j.find("axis").get("xyz")),
                               range=[float(lim.get("lower")), float(lim.get("upper"))],
                               armature=ARM_ARMATURE_KG_M2[k], damping=1.0)
            if mass:
                # a link capsule from the joint towards the next joint origin (visual, carries the mass)
                nxt = by_child.get(child, [])
                end = _floats(nxt[0].find("origin").get("xyz")) if nxt else [0, 0, 0]
                if np.linalg.norm(end) < 1e-3:
                    end = [0, 0.05, 0]
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0] + list(end),
                              size=[0.045 if mass > 2 else 0.038, 0, 0], rgba=_GREY, mass=mass,
                              contype=0, conaffinity=0)
            bodies[child] = body
            stack.append(child)
    tool0 = bodies["tool0"]
    # gripper: palm and two fingers (visual); the TCP is the centre of the pad on the fingers
    tool0.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.04, 0.03, 0.035], pos=[0, 0, 0.04],
                   rgba=_DARK, contype=0, conaffinity=0, mass=0.6)
    T = tcp.T_parent_tcp
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(T[:3, :3]).reshape(-1))
    tcp_body = tool0.add_body(name="tcp", pos=T[:3, 3].tolist(), quat=q, gravcomp=1.0)
    tcp_body.add_site(name="tcp", size=[0.004, 0, 0], rgba=[1, 0, 0, 1])
    for side in (-1.0, 1.0):  # finger pads on either side along TCP z, reaching to the palm
        tcp_body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.012, 0.05, 0.004],
                          pos=[0, -0.035, side * 0.012], rgba=[0.3, 0.3, 0.33, 1.0],
                          contype=0, conaffinity=0, mass=0.05)
    tcp_body.add_geom(name="gelsight_pad", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.009, 0.009, 0.001],
                      pos=[0, 0, -0.0075], rgba=[0.95, 0.75, 0.2, 1.0], contype=0, conaffinity=0, mass=0.005)
    return tcp_body


def build_scene(task) -> Scene:
    """Compile the scene for a task object (tasks.base.Task): arm, gripper, hinge, held object, fixtures."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.option.timestep = ENV_DT_S / SUBSTEPS_PER_STEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.visual.global_.offwidth = 640
    spec.visual.global_.offheight = 480
    spec.worldbody.add_light(pos=[0.4, -0.6, 1.4], dir=[0, 0.5, -1], diffuse=[0.8, 0.8, 0.8])
    spec.worldbody.add_light(pos=[0.6, 0.6, 1.2], dir=[-0.2, -0.4, -1], diffuse=[0.4, 0.4, 0.4])
    spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.5, 0.5, 0.01],
                            pos=[0.45, 0.1, -0.01], rgba=[0.55, 0.45, 0.35, 1.0],
                            contype=FIXTURE_CONTYPE, conaffinity=HELD_CONTYPE)
    for name, (pos, target) in CAMERAS.items():
        spec.worldbody.add_camera(name=name, pos=list(pos), xyaxes=look_at_xyaxes(pos, target))
    tcp_body = _add_arm(spec, TcpConfig())
    h: HingeParams = task.hinge
    held = tcp_body.add_body(name="held", pos=[*map(float, task.grasp_offset_m), 0.0])  # the grasp point: the pivot
    sl: SlideParams = getattr(task, "slide", SlideParams())
    for axis_name, axis in (("in_hand_x", [1, 0, 0]), ("in_hand_y", [0, 1, 0])):  # before the hinge: Trans(d) Rot(theta)
        held.add_joint(name=axis_name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis,
                       range=[-sl.range_m, sl.range_m], frictionloss=sl.frictionloss_n,
                       damping=sl.damping_ns_per_m, armature=sl.armature_kg,
                       solref_friction=list(sl.solref_friction), solimp_friction=list(sl.solimp_friction))
    held.add_joint(name="in_hand_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                   range=[-h.range_rad, h.range_rad], frictionloss=h.frictionloss_nm,
                   damping=h.damping_nms_per_rad, armature=h.armature_kg_m2,
                   solref_friction=list(h.solref_friction), solimp_friction=list(h.solimp_friction))
    task.add_held_object(held)
    for geom in held.geoms:
        geom.contype, geom.conaffinity = HELD_CONTYPE, FIXTURE_CONTYPE
    task.add_fixtures(spec.worldbody)
    for k, name in enumerate(ARM_JOINTS):
        act = spec.add_actuator(name=f"servo_{name}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=ARM_KP[k], kv=ARM_KV[k])
        act.forcerange = [-300.0, 300.0]
        act.forcelimited = True
    model = spec.compile()

    def jid(n):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)

    arm = [jid(n) for n in ARM_JOINTS]
    hinge = jid("in_hand_yaw")
    slides = [jid("in_hand_x"), jid("in_hand_y")]
    held_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "held")
    fixture_geoms, mocap = {}, {}
    for b in range(model.nbody):
        if model.body_mocapid[b] >= 0:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
            mocap[name] = int(model.body_mocapid[b])
    for g in range(model.ngeom):
        if model.geom_contype[g] == FIXTURE_CONTYPE:
            fixture_geoms[g] = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.geom_bodyid[g]) or "world"
    held_geoms = frozenset(g for g in range(model.ngeom) if model.geom_bodyid[g] == held_id)
    sites = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, s): s for s in range(model.nsite)}
    return Scene(model=model, arm_qpos_adr=np.array([model.jnt_qposadr[j] for j in arm]),
                 arm_dof_adr=np.array([model.jnt_dofadr[j] for j in arm]),
                 arm_actuators=np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"servo_{n}")
                                         for n in ARM_JOINTS]),
                 hinge_qpos_adr=int(model.jnt_qposadr[hinge]), hinge_dof_adr=int(model.jnt_dofadr[hinge]),
                 slide_qpos_adr=np.array([model.jnt_qposadr[j] for j in slides]),
                 slide_dof_adr=np.array([model.jnt_dofadr[j] for j in slides]),
                 tcp_site=sites["tcp"], held_body=held_id, held_geoms=held_geoms,
                 fixture_geoms=fixture_geoms, mocap=mocap, sites=sites)


def site_pose(data: mujoco.MjData, site: int) -> np.ndarray:
    """(4, 4) float64 world pose of a site (new array)."""
    T = np.eye(4)
    T[:3, :3] = data.site_xmat[site].reshape(3, 3)
    T[:3, 3] = data.site_xpos[site]
    return T
