"""Every difficulty knob of the household simulator, with units, in one frozen dataclass.

The defaults are the settings of the paper protocol (``anchor bench paper``), chosen once from the
platform's published numbers and from physical arguments, never from a method's score. Each
field's docstring gives its reason and source; "FACTS" is the project's robot fact sheet
(Go2 + ARX X5 + wrist D435i + Mid-360, with its sources), "assumed" marks a value no datasheet
gives. How much the compared methods depend on the assumed ones is measured, not tuned:
``anchor bench sweep`` (:mod:`anchor.evaluation.sweep`) varies the Level-3 disturbance rates,
the detector's recall and look-alike confusion and the depth noise and plots every method's
success rate against each. Other values load from YAML/JSON through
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
reported as the queried category): the paper's perceptual ambiguity (§IV-E, failure mode i).

Assumed rates (no detector publishes per-frame confusions for these pairs): a look-alike is
reported as the queried category in at most one frame in five, so a method that confirms a
detection over several frames (or checks it from closer) usually rejects it, while a method
that trusts one frame is misled now and then. Pairs of the same shape class and size (two
round fruits; two handled drinking vessels) get the higher rates, pairs that differ in aspect
ratio (bottle vs can, basket vs box) the lower. The sensitivity sweep scales all of them by
0, 1 and 2."""


@dataclass(frozen=True)
class SimSettings:
    """Difficulty parameters of :class:`anchor.sim.HouseholdSim` (all noise is 1-sigma).

    The defaults are the paper protocol's settings; every field says why it has its value.
    """

    # --- simulation -----------------------------------------------------------------------
    physics_dt_s: float = 0.05
    """Integration step of the base and arm [s]. At the navigation's 0.5 m/s a step moves the
    base 2.5 cm, half a 5 cm occupancy cell, so contacts are not stepped over."""

    # --- base -----------------------------------------------------------------------------
    base_speed_noise_frac: float = 0.05
    """Multiplicative noise on executed body velocities (vx, vy, wz) [fraction of command].
    Assumed: the Go2's velocity tracking has no published accuracy; 5 % models the foot-slip
    and gait-phase error of a trotting quadruped on a hard floor. The closed loops re-read the
    pose, so it costs time, not success."""
    base_speed_noise_mps: float = 0.01
    """Additive noise on executed linear velocities [m/s] (assumed, as above)."""
    base_yaw_rate_noise_rps: float = 0.01
    """Additive noise on the executed yaw rate [rad/s] (assumed, as above)."""
    localization_noise_m: float = 0.005
    """Noise of the pose the base reports (lidar SLAM estimate) about the true pose [m]. The
    Mid-360 measures each point to <= 2 cm (1 sigma at 10 m) and returns about 20 000 points
    per 10 Hz scan (FACTS §4); scan-to-map matching averages them, so the pose is good to a
    few millimetres in a mapped room."""
    localization_noise_rad: float = 0.003
    """Heading noise of the reported pose [rad]: 5 mm over a 2 m lever arm of matched
    structure (see ``localization_noise_m``)."""
    base_accel_mps2: float = 1.5
    """Linear acceleration limit of the executed velocity [m/s^2] (tracking lag); assumed, a
    fraction of g a 15 kg trotting robot reaches without toppling its arm (FACTS §2)."""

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
    """Horizontal depth field of view [deg] (D435i datasheet, FACTS §3)."""
    depth_vfov_deg: float = 58.0
    """Vertical depth field of view [deg] (D435i datasheet, FACTS §3)."""
    depth_min_m: float = 0.28
    """Minimum valid depth (min-Z) [m] (D435i at 1280x720, FACTS §3)."""
    depth_max_m: float = 3.0
    """Maximum depth used [m] (the D435i's ideal range 0.3-3 m, FACTS §3)."""
    depth_subpixel: float = 0.08
    """Stereo subpixel disparity RMS s in sigma_z = Z^2 s / (f B) (Intel BKM; FACTS §3: 0.05-0.1)
    [px]: 4.2 mm at 1 m, 16.7 mm at 2 m. The sensitivity sweep varies it."""
    depth_baseline_m: float = 0.05
    """Stereo baseline B [m] (FACTS §3)."""
    depth_focal_px: float = 383.0
    """Focal length f of the modelled 640x480 depth stream, used by the noise model [px]
    (measured intrinsics fx = 382.6, FACTS §3)."""
    perception_latency_s: float = 0.1
    """Simulated time one ``observe`` takes (capture, detection, segmentation) [s]: one frame at
    the D435i's 30 fps (33 ms) plus an open-vocabulary detector and segmenter pass on the
    robot's computer (assumed, about 70 ms)."""
    depth_dropout_prob: float = 0.01
    """Probability that a valid pixel reads 0 (holes) [-]. Assumed: within the ideal range the
    D435i's invalid pixels are mostly at depth edges and on specular patches, which the ray
    caster does not model, so a small uniform rate stands in for them."""

    # --- Mid-360 lidar (FACTS.md §4) ------------------------------------------------------
    lidar_azimuth_bins: int = 180
    """Rays per elevation ring over 360 degrees [-] (2 deg, coarser than the sensor's 0.15 deg
    angular precision: enough for a 5 cm grid within 1.4 m)."""
    lidar_elevations_deg: tuple[float, ...] = (-7.0, -3.0, 0.0, 4.0, 10.0, 25.0, 52.0)
    """Elevation of each simulated ring [deg] (the sensor covers -7 ... +52, FACTS §4)."""
    lidar_height_m: float = 0.40
    """Lidar origin above the floor [m] (on the Go2's trunk top, 0.33-0.39 m, FACTS §2)."""
    lidar_max_range_m: float = 15.0
    """Range cut-off [m] (40 m on the sensor; rooms are smaller)."""
    lidar_min_range_m: float = 0.1
    """Blind zone [m] (FACTS §4)."""
    lidar_range_noise_m: float = 0.02
    """Range noise [m] (range precision <= 2 cm 1 sigma, FACTS §4)."""
    head_lidar: bool = True
    """Simulate the Go2's own head lidar (Unitree 4D LiDAR L1) besides the body lidar: its
    hemisphere looks down in front of and around the body, where the body lidar's lowest ring
    (-7 deg from 0.40 m) passes over anything lower than 0.2 m within 1.6 m."""
    head_lidar_xyz_m: tuple[float, float, float] = (0.28945, 0.0, 0.253)
    """Head lidar origin in the base frame (floor level) [m]: (0.28945, 0, -0.046825) from the
    trunk origin (FACTS §2, the Go2 URDF's "radar" frame), the trunk origin 0.30 m up (standing
    height 0.287-0.333 m, FACTS §2)."""
    head_lidar_pitch_rad: float = 2.8782
    """Head lidar pitch about the base y axis [rad] (FACTS §2): its hemisphere's pole points
    down and 15 deg forward."""
    head_lidar_azimuth_bins: int = 72
    """Rays per ring over 360 deg in the sensor frame [-] (the L1 takes 21,600 samples/s; 5 deg
    spacing is enough for a 0.12 m box at 1 m)."""
    head_lidar_elevations_deg: tuple[float, ...] = (2.0, 12.0, 24.0, 38.0, 52.0, 66.0, 80.0)
    """Ring elevations from the sensor's equator towards its pole [deg] (the L1's field of view
    is 360 x 90 deg, a hemisphere: Unitree's L1 product page / user manual)."""
    head_lidar_min_range_m: float = 0.05
    """Head lidar blind zone [m] (0.05 m, Unitree L1 specification)."""
    head_lidar_max_range_m: float = 8.0
    """Head lidar range cut-off [m] (30 m on the sensor at 90 % reflectivity; looking down, its
    rays end on the floor within a few metres)."""
    head_lidar_rear_shadow: float = 0.2
    """Rays whose base-frame direction has x below minus this are dropped [-]: the trunk behind
    the head blocks them (an approximation of the body's shadow)."""

    # --- detection and segmentation -------------------------------------------------------
    detect_recall_max: float = 0.97
    """Probability of detecting a fully visible, close object per frame [-]. Assumed: an
    open-vocabulary detector finds a common household category (all five are COCO/LVIS
    classes) seen whole from under a metre in nearly every frame; occlusion, range and pixel
    count lower it below. The sensitivity sweep varies it."""
    detect_half_range_m: float = 3.5
    """Distance at which recall has dropped to half of ``detect_recall_max`` [m]: beyond the
    D435i's 3 m ideal range an object of 7-10 cm covers fewer than 20 x 20 pixels."""
    detect_min_pixels: int = 20
    """Fewer visible pixels than this are never detected [px] (a 4 x 5 pixel blob carries no
    category evidence)."""
    detect_max_occlusion: float = 0.85
    """Objects with a larger occluded fraction of their pixels are never detected [-]."""
    detect_occlusion_exponent: float = 1.0
    """Recall is multiplied by (1 - occluded fraction) ** this [-] (linear in the visible part)."""
    detect_confidence_mean: float = 0.85
    """Mean confidence of a true detection of a fully visible object [-]."""
    detect_confidence_sd: float = 0.05
    """Confidence spread [-]."""
    confusion: tuple[tuple[str, str, float], ...] = DEFAULT_CONFUSIONS
    """Look-alike confusions (queried, look-alike, probability per frame); on in the protocol,
    rates and reasons in :data:`DEFAULT_CONFUSIONS`."""
    confusion_confidence_factor: float = 0.85
    """Confidence of a confused detection relative to a true one [-]."""
    mask_erosion_px: int = 0
    """Pixels trimmed from mask borders (segmentation bleed when negative is not modelled) [px]."""

    # --- arm ------------------------------------------------------------------------------
    arm_max_joint_speed_rps: float = 1.5
    """Joint speed of the simulated position controller [rad/s] (below the SDK's 5 rad/s
    limit, FACTS §1, as a trajectory controller carrying a payload runs)."""
    arm_joint_noise_rad: float = 0.002
    """Static joint tracking error after each motion (TCP jitter) [rad]: about 1 mm at the
    TCP for the X5's 0.6 m working reach; assumed for its geared 4310 motors (FACTS §1)."""

    # --- grasp outcome --------------------------------------------------------------------
    grasp_success_max: float = 1.0
    """Success probability of a perfectly placed grasp [-]: 1, every failure of the model has a
    cause in the executed pose (tilt, centring, clearance); no unexplained term is added."""
    grasp_tilt_tolerance_deg: float = 27.0
    """Approach tilt from vertical (top-down) or horizontal (side) tolerated for free [deg]: the
    half-angle of the friction cone, atan(mu) with mu = 0.5 for a plastic finger pad on fruit,
    glazed ceramic or plastic (dry friction 0.3-0.6); within it the squeeze does not push the
    object out of the jaws."""
    grasp_tilt_scale_deg: float = 20.0
    """Beyond the tolerance, success falls as exp(-(excess / scale)^2) [deg] (a smooth fall to
    1/e 20 deg outside the cone)."""
    grasp_centring_sigma_m: float = 0.03
    """Success falls as exp(-0.5 (d / sigma)^2) with the object's offset d from the finger pads
    [m]: half the height of the X5's finger pads (z extent 0.061 m, FACTS §1), so an object
    gripped at a pad's edge succeeds about 60 % of the time."""
    grasp_capture_depth_m: float = 0.045
    """Object centre must lie within this distance of the finger pads' middle along the approach
    axis [m] (half the 9 cm finger length, FACTS §1 finger AABB)."""
    grasp_width_margin_m: float = 0.004
    """The opening must exceed the object's width across the fingers by this much [m] (2 mm per
    finger of pad compliance and position error)."""
    grasp_width_sigma_m: float = 0.002
    """Tight openings (little clearance) cost success as 1 - exp(-clearance / sigma) [m]: the
    TCP's lateral uncertainty relative to the object, about 1 mm of joint jitter
    (``arm_joint_noise_rad``) and 1 mm of depth noise at the 0.5 m grasp range
    (``depth_subpixel``) combined."""
    gripper_hold_current_a: float = 1.1
    """Motor current when squeezing an object [A] (the DM-J4310 gripper motor; assumed)."""
    gripper_free_current_a: float = 0.12
    """Motor current when closed on nothing / idle [A] (assumed)."""
    gripper_current_noise_a: float = 0.03
    """Current measurement noise [A] (assumed)."""
    slip_rate_per_s: float = 0.004
    """Rate of a held object slipping out while the robot moves [1/s] (Poisson). Assumed, no
    published figure: about one slip per four minutes of carrying, the order of the paper's
    regrasp-after-slip anomalies (§IV-E, 17 L1 anomalies over 60 real trials)."""

    # --- disturbances drawn at random for Level 3 (anchor.sim.levels) ---------------------
    displace_prob: float = 0.5
    """Probability that a Level-3 episode displaces the target after the robot arrives [-].
    The paper names two Level-3 perturbations (§IV-A: displacing the object after the robot
    arrives, temporarily occluding the target during the approach) and gives no split, so
    each is drawn with probability 1/2, independently; an episode that draws neither gets one
    of the two at random (Level 3 is disturbed by definition). Each occurs in 5/8 of the
    episodes, both in 1/4. The sensitivity sweep varies both rates."""
    occlude_prob: float = 0.5
    """Probability that a Level-3 episode occludes the target during the approach [-] (see
    ``displace_prob``)."""
    occlusion_duration_s: float = 6.0
    """How long a temporary occluder stays [s]: a person who steps between robot and table and
    stays a few seconds (a walker crossing at 1.4 m/s would block a 0.4 m panel for 0.3 s,
    which no method notices). Assumed."""
    displace_distance_m: tuple[float, float] = (0.25, 0.6)
    """Range of the displacement of a displaced object [m]: a person moving an item aside on
    the same surface, one arm's reach (0.25-0.6 m), not carrying it away."""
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
        if self.head_lidar_azimuth_bins < 1 or not all(
            0.0 <= e <= 90.0 for e in self.head_lidar_elevations_deg
        ):
            raise AnchorValueError(
                "SimSettings.head_lidar_azimuth_bins must be >= 1 and head_lidar_elevations_deg "
                f"within [0, 90] deg, got {self.head_lidar_azimuth_bins}, "
                f"{self.head_lidar_elevations_deg}"
            )
        if not 0.0 < self.head_lidar_min_range_m < self.head_lidar_max_range_m:
            raise AnchorValueError(
                "need 0 < head_lidar_min_range_m < head_lidar_max_range_m, got "
                f"{self.head_lidar_min_range_m}, {self.head_lidar_max_range_m}"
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
