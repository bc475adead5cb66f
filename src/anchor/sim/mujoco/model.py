"""The MuJoCo model of a scenario: the Go2 + ARX X5 robot and the household, built with ``MjSpec``.

The robot comes from the same generated URDF as the kinematic model
(:func:`anchor.robots.go2_arx.model.urdf_text`, itself generated from
:mod:`anchor.robots.go2_arx.constants`): MuJoCo compiles its links, joints, inertias and primitive
collision shapes, so the two models share every number and cannot drift (a test compares the TCP
with pinocchio's forward kinematics). On top of it this module adds what only physics needs:

* a planar base (slide x, slide y, hinge yaw on the floor-level ``base`` body) driven by velocity
  actuators whose force limit is the Go2's acceleration limit times the robot's mass;
* position actuators on the X5's six joints (full effort at :attr:`PhysicsParams.arm_kp_error_rad`
  of error, force-limited to the SDK's effort limits), joint damping, rotor armature and gravity
  compensation (the X5 controller compensates gravity);
* the gripper as two independent, force-limited slide joints with rubber finger pads;
* the scene: walls, furniture blocks and shelf boards as static geoms; items as free bodies with
  the category's shape, mass and friction; containers as hollow compound free bodies (a bowl's
  bottom and a ring of wall segments, a box's bottom and four walls), so "in" is a physical state;
* one mocap occluder panel, parked under the floor until a Level-3 disturbance stands it up.

Collision filtering (contype / conaffinity bits): the scene collides with items, the chassis and
the arm; items with everything; the chassis and the arm not with each other (self-collision is the
planner's job, as on the real arm); the floor with items and the arm but not the feet.
Ray groups: 0 scene, 1 items and containers, 2 robot, 3 occluder; 5 is reserved for the sensors'
one-object casts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from anchor.errors import AnchorValueError
from anchor.geometry import FloatArray, rotation_about_z
from anchor.sim.scenario import Scenario, SceneObject
from anchor.sim.world import _furniture_boxes

BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

__all__ = [
    "GROUP_ITEMS",
    "GROUP_OCCLUDER",
    "GROUP_ROBOT",
    "GROUP_SCENE",
    "GROUP_TRACK",
    "ITEM_PHYSICS",
    "ItemPhysics",
    "MjScene",
    "PhysicsParams",
    "build_scene",
]

GROUP_SCENE, GROUP_ITEMS, GROUP_ROBOT, GROUP_OCCLUDER, GROUP_TRACK = 0, 1, 2, 3, 5

_BIT_SCENE, _BIT_ITEM, _BIT_CHASSIS, _BIT_ARM, _BIT_FLOOR = 1, 2, 4, 8, 16
_CONTAINER_WALL_M = 0.008
_BOWL_SEGMENTS = 16
_OCCLUDER_PARK_Z = -5.0


@dataclass(frozen=True)
class ItemPhysics:
    """Mass and friction of one object category, with the source of the numbers."""

    mass_kg: float
    """Mass [kg]."""
    source: str
    """Where the number comes from."""


ITEM_PHYSICS: Mapping[str, ItemPhysics] = {
    "orange": ItemPhysics(0.15, "USDA FoodData: medium orange (7.6 cm) 131-154 g"),
    "apple": ItemPhysics(0.18, "USDA FoodData: medium apple (7.5 cm) 182 g"),
    "mug": ItemPhysics(0.30, "a 300 ml ceramic mug weighs 250-350 g (retail listings)"),
    "cup": ItemPhysics(0.012, "a 250 ml paper cup weighs 10-12 g (retail listings)"),
    "bottle": ItemPhysics(0.52, "a full 500 ml PET water bottle: 500 g water + ~20 g bottle"),
    "can": ItemPhysics(0.37, "a full 355 ml aluminium soda can: ~370 g"),
    "block": ItemPhysics(0.08, "a 5 cm beech toy cube: 125 cm^3 x 0.65-0.75 g/cm^3"),
    "bowl": ItemPhysics(0.35, "an 18 cm ceramic cereal bowl weighs 300-400 g"),
    "basket": ItemPhysics(0.40, "a woven 32 x 24 cm storage basket weighs 300-500 g"),
    "box": ItemPhysics(0.25, "a 28 x 20 x 12 cm corrugated cardboard box weighs ~250 g"),
}
"""Per category: mass and its source (items and containers)."""


@dataclass(frozen=True)
class PhysicsParams:
    """Physical parameters of the MuJoCo backend, each with its reason.

    Friction follows MuJoCo's rule for a contact pair (the larger coefficient of the two geoms).
    """

    timestep_s: float = 0.002
    """Integration step [s]: the X5 controller's 500 Hz loop (FACTS §1); implicit-fast integrator."""
    finger_friction: float = 1.0
    """Sliding friction of the rubber finger pads (rubber on plastic, fruit, glass: 0.8-1.2)."""
    item_friction: float = 0.5
    """Sliding friction of items and containers on furniture (wood/plastic on wood: 0.3-0.6)."""
    scene_friction: float = 0.5
    """Sliding friction of furniture, walls and the floor."""
    torsion_round_m: float = 0.005
    """Torsional friction [m] (MuJoCo's torque limit per newton of normal force) of round items
    (spheres) and of the finger pads (furniture uses the same): a soft pad pressed on a sphere touches a small
    disc, ``2/3 mu a`` with a contact radius ``a`` of 7.5 mm at ``mu`` = 1."""
    torsion_flat_m: float = 0.0075
    """Torsional friction [m] of items with flat or straight sides (cylinders, boxes, the
    containers' walls). A flat finger pad on such a side touches along a line at least the
    pad's 30 mm height long (a face for a box); a line of length ``l`` under uniform pressure
    resists twisting about the pad normal with ``mu N l / 4``: 0.0075 m at ``mu`` = 1, l = 30 mm.
    MuJoCo's convex collider gives one contact point per pad, which twists with the round
    value alone: a full 0.52 kg bottle held 4 cm off its centre of mass then pivots in the grip
    until it falls out (traced on a fresh seed). An upright cylinder of radius r on a table
    (``2/3 mu r`` = 0.011 m for r = 33 mm, mu = 0.5) is above this value too."""
    grip_force_n: float = 20.0
    """Force limit of each finger's actuator [N]. No vendor figure exists for the X5 gripper (the
    SDK caps the gripper motor at 1.5 N m, FACTS §1); 20 N is the low end of two-finger grippers of
    its size (Robotiq 2F-85: 20-235 N, Franka Hand: 70 N continuous). ``anchor bench`` can sweep it."""
    pad_timeconst_s: float = 0.004
    """Contact time constant of the finger pads [s] (MuJoCo's default 0.02 s is a soft contact:
    a held can then creeps 18 mm along the fingers in a 3 s turn of the base at 1.2 rad/s;
    at 0.004 s = 2 timesteps, the stiffest MuJoCo recommends, 3 mm)."""
    finger_kp_error_m: float = 0.005
    """A finger reaches its force limit at this position error [m] (sets the finger gain)."""
    arm_kp_error_rad: float = 0.05
    """A joint reaches its effort limit at this error [rad] (sets the joint gains)."""
    arm_damping_ratio_s: float = 0.05
    """Joint damping = this x the joint gain [s] (a 50 ms time constant)."""
    arm_armature: float = 0.02
    """Reflected rotor inertia of each arm joint [kg m^2] (geared 4310 actuators: ~0.01-0.03)."""
    base_time_constant_s: float = 0.1
    """Velocity tracking time constant of the Go2 locomotion controller [s]."""
    base_accel_mps2: float = 1.5
    """Acceleration limit of the base [m/s^2]: sets the base actuators' force limit."""
    base_yaw_accel_rps2: float = 3.0
    """Yaw acceleration limit of the base [rad/s^2]."""
    impratio: float = 10.0
    """Frictional-to-normal constraint impedance ratio (MuJoCo docs: > 1, e.g. 10, against the
    slow slip of soft contacts in grasps)."""
    noslip_iterations: int = 5
    """Iterations of MuJoCo's no-slip post-solver (0 = off). Soft contacts otherwise let a held
    object creep through a firm grip (a 0.37 kg can slid 0.35 mm/s down a 20 N grip without it,
    none with it), which a rubber-padded gripper does not do."""
    contact_force_n: float = 1.0
    """A robot contact whose normal force exceeds this [N] stops the motion (a bumper's threshold;
    any touch of furniture is far above it)."""
    settle_s: float = 0.5
    """Simulated time the scene settles before the episode starts [s]."""
    max_settle_drift_m: float = 0.03
    """An item that moves farther than this while settling is reported as badly placed [m]."""

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            v = getattr(self, name)
            ok = v >= 0 if name == "noslip_iterations" else v > 0.0
            if not (math.isfinite(v) and ok):
                raise AnchorValueError(f"PhysicsParams.{name} must be finite and > 0, got {v!r}")


@dataclass
class MjScene:
    """The compiled model and the ids the simulator needs."""

    model: Any
    """The compiled ``mujoco.MjModel``."""
    params: PhysicsParams
    """The physical parameters it was built with."""
    object_body: dict[str, int] = field(default_factory=dict)
    """Body id of every item and container."""
    object_index: dict[str, int] = field(default_factory=dict)
    """Segmentation owner index of every item and container (as in the kinematic simulator)."""
    geom_owner: IntArray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Owner index per geom: objects their index, static parts 10000 + k, the occluder 20000,
    robot geoms -1."""
    owner_names: dict[int, str] = field(default_factory=dict)
    """Name per owner index."""
    chassis_geoms: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Boolean per geom: a Go2 chassis, head or leg geom."""
    arm_geoms: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Boolean per geom: an X5 link geom (link1-link5)."""
    hand_geoms: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Boolean per geom: link6, the fingers or the camera (may touch the object being grasped)."""
    scene_geoms: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Boolean per geom: static scene (floor, walls, furniture)."""
    item_geoms: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Boolean per geom: an item or a container."""
    container_geoms: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    """Boolean per geom: a container."""
    finger_geoms: tuple[int, int] = (-1, -1)
    """Geom ids of the left and right finger pads."""
    base_joints: tuple[int, int, int] = (0, 0, 0)
    """qpos addresses of slide x, slide y, hinge yaw."""
    arm_qpos: tuple[int, ...] = ()
    """qpos addresses of joint1 ... joint6."""
    finger_qpos: tuple[int, int] = (0, 0)
    """qpos addresses of the finger slides."""
    finger_dof: tuple[int, int] = (0, 0)
    """qvel addresses of the finger slides."""
    occluder_mocap: int = 0
    """Mocap index of the occluder panel."""
    ee_site: int = 0
    """Site id of the TCP."""
    camera_site: int = 0
    """Site id of the D435i depth optical frame (+z optical axis)."""
    camera_body: int = 0
    """Body id of the depth optical frame."""
    base_body: int = 0
    """Body id of the floor-level chassis frame."""
    part_names: dict[int, str] = field(default_factory=dict)
    """Robot geom id -> body part (``chassis``, ``FL_calf``, ``arm_link3``, ``finger_left`` ...)."""


def _quat(R: FloatArray) -> list[float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return [float(v) for v in q]


def _robot_spec() -> Any:
    import mujoco

    from anchor.robots.go2_arx.model import urdf_text

    text = urdf_text().replace(
        '<robot name="go2_arx">',
        '<robot name="go2_arx"><mujoco><compiler discardvisual="true" fusestatic="false"/>'
        "</mujoco>",
        1,
    )
    return mujoco.MjSpec.from_string(text)


def _add_robot_physics(spec: Any, params: PhysicsParams) -> None:
    import mujoco

    from anchor.robots.go2_arx.constants import ARM

    # the URDF's mimic joint stays an equality: the fingers are linked as on the one-motor
    # gripper, and each finger has an actuator with half the motor's squeeze
    base = spec.body("base")
    for name, kind, axis in (
        ("base_x", mujoco.mjtJoint.mjJNT_SLIDE, (1, 0, 0)),
        ("base_y", mujoco.mjtJoint.mjJNT_SLIDE, (0, 1, 0)),
        ("base_yaw", mujoco.mjtJoint.mjJNT_HINGE, (0, 0, 1)),
    ):
        base.add_joint(name=name, type=kind, axis=list(axis), damping=0.0)
        # velocity servo; gains and force limits are set from the compiled mass (MujocoSim)
        a = spec.add_actuator(name=f"act_{name}", target=name)
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_velocity(kv=1.0)
    # the floor frame carries no mass of its own in the URDF: a token inertia keeps it valid
    base.mass = 1e-3
    base.inertia = [1e-5, 1e-5, 1e-5]
    base.explicitinertial = True
    base.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    arm_bodies = ["arm_base", *(f"arm_link{k}" for k in range(1, 7))]
    arm_bodies += ["finger_left", "finger_right", "camera_link", "camera", "ee"]
    for name in arm_bodies:
        spec.body(name).gravcomp = 1.0
    for k, jname in enumerate(ARM.joint_names):
        j = spec.joint(jname)
        kp = ARM.effort_nm[k] / params.arm_kp_error_rad
        j.armature = params.arm_armature
        a = spec.add_actuator(name=f"act_{jname}", target=jname)
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=kp, kv=params.arm_damping_ratio_s * kp)
        a.forcelimited = True
        a.forcerange = [-ARM.effort_nm[k], ARM.effort_nm[k]]
    finger_kp = params.grip_force_n / params.finger_kp_error_m
    for side in ("left", "right"):
        jname = f"finger_{side}_joint"
        j = spec.joint(jname)
        j.armature = 0.01
        # the URDF's effort limit (the SDK's 1.5 N m motor cap) is not a finger force
        j.actfrcrange = [-params.grip_force_n, params.grip_force_n]
        a = spec.add_actuator(name=f"act_{jname}", target=jname)
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=finger_kp, kv=0.02 * finger_kp)
        a.forcelimited = True
        a.forcerange = [-params.grip_force_n, params.grip_force_n]
    spec.body("ee").add_site(name="tcp", pos=[0, 0, 0])
    spec.body("camera").add_site(name="wrist_camera", pos=[0, 0, 0])


def _style_robot_geoms(spec: Any, params: PhysicsParams) -> None:
    hand = {"arm_link6", "finger_left", "finger_right", "camera_link", "camera", "ee"}
    arm = {"arm_base", *(f"arm_link{k}" for k in range(1, 6))}
    for g in spec.geoms:
        body = g.parent.name
        g.group = GROUP_ROBOT
        if body in arm or body in hand:
            g.contype, g.conaffinity = _BIT_ARM, _BIT_SCENE | _BIT_ITEM | _BIT_FLOOR
            if body.startswith("finger"):
                g.friction = [params.finger_friction, params.torsion_round_m, 0.0001]
                g.condim = 4
                g.solref = [params.pad_timeconst_s, 1.0]
        else:
            g.contype, g.conaffinity = _BIT_CHASSIS, _BIT_SCENE | _BIT_ITEM


def _static_geom(
    spec: Any, name: str, center: FloatArray, yaw: float, size: FloatArray, friction: float
) -> None:
    import mujoco

    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[float(v) / 2 for v in size],
        pos=[float(v) for v in center],
        quat=_quat(rotation_about_z(yaw)),
        group=GROUP_SCENE,
        contype=_BIT_SCENE,
        conaffinity=_BIT_ITEM | _BIT_CHASSIS | _BIT_ARM,
        friction=[friction, 0.005, 0.0001],
        rgba=[0.7, 0.6, 0.5, 1],
    )


_GeomSpec = tuple[Any, list[float], list[float], list[float]]
"""(MuJoCo geom type, size, position, quaternion) of one part of an object."""


def _object_geoms(obj: SceneObject) -> list[_GeomSpec]:
    """(type, size, pos, quat) of an object's geoms in its body frame (origin = geometric centre)."""
    import mujoco

    sx, sy, sz = (float(v) for v in obj.size)
    shape = obj.spec.shape
    T = mujoco.mjtGeom
    ident = [1.0, 0.0, 0.0, 0.0]
    if shape == "sphere":
        return [(T.mjGEOM_SPHERE, [sx / 2, 0.0, 0.0], [0.0, 0.0, 0.0], ident)]
    if shape == "cylinder":
        parts: list[_GeomSpec] = [
            (T.mjGEOM_CYLINDER, [sx / 2, sz / 2, 0.0], [0.0, 0.0, 0.0], ident)
        ]
        if obj.category == "mug":
            parts.append((T.mjGEOM_BOX, [0.008, 0.006, 0.03], [sx / 2 + 0.008, 0.0, 0.0], ident))
        return parts
    if shape == "box":
        return [(T.mjGEOM_BOX, [sx / 2, sy / 2, sz / 2], [0.0, 0.0, 0.0], ident)]
    t = _CONTAINER_WALL_M
    bottom_z = -sz / 2 + t / 2
    # the walls stand on the bottom plate (only the plate touches the support)
    wall_h = (sz - t) / 2
    wall_z = t / 2
    if shape == "open_cylinder":
        r = sx / 2
        parts = [(T.mjGEOM_CYLINDER, [r, t / 2, 0.0], [0.0, 0.0, bottom_z], ident)]
        seg = 2.0 * r * math.tan(math.pi / _BOWL_SEGMENTS) + 0.002
        for k in range(_BOWL_SEGMENTS):
            a = 2.0 * math.pi * k / _BOWL_SEGMENTS
            pos = [(r - t / 2) * math.cos(a), (r - t / 2) * math.sin(a), wall_z]
            parts.append((T.mjGEOM_BOX, [t / 2, seg / 2, wall_h], pos, _quat(rotation_about_z(a))))
        return parts
    # open box: bottom and four walls
    return [
        (T.mjGEOM_BOX, [sx / 2, sy / 2, t / 2], [0.0, 0.0, bottom_z], ident),
        (T.mjGEOM_BOX, [t / 2, sy / 2, wall_h], [sx / 2 - t / 2, 0.0, wall_z], ident),
        (T.mjGEOM_BOX, [t / 2, sy / 2, wall_h], [-sx / 2 + t / 2, 0.0, wall_z], ident),
        (T.mjGEOM_BOX, [sx / 2, t / 2, wall_h], [0.0, sy / 2 - t / 2, wall_z], ident),
        (T.mjGEOM_BOX, [sx / 2, t / 2, wall_h], [0.0, -sy / 2 + t / 2, wall_z], ident),
    ]


def _check_scenario(scenario: Scenario) -> None:
    for obj in (*scenario.objects, *scenario.containers):
        values = np.concatenate([obj.position, obj.size, [obj.yaw]])
        if not np.isfinite(values).all():
            raise AnchorValueError(f"object {obj.id!r} has non-finite position/size/yaw; fix it")
        if obj.position[2] < -1e-6:
            raise AnchorValueError(
                f"object {obj.id!r} is below the floor (z = {obj.position[2]:.3f} m); put it on "
                "a support"
            )
    for f in scenario.furniture:
        if not np.isfinite(np.concatenate([f.center, f.size, [f.yaw]])).all():
            raise AnchorValueError(f"furniture {f.id!r} has non-finite values; fix it")
    boxes = [(f, *_footprint(f)) for f in scenario.furniture]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            a, b = boxes[i], boxes[j]
            if _overlap(a[1], a[2], b[1], b[2]):
                raise AnchorValueError(
                    f"furniture {a[0].id!r} and {b[0].id!r} interpenetrate; move one of them apart"
                )


def _footprint(f: Any) -> tuple[FloatArray, FloatArray]:
    R = rotation_about_z(float(f.yaw))[:2, :2]
    half = 0.5 * np.asarray(f.size[:2], dtype=np.float64)
    corners = np.array([[sx, sy] for sx in (-1, 1) for sy in (-1, 1)]) * half
    return np.asarray(f.center, dtype=np.float64) + corners @ R.T, R


def _overlap(ca: FloatArray, Ra: FloatArray, cb: FloatArray, Rb: FloatArray) -> bool:
    """Separating-axis test of two rectangles given by their corners (1 mm tolerance)."""
    for R in (Ra, Rb):
        for axis in R.T:
            pa, pb = ca @ axis, cb @ axis
            if pa.max() <= pb.min() + 1e-3 or pb.max() <= pa.min() + 1e-3:
                return False
    return True


def build_scene(scenario: Scenario, params: PhysicsParams | None = None) -> MjScene:
    """Compile ``scenario`` with the reference robot into a MuJoCo model.

    Raises:
        AnchorValueError: A non-finite value, an object below the floor, interpenetrating
            furniture, or a model MuJoCo refuses (the compiler's message is included).
    """
    import mujoco

    params = params or PhysicsParams()
    _check_scenario(scenario)
    spec = _robot_spec()
    spec.option.timestep = params.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    # frictional constraints 10x harder than normal ones: held objects do not creep out of a
    # grip through soft-contact slip (MuJoCo's recommendation for grasping)
    spec.option.impratio = params.impratio
    spec.option.noslip_iterations = params.noslip_iterations
    # resting objects sleep (skipped by collision and integration until touched or moved):
    # a 5x cheaper step in a furnished room; the robot's tree never sleeps
    spec.option.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    _add_robot_physics(spec, params)
    _style_robot_geoms(spec, params)

    owner_names: dict[int, str] = {}
    geom_owner_by_name: dict[str, int] = {}
    b = scenario.bounds
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[float(b.hi[0] - b.lo[0]) / 2 + 2.0, float(b.hi[1] - b.lo[1]) / 2 + 2.0, 0.1],
        pos=[float(b.center[0]), float(b.center[1]), 0.0],
        group=GROUP_SCENE,
        contype=_BIT_FLOOR,
        conaffinity=_BIT_ITEM | _BIT_ARM,
        friction=[params.scene_friction, 0.005, 0.0001],
    )
    owner_names[10_000] = "floor"
    geom_owner_by_name["floor"] = 10_000
    static_k = 1
    for w in scenario.walls:
        d = w.end - w.start
        length = float(np.linalg.norm(d))
        center = np.array([*(0.5 * (w.start + w.end)), w.height / 2])
        size = np.array([length + w.thickness, w.thickness, w.height])
        name = f"{w.id}#{static_k}"
        _static_geom(spec, name, center, math.atan2(d[1], d[0]), size, params.scene_friction)
        geom_owner_by_name[name] = 10_000 + static_k
        owner_names[10_000 + static_k] = w.id
        static_k += 1
    for f in scenario.furniture:
        rot = rotation_about_z(f.yaw)
        for local_c, size in _furniture_boxes(f):
            center = rot @ local_c + np.array([*f.center, 0.0])
            name = f"{f.id}#{static_k}"
            _static_geom(spec, name, center, f.yaw, size, params.scene_friction)
            geom_owner_by_name[name] = 10_000 + static_k
            owner_names[10_000 + static_k] = f.id
            static_k += 1
    objects = (*scenario.objects, *scenario.containers)
    for i, obj in enumerate(objects):
        owner_names[i] = obj.id
        phys = ITEM_PHYSICS.get(obj.category)
        mass = phys.mass_kg if phys is not None else 0.2
        center = obj.position + np.array([0.0, 0.0, 0.5 * float(obj.size[2])])
        body = spec.worldbody.add_body(
            name=f"obj:{obj.id}",
            pos=[float(v) for v in center],
            quat=_quat(rotation_about_z(float(obj.yaw))),
        )
        body.add_freejoint(name=f"free:{obj.id}")
        geoms = _object_geoms(obj)
        # mass spread over the parts by volume (MuJoCo's density rule), scaled to the total
        vols = [_volume(t, size) for t, size, _p, _q in geoms]
        total = sum(vols)
        for k, (gtype, gsize, pos, quat) in enumerate(geoms):
            name = f"{obj.id}@{k}"
            round_part = gtype == mujoco.mjtGeom.mjGEOM_SPHERE
            torsion = params.torsion_round_m if round_part else params.torsion_flat_m
            body.add_geom(
                name=name,
                type=gtype,
                size=gsize,
                pos=pos,
                quat=quat,
                mass=mass * vols[k] / total,
                group=GROUP_ITEMS,
                contype=_BIT_ITEM,
                conaffinity=_BIT_SCENE | _BIT_ITEM | _BIT_CHASSIS | _BIT_ARM | _BIT_FLOOR,
                friction=[params.item_friction, torsion, 0.0001],
                condim=4,
            )
            geom_owner_by_name[name] = i
    occ = spec.worldbody.add_body(name="occluder", mocap=True, pos=[0, 0, _OCCLUDER_PARK_Z])
    occ.add_geom(
        name="occluder_panel",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.015, 0.2, 0.5],
        group=GROUP_OCCLUDER,
        contype=0,
        conaffinity=0,
    )
    geom_owner_by_name["occluder_panel"] = 20_000
    owner_names[20_000] = "occluder"
    try:
        model = spec.compile()
    except Exception as exc:  # mujoco raises ValueError with the compiler's message
        raise AnchorValueError(f"MuJoCo cannot compile scenario {scenario.name!r}: {exc}") from exc

    ng = model.ngeom
    geom_owner = np.full(ng, -1, dtype=np.int64)
    chassis = np.zeros(ng, dtype=bool)
    arm = np.zeros(ng, dtype=bool)
    hand = np.zeros(ng, dtype=bool)
    part_names: dict[int, str] = {}
    arm_names = {"arm_base", *(f"arm_link{k}" for k in range(1, 6))}
    hand_names = {"arm_link6", "finger_left", "finger_right", "camera_link", "camera", "ee"}
    for g in range(ng):
        gname = model.geom(g).name
        if gname in geom_owner_by_name:
            geom_owner[g] = geom_owner_by_name[gname]
            continue
        body_name = model.body(model.geom_bodyid[g]).name
        part_names[g] = body_name if body_name != "trunk" else "chassis"
        if body_name in arm_names:
            arm[g] = True
        elif body_name in hand_names:
            hand[g] = True
        else:
            chassis[g] = True
    scene_mask = (geom_owner >= 10_000) & (geom_owner < 20_000)
    item_mask = (geom_owner >= 0) & (geom_owner < 10_000)
    n_items = len(scenario.objects)
    container_mask = item_mask & (geom_owner >= n_items)

    def first_geom(body: str) -> int:
        bid = model.body(body).id
        return int(np.flatnonzero(model.geom_bodyid == bid)[0])

    def qadr(joint: str) -> int:
        return int(model.jnt_qposadr[model.joint(joint).id])

    def vadr(joint: str) -> int:
        return int(model.jnt_dofadr[model.joint(joint).id])

    from anchor.robots.go2_arx.constants import ARM

    return MjScene(
        model=model,
        params=params,
        object_body={o.id: model.body(f"obj:{o.id}").id for o in objects},
        object_index={o.id: i for i, o in enumerate(objects)},
        geom_owner=geom_owner,
        owner_names=owner_names,
        chassis_geoms=chassis,
        arm_geoms=arm,
        hand_geoms=hand,
        scene_geoms=scene_mask,
        item_geoms=item_mask,
        container_geoms=container_mask,
        finger_geoms=(first_geom("finger_left"), first_geom("finger_right")),
        base_joints=(qadr("base_x"), qadr("base_y"), qadr("base_yaw")),
        arm_qpos=tuple(qadr(j) for j in ARM.joint_names),
        finger_qpos=(qadr("finger_left_joint"), qadr("finger_right_joint")),
        finger_dof=(vadr("finger_left_joint"), vadr("finger_right_joint")),
        occluder_mocap=int(model.body_mocapid[model.body("occluder").id]),
        ee_site=model.site("tcp").id,
        camera_site=model.site("wrist_camera").id,
        camera_body=model.body("camera").id,
        base_body=model.body("base").id,
        part_names=part_names,
    )


def _volume(gtype: Any, size: list[float]) -> float:
    import mujoco

    T = mujoco.mjtGeom
    if gtype == T.mjGEOM_SPHERE:
        return 4.0 / 3.0 * math.pi * size[0] ** 3
    if gtype == T.mjGEOM_CYLINDER:
        return math.pi * size[0] ** 2 * 2.0 * size[1]
    return 8.0 * size[0] * size[1] * size[2]
