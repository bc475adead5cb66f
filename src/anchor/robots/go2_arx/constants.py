"""Every number of the Go2 + ARX X5 + D435i reference robot, in one typed place, with its source.

Sources (ids as in the project's robot fact sheet, ``shared/robot/FACTS.md``):

* **A1/A2/A5** - ARX X5 "variant A" kinematics: ARXroboticsX/ARX_X5 ``x5.urdf`` @c7832878,
  real-stanford/arx5-sdk ``models/X5.urdf`` and ``include/app/config.h`` @79240efc (the limits
  the SDK controller enforces), PyPI ``arx-x5-sdk`` 0.1.7.
* **A3** - ARXroboticsX/ARX_Model ``X5/X5A/urdf/X5A.urdf`` @7438644: finger joints (2 x 0.044 m
  prismatic) and the per-link mesh bounding boxes the collision primitives are sized from.
* **A6** - ARX X5 SDK PDF: gripper 0-80 mm, about 0.585 kg.
* **G1** - unitreerobotics/unitree_ros ``go2_description.urdf`` @a3b70cae: trunk box, head,
  hips, thighs, calves, feet, masses. **G2** - mujoco_menagerie ``unitree_go2/go2.xml`` @2ffe3e3:
  the ``home`` stand (thigh 0.9 rad, calf -1.8 rad).
* **M1** - WM4N-Group/GO2-ARX5-MUJOCO ``go2_arx5.xml`` @629e666: arm base at (0, 0, 0.06) in the
  Go2 trunk frame.
* **D1** - Intel D435i datasheet (depth FOV 87 x 58 deg, range), realsense-ros ``_d435.urdf.xacro``
  @0524b8a (body 90 x 25 x 25 mm, 50 mm baseline), a measured unit's 640 x 480 intrinsics, and the
  Intel stereo depth RMS formula ``sigma_z = Z^2 s / (f B)`` (subpixel s = 0.08).

Numbers marked *project choice* have no published source (the wrist-camera bracket, the
primitive radii rounded from mesh boxes); they are documented here and nowhere else.

Frames: ``base`` is the floor-level chassis frame under the trunk centre (x forward, z up);
``trunk`` is the Go2 body frame; ``arm_base`` the X5 ``base_link``; ``ee`` the TCP (+x approach);
``camera`` the D435i depth optical frame (+z optical axis, +x right, +y down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "ARM",
    "CAMERA",
    "GO2",
    "MOUNT",
    "ArmConstants",
    "CameraConstants",
    "Go2Constants",
    "MountConstants",
]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class ArmConstants:
    """ARX X5, variant A (A1/A2/A5), with the SDK's limits (A2 ``config.h``, model "X5")."""

    joint_names: tuple[str, ...] = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
    """URDF joint names, base to wrist."""
    joint_origins_xyz: tuple[Vec3, ...] = (
        (0.0, 0.0, 0.0603),
        (0.02, 0.0, 0.0402),
        (-0.264, 0.0, 0.0),
        (0.245, 0.0, -0.056),
        (0.06575, -0.001, -0.0825),
        (0.02845, 0.0, 0.0825),
    )
    """Joint origins in the parent link frame [m] (A2 X5.urdf)."""
    joint_origins_rpy: tuple[Vec3, ...] = (
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (-math.pi, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0),
        (-math.pi, 0.0, 0.0),
    )
    """Joint origin roll-pitch-yaw in the parent link frame [rad] (A2 X5.urdf)."""
    joint_axes: tuple[Vec3, ...] = (
        (0.0, 0.0, 1.0),
        (0.0, 1.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.0, 0.0, 1.0),
        (1.0, 0.0, 0.0),
    )
    """Joint axes in the child link frame (A2 X5.urdf)."""
    lower_rad: tuple[float, ...] = (-3.14, -0.05, -0.10, -1.60, -1.57, -2.0)
    """Lower joint limits the SDK enforces [rad] (A2 config.h)."""
    upper_rad: tuple[float, ...] = (2.618, 3.50, 3.20, 1.55, 1.57, 2.0)
    """Upper joint limits the SDK enforces [rad] (A2 config.h)."""
    velocity_rad_s: tuple[float, ...] = (5.0, 5.0, 5.5, 5.5, 5.0, 5.0)
    """Joint velocity limits [rad/s] (A2 config.h)."""
    effort_nm: tuple[float, ...] = (30.0, 40.0, 30.0, 15.0, 10.0, 10.0)
    """Joint torque limits [N m] (A2 config.h)."""
    link_masses_kg: tuple[float, ...] = (0.428, 0.064, 1.165, 0.546, 0.081, 0.655, 0.581)
    """Masses of base_link, link1 ... link6 (link6 includes the gripper) [kg] (A2 X5.urdf)."""
    tcp_offset_m: float = 0.145
    """TCP along link6 +x [m] (A2 X5.urdf ``eef_link``)."""
    home_q: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    """Home configuration [rad]: q = 0 is the folded rest pose of ``reset_to_home`` (A2)."""
    gripper_stroke_m: float = 0.088
    """Full finger opening [m] (A2 config.h ``gripper_width``; A3 2 x 0.044 prismatic)."""
    finger_origin_x_m: float = 0.0866
    """Finger joints along link6 +x [m] (A3 X5A.urdf, 0.08657)."""
    finger_length_m: float = 0.0714
    """Finger box length along link6 +x [m]: tip 0.158 m from link6 (A3 mesh box)."""
    finger_height_m: float = 0.03
    """Finger pad height across the closing and approach directions [m] (project choice: half
    the A3 mesh box of the finger links, z -0.030 ... 0.031, which includes the finger's
    mounting block; 0.06 m made every table-top grasp of the planner's collision model and the
    kinematic simulator's arm check graze the table)."""
    finger_velocity_m_s: float = 0.3
    """Gripper speed [m/s] (A2 config.h)."""
    finger_effort_n: float = 1.5
    """Gripper torque limit, used as the finger effort limit (A2 config.h, 1.5)."""
    finger_mass_kg: float = 0.065
    """Mass of one finger [kg] (A3 X5A.urdf)."""
    link_radius_m: float = 0.03
    """Radius of the upper-arm and forearm cylinders [m] (project choice: the A3/A4 mesh boxes
    are +-0.03 in z and 0.029-0.038 in y; 0.033 would already touch link1 at the rest pose
    q = 0, where the real arm rests folded)."""

    @property
    def nq(self) -> int:
        """Number of arm joints."""
        return len(self.joint_names)


@dataclass(frozen=True, slots=True)
class Go2Constants:
    """Unitree Go2 body at the standing pose, as primitive collision shapes (G1, G2)."""

    trunk_size_m: Vec3 = (0.3762, 0.0935, 0.114)
    """Trunk collision box, centred on the trunk origin [m] (G1, G2)."""
    trunk_mass_kg: float = 6.921
    """Trunk mass [kg] (G1)."""
    head_cylinder_xyz_m: Vec3 = (0.285, 0.0, 0.01)
    """Head cylinder centre in the trunk frame, axis along y [m] (G1)."""
    head_cylinder_radius_m: float = 0.05
    """Head cylinder radius [m] (G1)."""
    head_cylinder_length_m: float = 0.09
    """Head cylinder length [m] (G1)."""
    head_sphere_xyz_m: Vec3 = (0.293, 0.0, -0.06)
    """Head (chin) sphere centre in the trunk frame [m] (G1)."""
    head_sphere_radius_m: float = 0.047
    """Head sphere radius [m] (G1)."""
    hip_xy_m: tuple[float, float] = (0.1934, 0.0465)
    """|x|, |y| of the hip joints in the trunk frame [m] (G1)."""
    thigh_y_offset_m: float = 0.0955
    """|y| of the thigh joint from the hip joint [m] (G1)."""
    thigh_length_m: float = 0.213
    """Hip-to-knee length [m] (G1)."""
    calf_length_m: float = 0.213
    """Knee-to-foot length [m] (G1)."""
    foot_x_m: float = -0.002
    """Foot sphere x offset in the calf frame [m] (G1)."""
    foot_radius_m: float = 0.022
    """Foot sphere radius [m] (G1)."""
    hip_radius_m: float = 0.046
    """Hip motor cylinder radius [m] (G1)."""
    hip_length_m: float = 0.04
    """Hip motor cylinder length [m] (G1)."""
    hip_cylinder_y_m: float = 0.08
    """|y| of the hip motor cylinder from the hip joint [m] (G1)."""
    thigh_box_m: tuple[float, float] = (0.0245, 0.034)
    """Thigh box cross-section (y, x) [m]; its length is ``thigh_length_m`` (G1)."""
    calf_radius_m: float = 0.013
    """Calf cylinder radius [m] (G1, 0.012-0.013)."""
    leg_masses_kg: tuple[float, float, float] = (0.678, 1.152, 0.154 + 0.04)
    """Hip, thigh, calf + foot masses per leg [kg] (G1)."""
    stand_thigh_rad: float = 0.9
    """Thigh angle of the standing pose [rad] (G2 ``home`` keyframe)."""
    stand_calf_rad: float = -1.8
    """Calf angle of the standing pose [rad] (G2 ``home`` keyframe)."""
    footprint_radius_m: float = 0.415
    """Circle about the base origin bounding the body and legs [m]: the farthest corner of
    ``footprint_box_m``, hypot(0.38, 0.165) = 0.4143 m, rounded up (FACTS section 2); what the
    body sweeps turning in place."""
    footprint_box_m: tuple[float, float, float, float] = (-0.38, 0.34, -0.165, 0.165)
    """The body and legs' floor-plane rectangle (x_min, x_max, y_min, y_max) in the base frame
    [m] (FACTS section 2; the simulator's chassis collision box)."""

    @property
    def standing_height_m(self) -> float:
        """Trunk origin above the floor at the standing pose [m] (feet spheres touch z = 0).

        Leg forward kinematics of G1 at (0, ``stand_thigh_rad``, ``stand_calf_rad``) plus the foot
        radius: 0.2884 m (FACTS quotes 0.287 m for the same pose; menagerie's keyframe z is 0.27).
        """
        t, c = self.stand_thigh_rad, self.stand_thigh_rad + self.stand_calf_rad
        knee_z = -self.thigh_length_m * math.cos(t)
        foot_z = knee_z + (-self.foot_x_m * math.sin(c) - self.calf_length_m * math.cos(c))
        return -foot_z + self.foot_radius_m


@dataclass(frozen=True, slots=True)
class MountConstants:
    """Where the arm sits on the dog (M1)."""

    arm_base_in_trunk_m: Vec3 = (0.0, 0.0, 0.06)
    """X5 ``base_link`` origin in the Go2 trunk frame [m], axes aligned (M1)."""
    camera_in_link6_m: Vec3 = (0.03, 0.0, 0.0475)
    """D435i body centre in the X5 link6 frame [m] (project choice: on top of the gripper)."""
    camera_pitch_rad: float = 0.25
    """Downward tilt of the camera about link6 +y [rad] (project choice: the finger tips at
    about 0.2 m ahead sit near the image centre)."""


@dataclass(frozen=True, slots=True)
class CameraConstants:
    """Intel RealSense D435i depth stream at 640 x 480 (D1)."""

    width_px: int = 640
    """Image width [px]."""
    height_px: int = 480
    """Image height [px]."""
    fx_px: float = 382.6
    """Depth focal length x [px] (one measured unit, 640 x 480)."""
    fy_px: float = 382.6
    """Depth focal length y [px]."""
    cx_px: float = 319.0
    """Principal point x [px]."""
    cy_px: float = 246.3
    """Principal point y [px]."""
    spec_hfov_deg: float = 87.0
    """Datasheet depth horizontal FOV [deg] (+-3)."""
    spec_vfov_deg: float = 58.0
    """Datasheet depth vertical FOV [deg] (+-3)."""
    min_range_m: float = 0.28
    """Minimum depth at 1280 x 720 [m] (Intel spec; about 0.15 m at 640 x 480 by Intel's formula)."""
    max_range_m: float = 3.0
    """End of the ideal range [m] (Intel spec: 0.3-3 m)."""
    baseline_m: float = 0.05
    """Stereo baseline [m] (realsense-ros xacro)."""
    subpixel: float = 0.08
    """Subpixel disparity RMS s of the depth noise model (Intel BKM, 0.05-0.1)."""
    body_size_m: Vec3 = (0.025, 0.09, 0.025)
    """Camera body (depth along the optical axis, width, height) [m] (realsense-ros xacro)."""
    mass_kg: float = 0.072
    """Camera mass [kg] (realsense-ros xacro, marked unreliable there)."""

    @property
    def hfov_rad(self) -> float:
        """Horizontal FOV of the pinhole model [rad]: 2 atan(W / 2 fx) (about 79.8 deg)."""
        return 2.0 * math.atan(0.5 * self.width_px / self.fx_px)

    @property
    def vfov_rad(self) -> float:
        """Vertical FOV of the pinhole model [rad]: 2 atan(H / 2 fy) (about 64 deg)."""
        return 2.0 * math.atan(0.5 * self.height_px / self.fy_px)

    def depth_sigma_m(self, depth_m: float) -> float:
        """Depth noise RMS [m] at ``depth_m``: Z^2 s / (f B) (Intel BKM; 4.2 mm at 1 m)."""
        return depth_m * depth_m * self.subpixel / (self.fx_px * self.baseline_m)


ARM = ArmConstants()
"""The ARX X5 constants."""
GO2 = Go2Constants()
"""The Go2 constants."""
MOUNT = MountConstants()
"""The arm and camera mounts."""
CAMERA = CameraConstants()
"""The D435i constants."""
