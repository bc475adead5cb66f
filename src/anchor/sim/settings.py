"""Every difficulty knob of the household simulator, with units, in one frozen dataclass.

The defaults model the paper's platform (Go2 + ARX X5 + wrist D435i + Mid-360, numbers from
FACTS.md) with mild noise. The evaluation calibrates them by loading a YAML/JSON file through
:func:`anchor.config.load_config` (``load_config(SimSettings, "settings.yaml")``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from anchor.errors import AnchorValueError

__all__ = ["DEFAULT_CONFUSIONS", "SimSettings"]

DEFAULT_CONFUSIONS: tuple[tuple[str, str, float], ...] = (
    ("orange", "apple", 0.15),
    ("apple", "orange", 0.15),
    ("mug", "cup", 0.20),
    ("cup", "mug", 0.20),
    ("bottle", "can", 0.10),
    ("can", "bottle", 0.10),
    ("basket", "box", 0.10),
    ("box", "basket", 0.10),
)
"""(queried category, look-alike category, probability per frame that a visible look-alike is
reported as the queried category): the paper's perceptual ambiguity (§IV-E, failure mode i)."""


@dataclass(frozen=True)
class SimSettings:
    """Difficulty parameters of :class:`anchor.sim.HouseholdSim` (all noise is 1-sigma)."""

    # --- simulation -----------------------------------------------------------------------
    physics_dt_s: float = 0.05
    """Integration step of the base and arm [s]."""

    # --- base -----------------------------------------------------------------------------
    base_speed_noise_frac: float = 0.05
    """Multiplicative noise on executed body velocities (vx, vy, wz) [fraction of command]."""
    base_speed_noise_mps: float = 0.01
    """Additive noise on executed linear velocities [m/s]."""
    base_yaw_rate_noise_rps: float = 0.01
    """Additive noise on the executed yaw rate [rad/s]."""
    localization_noise_m: float = 0.005
    """Noise of the pose the base reports (lidar SLAM estimate) about the true pose [m]."""
    localization_noise_rad: float = 0.003
    """Heading noise of the reported pose [rad]."""
    base_accel_mps2: float = 1.5
    """Linear acceleration limit of the executed velocity [m/s^2] (tracking lag)."""

    # --- wrist D435i depth (FACTS.md §3) --------------------------------------------------
    depth_width_px: int = 640
    """Depth image width [px] (the D435i's 640-wide stream)."""
    depth_height_px: int = 384
    """Depth image height [px] (87 x 58 degrees at square pixels)."""
    depth_coarse_stride: int = 6
    """The whole image is ray-cast at every n-th pixel (rows and columns) [px] ..."""
    depth_roi_max_rays: int = 2500
    """... and each object's projected box at full resolution, at most this many rays [-]."""
    depth_hfov_deg: float = 87.0
    """Horizontal depth field of view [deg]."""
    depth_vfov_deg: float = 58.0
    """Vertical depth field of view [deg]."""
    depth_min_m: float = 0.28
    """Minimum valid depth (min-Z) [m]."""
    depth_max_m: float = 3.0
    """Maximum depth used [m]."""
    depth_subpixel: float = 0.08
    """Stereo subpixel disparity RMS s in sigma_z = Z^2 s / (f B) (Intel BKM) [px]."""
    depth_baseline_m: float = 0.05
    """Stereo baseline B [m]."""
    depth_focal_px: float = 383.0
    """Focal length f of the modelled 640x480 depth stream, used by the noise model [px]."""
    perception_latency_s: float = 0.1
    """Simulated time one ``observe`` takes (capture, detection, segmentation) [s]."""
    depth_dropout_prob: float = 0.01
    """Probability that a valid pixel reads 0 (holes) [-]."""

    # --- Mid-360 lidar (FACTS.md §4) ------------------------------------------------------
    lidar_azimuth_bins: int = 180
    """Rays per elevation ring over 360 degrees [-]."""
    lidar_elevations_deg: tuple[float, ...] = (-7.0, -3.0, 0.0, 4.0, 10.0, 25.0, 52.0)
    """Elevation of each simulated ring [deg] (the sensor covers -7 ... +52)."""
    lidar_height_m: float = 0.40
    """Lidar origin above the floor [m]."""
    lidar_max_range_m: float = 15.0
    """Range cut-off [m] (40 m on the sensor; rooms are smaller)."""
    lidar_min_range_m: float = 0.1
    """Blind zone [m]."""
    lidar_range_noise_m: float = 0.02
    """Range noise [m]."""

    # --- detection and segmentation -------------------------------------------------------
    detect_recall_max: float = 0.97
    """Probability of detecting a fully visible, close object per frame [-]."""
    detect_half_range_m: float = 3.5
    """Distance at which recall has dropped to half of ``detect_recall_max`` [m]."""
    detect_min_pixels: int = 20
    """Fewer visible pixels than this are never detected [px]."""
    detect_max_occlusion: float = 0.85
    """Objects with a larger occluded fraction of their pixels are never detected [-]."""
    detect_occlusion_exponent: float = 1.0
    """Recall is multiplied by (1 - occluded fraction) ** this [-]."""
    detect_confidence_mean: float = 0.85
    """Mean confidence of a true detection of a fully visible object [-]."""
    detect_confidence_sd: float = 0.05
    """Confidence spread [-]."""
    confusion: tuple[tuple[str, str, float], ...] = DEFAULT_CONFUSIONS
    """Look-alike confusions (queried, look-alike, probability per frame); see DEFAULT_CONFUSIONS."""
    confusion_confidence_factor: float = 0.85
    """Confidence of a confused detection relative to a true one [-]."""
    mask_erosion_px: int = 0
    """Pixels trimmed from mask borders (segmentation bleed when negative is not modelled) [px]."""

    # --- arm ------------------------------------------------------------------------------
    arm_max_joint_speed_rps: float = 1.5
    """Joint speed of the simulated position controller [rad/s]."""
    arm_joint_noise_rad: float = 0.002
    """Static joint tracking error after each motion (TCP jitter) [rad]."""

    # --- grasp outcome --------------------------------------------------------------------
    grasp_success_max: float = 0.97
    """Success probability of a perfectly placed grasp [-]."""
    grasp_tilt_tolerance_deg: float = 20.0
    """Approach tilt from vertical (top-down) or horizontal (side) tolerated for free [deg]."""
    grasp_tilt_scale_deg: float = 20.0
    """Beyond the tolerance, success falls as exp(-(excess / scale)^2) [deg]."""
    grasp_centring_sigma_m: float = 0.015
    """Success falls as exp(-0.5 (d / sigma)^2) with the object's offset d from the finger pads [m]."""
    grasp_capture_depth_m: float = 0.045
    """Object centre must lie within this distance of the TCP along the approach axis [m]."""
    grasp_width_margin_m: float = 0.004
    """The opening must exceed the object's width across the fingers by this much [m]."""
    grasp_width_sigma_m: float = 0.006
    """Tight openings (little clearance) cost success as 1 - exp(-clearance / sigma) [m]."""
    gripper_hold_current_a: float = 1.1
    """Motor current when squeezing an object [A]."""
    gripper_free_current_a: float = 0.12
    """Motor current when closed on nothing / idle [A]."""
    gripper_current_noise_a: float = 0.03
    """Current measurement noise [A]."""
    slip_rate_per_s: float = 0.004
    """Rate of a held object slipping out while the robot moves [1/s] (Poisson)."""

    # --- disturbances drawn at random for Level 3 (anchor.sim.levels) ---------------------
    displace_prob: float = 0.6
    """Probability that a Level-3 episode displaces the target after the robot arrives [-]."""
    occlude_prob: float = 0.4
    """Probability that a Level-3 episode occludes the target during the approach [-]."""
    knock_prob: float = 0.3
    """Probability that a Level-3 episode knocks the object from the gripper in transport [-]."""
    occlusion_duration_s: float = 6.0
    """How long a temporary occluder stays [s]."""
    displace_distance_m: tuple[float, float] = (0.25, 0.6)
    """Range of the displacement of a displaced object [m]."""
    displace_max_depth_m: float = 0.15
    """A displaced object lands at most this far in from an edge of its surface that a robot can
    stand at (free floor in front of it) [m]: a person moving an object leaves it where it can
    be picked up, so the disturbance tests re-anchoring, not a task made impossible (every
    scenario's objects start 0.05-0.1 m from such an edge). An edge counts as accessible when
    the body fits 0.45 m out from it, and the Go2/X5 reaches about 0.6 m from the chassis centre
    at table height, so deeper spots (0.25 m was the earlier value) could be out of reach from
    every pose: Level-3 episodes then failed on geometry, for every method."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise AnchorValueError(f"SimSettings.{f.name} must be finite, got {value}")
            if isinstance(value, (int, float)) and not isinstance(value, bool) and value < 0:
                raise AnchorValueError(f"SimSettings.{f.name} must be >= 0, got {value}")
        for name in (
            "detect_recall_max",
            "grasp_success_max",
            "depth_dropout_prob",
            "displace_prob",
            "occlude_prob",
            "knock_prob",
            "detect_max_occlusion",
        ):
            if getattr(self, name) > 1.0:
                raise AnchorValueError(
                    f"SimSettings.{name} is a probability in [0, 1], got {getattr(self, name)}"
                )
        if self.physics_dt_s <= 0.0:
            raise AnchorValueError(f"SimSettings.physics_dt_s must be > 0, got {self.physics_dt_s}")
        if self.depth_width_px < 2 or self.depth_height_px < 2:
            raise AnchorValueError("SimSettings.depth_width_px/height_px must be >= 2")
        if self.depth_coarse_stride < 1 or self.depth_roi_max_rays < 1:
            raise AnchorValueError(
                "SimSettings.depth_coarse_stride/depth_roi_max_rays must be >= 1"
            )
        if not 0.0 < self.depth_min_m < self.depth_max_m:
            raise AnchorValueError(
                f"need 0 < depth_min_m < depth_max_m, got {self.depth_min_m}, {self.depth_max_m}"
            )
        for i, entry in enumerate(self.confusion):
            if len(entry) != 3 or not 0.0 <= float(entry[2]) <= 1.0:
                raise AnchorValueError(
                    f"SimSettings.confusion[{i}] must be (queried, look_alike, p in [0, 1]), "
                    f"got {entry!r}"
                )
        lo, hi = self.displace_distance_m
        if not 0.0 <= lo <= hi:
            raise AnchorValueError(
                f"SimSettings.displace_distance_m must be (lo, hi) with 0 <= lo <= hi, got "
                f"{self.displace_distance_m}"
            )

    def confusions_for(self, queried: str) -> dict[str, float]:
        """Look-alike categories of ``queried`` and their per-frame confusion probability."""
        return {b: float(p) for a, b, p in self.confusion if a == queried}
