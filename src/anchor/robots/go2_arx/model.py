"""The Go2 + ARX X5 reference robot: URDF, :class:`~anchor.types.RobotModel`, shell, arm model.

The URDF ``go2_arx.urdf`` ships as package data. It is generated from :mod:`.constants` by
:func:`urdf_text` (a test checks the shipped file is identical), so every number has one home:

    python -c "from anchor.robots.go2_arx.model import write_urdf; write_urdf()"

Tree: ``base`` (floor-level chassis frame) -> ``trunk`` (at the standing height) -> head and four
legs fixed at the standing pose, and ``arm_base`` at the mount -> X5 ``arm_link1`` ... ``arm_link6``
-> ``ee`` (TCP, +x approach), ``finger_left``/``finger_right`` (prismatic, 0 ... stroke/2 each),
``camera_link`` -> ``camera`` (D435i depth optical frame, +z optical axis).
"""

from __future__ import annotations

import functools
import math
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from anchor.geometry import Pose3
from anchor.reachability.shell import DualEllipsoidShell
from anchor.robots.go2_arx.constants import ARM, CAMERA, GO2, MOUNT
from anchor.types import CameraSpec, FootprintBox, RobotModel

if TYPE_CHECKING:
    from anchor.reachability.kinematics import ArmModel

__all__ = [
    "ARM_BASE_FRAME",
    "BASE_FRAME",
    "CAMERA_FRAME",
    "EE_FRAME",
    "FINGER_JOINTS",
    "SHELL_PATH",
    "URDF_PATH",
    "arm_model",
    "load_shell",
    "robot_model",
    "urdf_text",
    "write_urdf",
]

_PACKAGE = resources.files("anchor.robots.go2_arx")
URDF_PATH: Path = Path(str(_PACKAGE.joinpath("go2_arx.urdf")))
"""The shipped URDF (package data)."""
SHELL_PATH: Path = Path(str(_PACKAGE.joinpath("shell.json")))
"""The shipped reachability shell (``anchor.shell/1``, mu_th = 0.3). Regenerate it with
``anchor fit-shell --robot go2_arx --preset fine --workers 2 --out src/anchor/robots/go2_arx/shell.json``
(deterministic for seed 0; about a minute of CPU per worker)."""

BASE_FRAME = "base"
"""Floor-level chassis frame under the trunk centre."""
ARM_BASE_FRAME = "arm_base"
"""The X5 mounting frame (its ``base_link``)."""
EE_FRAME = "ee"
"""The TCP frame, +x is the approach direction."""
CAMERA_FRAME = "camera"
"""The D435i depth optical frame (+z optical axis, +x right, +y down)."""
FINGER_JOINTS = ("finger_left_joint", "finger_right_joint")
"""The gripper's prismatic joints (each 0 ... stroke / 2)."""


# ----------------------------------------------------------------------------------- URDF text


def _f(x: float) -> str:
    text = f"{x:.6f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _v(values: tuple[float, ...]) -> str:
    return " ".join(_f(v) for v in values)


def _origin(xyz: tuple[float, ...] = (0, 0, 0), rpy: tuple[float, ...] = (0, 0, 0)) -> str:
    return f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'


def _box(size: tuple[float, ...]) -> str:
    return f'<box size="{_v(size)}"/>'


def _cyl(radius: float, length: float) -> str:
    return f'<cylinder radius="{_f(radius)}" length="{_f(length)}"/>'


def _sph(radius: float) -> str:
    return f'<sphere radius="{_f(radius)}"/>'


def _inertial(mass: float, size: tuple[float, float, float], xyz: tuple[float, ...]) -> str:
    """A solid-box inertia of ``size`` about its centre at ``xyz``."""
    a, b, c = size
    k = mass / 12.0
    ixx, iyy, izz = k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b)
    return (
        f'<inertial>{_origin(xyz)}<mass value="{_f(mass)}"/>'
        f'<inertia ixx="{ixx:.3e}" ixy="0" ixz="0" iyy="{iyy:.3e}" iyz="0" izz="{izz:.3e}"/>'
        "</inertial>"
    )


def _link(
    name: str,
    shapes: list[tuple[str, tuple[float, ...], tuple[float, ...]]] | None = None,
    inertial: str = "",
) -> str:
    """A link with collision (and identical visual) ``shapes`` = [(geometry, xyz, rpy)]."""
    shapes = shapes or []
    body = [f'  <link name="{name}">']
    if inertial:
        body.append(f"    {inertial}")
    for geometry, xyz, rpy in shapes:
        body.append(f"    <visual>{_origin(xyz, rpy)}<geometry>{geometry}</geometry></visual>")
        body.append(
            f"    <collision>{_origin(xyz, rpy)}<geometry>{geometry}</geometry></collision>"
        )
    body.append("  </link>")
    return "\n".join(body)


def _joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, ...] = (0, 0, 0),
    rpy: tuple[float, ...] = (0, 0, 0),
    axis: tuple[float, ...] | None = None,
    limit: tuple[float, float, float, float] | None = None,
    mimic: str | None = None,
) -> str:
    parts = [
        f'  <joint name="{name}" type="{kind}">',
        f'    <parent link="{parent}"/><child link="{child}"/>',
        f"    {_origin(xyz, rpy)}",
    ]
    if axis is not None:
        parts.append(f'    <axis xyz="{_v(axis)}"/>')
    if limit is not None:
        lo, hi, effort, velocity = limit
        parts.append(
            f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(effort)}" '
            f'velocity="{_f(velocity)}"/>'
        )
    if mimic is not None:
        parts.append(f'    <mimic joint="{mimic}" multiplier="1" offset="0"/>')
    parts.append("  </joint>")
    return "\n".join(parts)


def _arm_links() -> list[str]:
    """X5 links with primitives sized from the A3 mesh boxes (FACTS section 1)."""
    m = ARM.link_masses_kg
    r = ARM.link_radius_m
    forearm = ARM.joint_origins_xyz[3]
    forearm_len = math.hypot(forearm[0], forearm[2])
    forearm_pitch = math.atan2(forearm[0], forearm[2])
    upper_len = abs(ARM.joint_origins_xyz[2][0])
    out = [
        _link(
            ARM_BASE_FRAME,
            [(_cyl(0.03, 0.0625), (0, 0, 0.03125), (0, 0, 0))],
            _inertial(m[0], (0.06, 0.06, 0.0625), (0, 0, 0.03125)),
        ),
        _link(
            "arm_link1",
            [(_box((0.0595, 0.078, 0.0575)), (0.00775, 0, 0.02875), (0, 0, 0))],
            _inertial(m[1], (0.0595, 0.078, 0.0575), (0.00775, 0, 0.02875)),
        ),
        _link(
            "arm_link2",
            [(_cyl(r, upper_len), (-upper_len / 2, 0, 0), (0, math.pi / 2, 0))],
            _inertial(m[2], (upper_len, 2 * r, 2 * r), (-upper_len / 2, 0, 0)),
        ),
        _link(
            "arm_link3",
            [
                (
                    _cyl(r, forearm_len),
                    (forearm[0] / 2, 0, forearm[2] / 2),
                    (0, forearm_pitch, 0),
                )
            ],
            _inertial(m[3], (forearm_len, 2 * r, 2 * r), (forearm[0] / 2, 0, forearm[2] / 2)),
        ),
        _link(
            "arm_link4",
            [(_box((0.116, 0.062, 0.104)), (0.041, 0, -0.0345), (0, 0, 0))],
            _inertial(m[4], (0.116, 0.062, 0.104), (0.041, 0, -0.0345)),
        ),
        _link(
            "arm_link5",
            [(_cyl(0.031, 0.113), (0, 0, 0.0585), (0, 0, 0))],
            _inertial(m[5], (0.062, 0.062, 0.113), (0, 0, 0.0585)),
        ),
        _link(
            "arm_link6",
            [(_box((0.084, 0.174, 0.06)), (0.042, 0, 0), (0, 0, 0))],
            _inertial(m[6] - 2 * ARM.finger_mass_kg, (0.084, 0.174, 0.06), (0.042, 0, 0)),
        ),
    ]
    finger = (ARM.finger_length_m, 0.012, ARM.finger_height_m)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        xyz = (ARM.finger_length_m / 2, sign * 0.006, 0.0)
        out.append(
            _link(
                f"finger_{side}",
                [(_box(finger), xyz, (0, 0, 0))],
                _inertial(ARM.finger_mass_kg, finger, xyz),
            )
        )
    cam_xyz = (0.0, 0.0, 0.0)
    out.append(
        _link(
            "camera_link",
            [(_box(CAMERA.body_size_m), cam_xyz, (0, 0, 0))],
            _inertial(CAMERA.mass_kg, CAMERA.body_size_m, cam_xyz),
        )
    )
    out.append(_link(CAMERA_FRAME))
    out.append(_link(EE_FRAME))
    return out


def _arm_joints() -> list[str]:
    parents = [ARM_BASE_FRAME] + [f"arm_link{i}" for i in range(1, 6)]
    out = []
    for k in range(ARM.nq):
        out.append(
            _joint(
                ARM.joint_names[k],
                "revolute",
                parents[k],
                f"arm_link{k + 1}",
                ARM.joint_origins_xyz[k],
                ARM.joint_origins_rpy[k],
                ARM.joint_axes[k],
                (ARM.lower_rad[k], ARM.upper_rad[k], ARM.effort_nm[k], ARM.velocity_rad_s[k]),
            )
        )
    half = ARM.gripper_stroke_m / 2
    limit = (0.0, half, ARM.finger_effort_n, ARM.finger_velocity_m_s)
    out.append(
        _joint(
            FINGER_JOINTS[0],
            "prismatic",
            "arm_link6",
            "finger_left",
            (ARM.finger_origin_x_m, 0, 0),
            axis=(0, 1, 0),
            limit=limit,
        )
    )
    out.append(
        _joint(
            FINGER_JOINTS[1],
            "prismatic",
            "arm_link6",
            "finger_right",
            (ARM.finger_origin_x_m, 0, 0),
            axis=(0, -1, 0),
            limit=limit,
            mimic=FINGER_JOINTS[0],
        )
    )
    out.append(_joint("ee_joint", "fixed", "arm_link6", EE_FRAME, (ARM.tcp_offset_m, 0, 0)))
    out.append(
        _joint(
            "camera_joint",
            "fixed",
            "arm_link6",
            "camera_link",
            MOUNT.camera_in_link6_m,
            (0, MOUNT.camera_pitch_rad, 0),
        )
    )
    out.append(
        _joint(
            "camera_optical_joint",
            "fixed",
            "camera_link",
            CAMERA_FRAME,
            (CAMERA.body_size_m[0] / 2, 0, 0),
            (-math.pi / 2, 0, -math.pi / 2),
        )
    )
    return out


def _go2_parts() -> list[str]:
    g = GO2
    out = [
        _link(BASE_FRAME),
        _link(
            "trunk",
            [(_box(g.trunk_size_m), (0, 0, 0), (0, 0, 0))],
            _inertial(g.trunk_mass_kg, g.trunk_size_m, (0, 0, 0)),
        ),
        _joint("trunk_joint", "fixed", BASE_FRAME, "trunk", (0, 0, g.standing_height_m)),
        _link(
            "head",
            [
                (
                    _cyl(g.head_cylinder_radius_m, g.head_cylinder_length_m),
                    g.head_cylinder_xyz_m,
                    (math.pi / 2, 0, 0),
                ),
                (_sph(g.head_sphere_radius_m), g.head_sphere_xyz_m, (0, 0, 0)),
            ],
        ),
        _joint("head_joint", "fixed", "trunk", "head"),
        _joint("arm_mount_joint", "fixed", "trunk", ARM_BASE_FRAME, MOUNT.arm_base_in_trunk_m),
    ]
    hx, hy = g.hip_xy_m
    m_hip, m_thigh, m_calf = g.leg_masses_kg
    for leg, sx, sy in (("FL", 1, 1), ("FR", 1, -1), ("RL", -1, 1), ("RR", -1, -1)):
        hip_shape = (_cyl(g.hip_radius_m, g.hip_length_m), (0, sy * g.hip_cylinder_y_m, 0))
        thigh_size = (g.thigh_box_m[1], g.thigh_box_m[0], g.thigh_length_m)
        calf_len = g.calf_length_m - g.foot_radius_m
        out += [
            _link(
                f"{leg}_hip",
                [(hip_shape[0], hip_shape[1], (math.pi / 2, 0, 0))],
                _inertial(m_hip, (0.08, 0.08, 0.04), (0, sy * 0.01, 0)),
            ),
            _joint(f"{leg}_hip_joint", "fixed", "trunk", f"{leg}_hip", (sx * hx, sy * hy, 0)),
            _link(
                f"{leg}_thigh",
                [(_box(thigh_size), (0, 0, -g.thigh_length_m / 2), (0, 0, 0))],
                _inertial(m_thigh, thigh_size, (0, 0, -g.thigh_length_m / 2)),
            ),
            _joint(
                f"{leg}_thigh_joint",
                "fixed",
                f"{leg}_hip",
                f"{leg}_thigh",
                (0, sy * g.thigh_y_offset_m, 0),
                (0, g.stand_thigh_rad, 0),
            ),
            _link(
                f"{leg}_calf",
                [
                    (_cyl(g.calf_radius_m, calf_len), (0, 0, -calf_len / 2), (0, 0, 0)),
                    (_sph(g.foot_radius_m), (g.foot_x_m, 0, -g.calf_length_m), (0, 0, 0)),
                ],
                _inertial(m_calf, (0.026, 0.026, g.calf_length_m), (0, 0, -g.calf_length_m / 2)),
            ),
            _joint(
                f"{leg}_calf_joint",
                "fixed",
                f"{leg}_thigh",
                f"{leg}_calf",
                (0, 0, -g.thigh_length_m),
                (0, g.stand_calf_rad, 0),
            ),
        ]
    return out


def urdf_text() -> str:
    """The reference robot's URDF, generated from :mod:`anchor.robots.go2_arx.constants`."""
    header = (
        '<?xml version="1.0"?>\n'
        "<!-- Go2 + ARX X5 reference robot of anchor, GENERATED from\n"
        "     anchor/robots/go2_arx/constants.py by anchor.robots.go2_arx.model.write_urdf();\n"
        "     do not edit. Primitive shapes only; no upstream URDF or mesh is copied. -->\n"
        '<robot name="go2_arx">'
    )
    body = _go2_parts() + _arm_links() + _arm_joints()
    return header + "\n" + "\n".join(body) + "\n</robot>\n"


def write_urdf(path: str | Path | None = None) -> Path:
    """Regenerate the URDF (by default the shipped ``go2_arx.urdf``); returns the path."""
    target = URDF_PATH if path is None else Path(path)
    target.write_text(urdf_text(), encoding="utf-8")
    return target


# ------------------------------------------------------------------------------ model objects


def camera_spec() -> CameraSpec:
    """The wrist D435i's depth stream as a :class:`~anchor.types.CameraSpec` (640 x 480)."""
    return CameraSpec(
        hfov_rad=CAMERA.hfov_rad,
        vfov_rad=CAMERA.vfov_rad,
        min_range_m=CAMERA.min_range_m,
        max_range_m=CAMERA.max_range_m,
    )


def mount_pose() -> Pose3:
    """T_base_armbase: the arm base in the floor-level chassis frame (standing height included)."""
    x, y, z = MOUNT.arm_base_in_trunk_m
    return Pose3.from_translation((x, y, z + GO2.standing_height_m))


def robot_model() -> RobotModel:
    """The reference robot's static description."""
    return RobotModel(
        name="go2_arx",
        urdf_path=URDF_PATH,
        arm_base_frame=ARM_BASE_FRAME,
        ee_frame=EE_FRAME,
        T_base_armbase=mount_pose(),
        footprint_radius_m=GO2.footprint_radius_m,
        camera=camera_spec(),
        gripper_max_width_m=ARM.gripper_stroke_m,
        shell_path=SHELL_PATH,
        footprint_box=FootprintBox(*GO2.footprint_box_m),
    )


def load_shell() -> DualEllipsoidShell:
    """The shipped reachability shell, in the ``arm_base`` frame."""
    return DualEllipsoidShell.from_json(SHELL_PATH)


@functools.lru_cache(maxsize=1)
def arm_model() -> ArmModel:
    """The X5 on the standing Go2 as an :class:`~anchor.reachability.kinematics.ArmModel` (cached).

    Collision model: arm self-collision, arm vs. the Go2 body (trunk, head, legs) and the floor;
    the gripper is held fully open (the conservative case).
    """
    from anchor.reachability.kinematics import ArmModel

    return ArmModel.from_urdf(
        URDF_PATH,
        ARM_BASE_FRAME,
        EE_FRAME,
        body_collision=True,
        ground_z=-mount_pose().translation[2],
        locked_joints=dict.fromkeys(FINGER_JOINTS, ARM.gripper_stroke_m / 2),
        home_q=ARM.home_q,
    )
