"""Settings of the OK-Robot* baseline: OK-Robot's published values, the Go2's own footprint."""

from __future__ import annotations

import math
from dataclasses import dataclass

from anchor.errors import AnchorValueError
from anchor.primitives.look import DEFAULT_LOOK_CANDIDATES, DEFAULT_LOOK_Z_RANGE_M

__all__ = ["OKRobotConfig"]


@dataclass(frozen=True, slots=True)
class OKRobotConfig:
    """Settings of the OK-Robot* baseline (OK-Robot's published values as defaults)."""

    cell_m: float = 0.1
    """Occupancy cell of the endpoint rule [m] (``configs/path.yaml`` ``resolution``)."""
    inflation_radius_m: float | None = None
    """Obstacle inflation of the endpoint rule [m] (``occ_avoid_radius``); ``None``: the robot
    model's footprint radius (Go2: 0.40 m, FACTS section 2). OK-Robot's 0.2 m was sized for the
    Stretch's base."""
    obstacle_z_band_m: tuple[float, float] = (0.05, 1.5)
    """Depth and lidar points in this height band mark their cells occupied in the endpoint
    rule's map [m] (OK-Robot's obstacle map comes from the 3-D point cloud between the floor and
    1.5 m above it, so table tops are obstacles); see :class:`OKRobotWorld`."""
    prescan_m: float = 1.5
    """A target farther than this is first approached to the agent's viewpoint and observed,
    standing in for OK-Robot's prior scan of the home (:class:`OKRobotNavigate`) [m]."""
    look_x_m: float = 0.15
    """Look pose: TCP forward offset in the arm-base frame [m] (:func:`look_pose`)."""
    look_raise_m: float = 0.1
    """Look pose: TCP height above the target [m]."""
    look_z_range_m: tuple[float, float] = DEFAULT_LOOK_Z_RANGE_M
    """Look pose: allowed TCP heights in the arm-base frame [m] (the agent's)."""
    look_candidates: tuple[tuple[float, float], ...] = DEFAULT_LOOK_CANDIDATES
    """(look_x_m, look_raise_m) pairs tried in order, the TCP forward then towards the target's
    bearing; the first IK-feasible look pose is used (the agent's,
    :func:`anchor.primitives.look.point_camera_at`, whose raised poses let the wrist camera look
    down into a floor receptacle as OK-Robot's head camera can)."""
    angle_weight: float = 0.1
    """Weight of the angle**4 penalty in the grasp rescoring [-] (``ObjectHandler.pickup``)."""
    rescore_min_score: float = 0.095
    """Score guard: only proposals scoring at least this are rescored [-]
    (``ObjectHandler.pickup``)."""
    max_tries: int = 11
    """Images per manipulation step, the centring one included (``ObjectHandler.manipulate``)."""
    tilt_offsets_rad: tuple[float, float] = (-0.1, 0.1)
    """Camera tilts tried after the centred one at each base offset [rad]
    (``grasper_utils.capture_and_process_image``: ``head_tilt_angles``)."""
    side_shifts_m: tuple[float, float, float] = (0.1, -0.2, 0.1)
    """Lateral base moves after each round of tilts [m]: to +0.1, to -0.1, back to the centre
    (``capture_and_process_image``: ``base_trans``)."""
    place_clearance_m: float = 0.1
    """Release height above the top of the receptacle's near part [m] (:func:`okrobot_place_point`)."""
    find_timeout_s: float = 600.0
    """Budget of each ``obj_find`` [s] (same as the agent's)."""
    step_timeout_s: float = 120.0
    """Budget of each navigate / grasp / place step [s]."""
    seed: int = 0
    """Episode seed (recorded in the episode id)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.cell_m) and self.cell_m > 0.0):
            raise AnchorValueError(
                f"OKRobotConfig.cell_m must be a positive length [m], got {self.cell_m!r}"
            )
        r = self.inflation_radius_m
        if r is not None and not (math.isfinite(r) and r >= 0.0):
            raise AnchorValueError(
                f"OKRobotConfig.inflation_radius_m must be None (the robot's footprint radius) "
                f"or a finite length >= 0 [m], got {r!r}"
            )
        if self.max_tries < 2:
            raise AnchorValueError(
                f"OKRobotConfig.max_tries must be >= 2 (one centring image, one attempt), got "
                f"{self.max_tries!r}"
            )
