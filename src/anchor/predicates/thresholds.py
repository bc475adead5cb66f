"""The calibrated thresholds of the predicate rules G(A_t) (paper §III-A.2).

Load them from YAML/JSON with ``anchor.config.load_config(Thresholds, path_or_mapping)``; unknown
keys and bad values are rejected with an :class:`~anchor.errors.AnchorConfigError` naming the
field.

Hysteresis: every threshold comparison uses a stricter threshold to switch an atom on than to keep
it on. An atom that held in the previous cycle keeps holding while its value stays inside the
band (e.g. ``near`` switches on at ``d <= eps_near_m`` and off only at
``d > eps_near_m + near_band_m``), so a value sitting on a threshold does not flicker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from anchor.errors import AnchorValueError
from anchor.world.tracking import TrackerConfig

if TYPE_CHECKING:
    from anchor.types import GripperReading

__all__ = ["Thresholds"]


@dataclass(frozen=True, slots=True)
class Thresholds:
    """Thresholds of the built-in rules, with units.

    The defaults are starting points (the paper does not publish its values); calibrate the
    gripper current and width on your robot.
    """

    eps_near_m: float = 0.8
    """ε_near: planar distance [m] between the chassis origin and the object centroid for
    ``near``."""
    near_band_m: float = 0.05
    """Hysteresis band [m]: a ``near`` atom that held stays true up to ``eps_near_m + band``."""
    eps_in: float = 0.5
    """ε_in: minimum planar overlap ratio φ_xy (Eq. 2) for ``in``, in (0, 1]."""
    in_band: float = 0.05
    """Hysteresis band of φ_xy: an ``in`` atom that held stays true down to ``eps_in - band``."""
    in_vertical_check: bool = True
    """Whether ``in`` also requires the object's bottom inside the container's height band."""
    in_vertical_tolerance_m: float = 0.05
    """Slack [m] below the container's bottom and above its top for the vertical check."""
    loaded_current_a: float = 0.6
    """Gripper motor current [A] at or above which a closed gripper is squeezing something."""
    current_band_a: float = 0.1
    """Hysteresis band [A] of the loaded-grasp current."""
    min_closed_width_m: float = 0.005
    """Finger opening [m] above which a closed gripper is closed on an object, not on nothing."""
    width_band_m: float = 0.002
    """Hysteresis band [m] of the closed-on-object width."""
    min_roi_points: int = 20
    """Wrist-ROI depth points that must fall on the object for ``holding``."""
    roi_points_band: int = 5
    """Hysteresis band [points] of the ROI count."""
    roi_match_margin_m: float = 0.03
    """Margin [m] by which the object's box is grown when counting ROI points on it."""
    stability_k: int = 3
    """Segmentation stability: detections needed in the window (used by the tracker)."""
    stability_m: int = 5
    """Segmentation stability: window length in in-view frames (used by the tracker)."""
    stability_min_points: int = 30
    """Minimum segmented points of a stable detection (tracker) and of an ``aligned`` target."""
    shell_margin_m: float = 0.02
    """Margin [m] inside the reachability shell for switching ``aligned`` on: the centroid and
    the six points at ± margin along the arm-base axes must all lie in the shell. An atom that
    held needs only the centroid inside (this margin is the shell's hysteresis band)."""
    max_reach_m: float = 0.75
    """Fallback reach [m] about the arm-base origin used by ``aligned`` when no shell is given."""

    def __post_init__(self) -> None:
        nonneg = (
            "eps_near_m",
            "near_band_m",
            "in_band",
            "in_vertical_tolerance_m",
            "loaded_current_a",
            "current_band_a",
            "min_closed_width_m",
            "width_band_m",
            "roi_match_margin_m",
            "shell_margin_m",
        )
        for name in nonneg:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise AnchorValueError(f"Thresholds.{name} must be finite and >= 0, got {v!r}")
        if not 0.0 < self.eps_in <= 1.0 or not self.in_band < self.eps_in:
            raise AnchorValueError(
                f"Thresholds.eps_in must be in (0, 1] and in_band < eps_in, got eps_in="
                f"{self.eps_in}, in_band={self.in_band}"
            )
        if not (math.isfinite(self.max_reach_m) and self.max_reach_m > 0.0):
            raise AnchorValueError(f"Thresholds.max_reach_m must be > 0, got {self.max_reach_m}")
        if self.current_band_a > self.loaded_current_a:
            raise AnchorValueError(
                f"Thresholds.current_band_a ({self.current_band_a}) must not exceed "
                f"loaded_current_a ({self.loaded_current_a})"
            )
        if self.width_band_m > self.min_closed_width_m:
            raise AnchorValueError(
                f"Thresholds.width_band_m ({self.width_band_m}) must not exceed "
                f"min_closed_width_m ({self.min_closed_width_m})"
            )
        if self.min_roi_points < 1 or not 0 <= self.roi_points_band < self.min_roi_points:
            raise AnchorValueError(
                "Thresholds needs min_roi_points >= 1 and 0 <= roi_points_band < min_roi_points, "
                f"got {self.min_roi_points} and {self.roi_points_band}"
            )
        if not 1 <= self.stability_k <= self.stability_m or self.stability_min_points < 1:
            raise AnchorValueError(
                "Thresholds needs 1 <= stability_k <= stability_m and stability_min_points >= 1, "
                f"got k={self.stability_k}, m={self.stability_m}, n={self.stability_min_points}"
            )

    def loaded(self, reading: GripperReading) -> bool:
        """Whether a gripper reading shows a held object.

        Current at least ``loaded_current_a`` and width at least ``min_closed_width_m``, without
        the ``holding`` predicate's hysteresis band.
        """
        return bool(
            reading.current_a >= self.loaded_current_a
            and reading.width_m >= self.min_closed_width_m
        )

    def tracker_config(self, **overrides: float) -> TrackerConfig:
        """A :class:`~anchor.world.tracking.TrackerConfig` with this segmentation-stability rule.

        Args:
            **overrides: Other ``TrackerConfig`` fields (e.g. ``match_distance_m=0.3``).
        """
        fields: dict[str, float] = {
            "stability_k": self.stability_k,
            "stability_m": self.stability_m,
            "min_points": self.stability_min_points,
        }
        fields.update(overrides)
        try:
            return TrackerConfig(**fields)  # type: ignore[arg-type]
        except TypeError as exc:
            raise AnchorValueError(f"bad TrackerConfig override: {exc}") from exc
