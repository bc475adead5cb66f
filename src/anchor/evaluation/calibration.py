"""The simulator's difficulty for the paper protocol, calibrated once, the same for every method.

Procedure (done once, recorded here; never re-run to favour a method): starting from
:class:`anchor.sim.SimSettings`' defaults, candidate overrides were evaluated on the OK-Robot*
baseline only (``benchmarks/calibrate_okrobot.py``, base seed 1000, i.e. not the evaluation's
episodes), aiming at its success rate within ±10 pp of the paper's baseline at each level
(80 / 55 / 25 %, Table II). The chosen overrides are :data:`CALIBRATION`; ANCHOR and its ablations
run with exactly these settings and are reported as measured. :data:`CALIBRATION_LOG` keeps what
was measured.

Outcome of the calibration on this version: **the target band was not reached.** With the
defaults OK-Robot* succeeded in 0 of 10 trials at every level; with every noise source of the
simulator switched off and the grasp model made lenient (second candidate in the log) it still
succeeded in 0 of 10. Its failures are geometric and kinematic, not noise-driven (arm and base
collisions with the furniture at OK-Robot's 0.4 m endpoint, grasp and drop poses without an IK
solution, empty grasps from misplaced finger poses, exploration that does not find the
receptacle), so no SimSettings value can bring it to 80 % at Level 1 without changing the task
itself. The defaults are therefore kept (``CALIBRATION = {}``) and nothing was tuned further.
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

CALIBRATION: dict[str, Any] = {}
"""Overrides of :class:`anchor.sim.SimSettings` defaults (field -> value), each explained in
:data:`CALIBRATION_NOTES`."""

CALIBRATION_NOTES: dict[str, str] = {}
"""Why each override has its value (none: the defaults are kept, see the module docstring)."""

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

CALIBRATION_LOG: dict[str, Any] = {
    "method": "okrobot",
    "script": "benchmarks/calibrate_okrobot.py --trials 10 --workers 2 --candidate ...",
    "trials_per_level": 10,
    "base_seed": 1000,
    "measured_at_commits": ["c9b8530", "4bd1290"],
    "target_sr_percent": {"1": 80.0, "2": 55.0, "3": 25.0},
    "tolerance_pp": 10.0,
    "candidates": [
        {"overrides": {}, "okrobot_sr_percent": {"1": 0.0, "2": 0.0, "3": 0.0}},
        {"overrides": _LENIENT, "okrobot_sr_percent": {"1": 0.0, "2": 0.0, "3": 0.0}},
    ],
    "chosen": {},
    "within_band": False,
    "verdict": "target band not reached; failures are geometric/kinematic, defaults kept",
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
