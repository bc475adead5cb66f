"""The simulator's difficulty for the paper protocol, calibrated once, the same for every method.

Procedure (done once, recorded here; never re-run to favour a method): starting from
:class:`anchor.sim.SimSettings`' defaults, candidate overrides were evaluated on the OK-Robot*
baseline only (``benchmarks/calibrate_okrobot.py``, base seed 1000, i.e. not the evaluation's
episodes), aiming at its success rate within ±10 pp of the paper's baseline at each level
(80 / 55 / 25 %, Table II). The chosen overrides are :data:`CALIBRATION`; ANCHOR and its ablations
run with exactly these settings and are reported as measured. :data:`CALIBRATION_LOG` keeps what
was measured.

Outcome, session 1 (commits c9b8530, 4bd1290): OK-Robot* succeeded in 0 of 10 trials at every
level with the defaults and with every noise source off; its grasp and place executions were its
own then and failed on geometry (finger collisions, unreachable poses). The defaults were kept.

Outcome, session 2 (this version): OK-Robot* now ranks grasps and chooses its endpoint and place
point by OK-Robot's rules but executes them with the shared manipulation and navigation stack
(:func:`anchor.primitives.grasp.choose_executable` / ``execute_grasp``, ``choose_drop_pose``,
the navigation's goal tolerance), as "the same perception and navigation stack" asks, so the
calibration was run again (10 trials per level, base seed 1000). Measured (L1 / L2 / L3 %):
defaults 0 / 20 / 0; a lenient grasp model (tilt tolerance 45 deg, centring sigma 3 cm, width
sigma 3 mm) 40 / 10 / 0; that plus every noise source off 20 / 30 / 20. **The ±10 pp band is
still not reached.** The lenient grasp model is frozen as :data:`CALIBRATION` (smallest largest
deviation from the paper's per-level rates, and it only touches the grasp-outcome model, which
the paper does not pin down); with 10 trials per level each rate carries about ±15 pp. What
still stops OK-Robot* is its own geometry, no setting of the simulator: single-frame grasps
off-centre on partial views, its place point (the near half's top + 0.1 m) dropping items on the
rim or out of reach, no retry after any slip or collision, and Level-3 targets displaced out of
reach of its fixed endpoint.
"""

from __future__ import annotations

import dataclasses
from typing import Any

__all__ = [
    "CALIBRATION",
    "CALIBRATION_LOG",
    "CALIBRATION_NOTES",
    "calibrated_settings",
    "settings_mapping",
]

CALIBRATION: dict[str, Any] = {
    "grasp_tilt_tolerance_deg": 45.0,
    "grasp_centring_sigma_m": 0.03,
    "grasp_width_sigma_m": 0.003,
}
"""Overrides of :class:`anchor.sim.SimSettings` defaults (field -> value), each explained in
:data:`CALIBRATION_NOTES`."""

CALIBRATION_NOTES: dict[str, str] = {
    "grasp_tilt_tolerance_deg": (
        "45 deg instead of 20: a parallel jaw holds a round or boxy object from any approach "
        "within 45 deg of top-down or level; OK-Robot's rank prefers such oblique grasps"
    ),
    "grasp_centring_sigma_m": (
        "3 cm instead of 1.5: the object's offset from the pads that halves success is ~3.5 cm, "
        "about half an object's width (single-frame proposals on partial views are off by 1-4 cm)"
    ),
    "grasp_width_sigma_m": (
        "3 mm instead of 6: with the X5's 88 mm stroke an orange (76 mm) leaves 12 mm; success "
        "now falls only below ~5 mm of clearance"
    ),
}
"""Why each override has its value."""

_LENIENT = {
    "arm_joint_noise_rad": 0.0,
    "base_speed_noise_frac": 0.0,
    "base_speed_noise_mps": 0.0,
    "base_yaw_rate_noise_rps": 0.0,
    "confusion": [],
    "depth_dropout_prob": 0.0,
    "detect_recall_max": 1.0,
    "grasp_centring_sigma_m": 0.03,
    "grasp_success_max": 1.0,
    "grasp_tilt_tolerance_deg": 45.0,
    "localization_noise_m": 0.0,
    "localization_noise_rad": 0.0,
    "slip_rate_per_s": 0.0,
}

_LENIENT_GRASP = {
    "grasp_centring_sigma_m": 0.03,
    "grasp_tilt_tolerance_deg": 45.0,
    "grasp_width_sigma_m": 0.003,
}

CALIBRATION_LOG: dict[str, Any] = {
    "method": "okrobot",
    "script": "benchmarks/calibrate_okrobot.py --trials 10 --workers 2 --candidate ...",
    "trials_per_level": 10,
    "base_seed": 1000,
    "target_sr_percent": {"1": 80.0, "2": 55.0, "3": 25.0},
    "tolerance_pp": 10.0,
    "sessions": [
        {
            "measured_at_commits": ["c9b8530", "4bd1290"],
            "baseline": "own grasp and place execution",
            "candidates": [
                {"overrides": {}, "okrobot_sr_percent": {"1": 0.0, "2": 0.0, "3": 0.0}},
                {"overrides": _LENIENT, "okrobot_sr_percent": {"1": 0.0, "2": 0.0, "3": 0.0}},
            ],
            "chosen": {},
        },
        {
            "measured_at_commits": ["6c23f55+working tree (session 2)"],
            "baseline": "OK-Robot's rules on the shared execution and navigation stack",
            "candidates": [
                {"overrides": {}, "okrobot_sr_percent": {"1": 0.0, "2": 20.0, "3": 0.0}},
                {
                    "overrides": _LENIENT_GRASP,
                    "okrobot_sr_percent": {"1": 40.0, "2": 10.0, "3": 0.0},
                },
                {
                    "overrides": {**_LENIENT, **_LENIENT_GRASP},
                    "okrobot_sr_percent": {"1": 20.0, "2": 30.0, "3": 20.0},
                },
            ],
            "chosen": _LENIENT_GRASP,
        },
    ],
    "chosen": _LENIENT_GRASP,
    "within_band": False,
    "verdict": "target band not reached; the grasp-outcome model made lenient, nothing else tuned",
}
"""What the calibration measured (OK-Robot* success rate per level for each candidate)."""


def calibrated_settings() -> Any:
    """The :class:`anchor.sim.SimSettings` every method runs with."""
    from anchor.sim.settings import SimSettings

    return dataclasses.replace(SimSettings(), **CALIBRATION)


def settings_mapping() -> dict[str, Any]:
    """The calibrated settings as a JSON-ready mapping (stored in ``report.json``)."""
    import json

    data = dataclasses.asdict(calibrated_settings())
    return dict(json.loads(json.dumps(data)))
