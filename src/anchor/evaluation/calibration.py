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

Outcome, session 2: OK-Robot* now ranks grasps and chooses its endpoint and place point by
OK-Robot's rules but executes them with the shared manipulation and navigation stack
(:func:`anchor.primitives.grasp.choose_executable` / ``execute_grasp``, ``choose_drop_pose``,
the navigation's goal tolerance), as "the same perception and navigation stack" asks, so the
calibration was run again (10 trials per level). Measured (L1 / L2 / L3 %): defaults 0 / 20 / 0;
a lenient grasp model (tilt tolerance 45 deg, centring sigma 3 cm, width sigma 3 mm)
40 / 10 / 0; that plus every noise source off 20 / 30 / 20. The band was not reached; the
lenient grasp model was frozen.

Outcome, session 4 (this version): three defects of the baseline itself, found in its traces,
were fixed first (each documented in :mod:`anchor.baselines.okrobot`): its obstacle map had
marked its own footprint and the carried item (no endpoint found); its place point was not
OK-Robot's (now the median of 1 cm floor cells, the near part's top + 0.1 m); and it searched
for the receptacle with the item in the hand, where the item hides the receptacle from the
wrist camera and slips during the search (now both objects are localised first, as OK-Robot
looks both up in its prior memory), and it could not look down into a floor receptacle. Then
the candidates were measured again, 40 trials per level on the calibration seeds (L1 / L2 /
L3 %, :data:`CALIBRATION_LOG`): the session-2 setting 40 / 50 / 10 (20 trials); a lower slip
rate 50 / 55 / 10 (20 trials); plus no detection misses, no look-alike confusion and a grasp
ceiling of 1: 65 / 50 / 25; the same with every motion and sensor noise off 65 / 50 / 17.5;
with a centring sigma of 4 cm 67.5 / 50 / 25, and of **5 cm 70 / 50 / 25** (the chosen one:
largest deviation 10 pp, at the edge of the band); the chosen one with look-alike confusion
back on 60 / 57.5 / 20. With 40 trials a rate carries about ±14 pp, so the choice between the
last candidates is within noise. After two later fixes that apply to every method (raised look
poses for floor receptacles; displaced objects at most 0.15 m in from an accessible edge) the
settings measured 70 / 50 / 22.5 %, but the evaluation's seeds gave 45 / 55 / 15 % and two more
seed sets 55 and 57.5 % at Level 1: the calibration seeds had been a favourable draw.

The traces of those Level-1 failures showed two more defects of the baseline's adaptation, fixed
in :mod:`anchor.baselines.okrobot`: its memory lost the receptacle when the tracker expired a
track that was in view but hidden behind the carried item (OK-Robot's memory does not forget),
and its place point came from the wrist camera's view past the held item, a sliver of the
receptacle (OK-Robot's head camera is not blocked; now the receptacle as last seen with the
hand empty). The calibration was then run on two seed sets, 80 trials per level (base seeds
1000 and 2000): the previous settings gave 76.25 / 50 / 42.5 %, Level 3 above the band (with
reachable displacements OK-Robot* re-segments a moved object and often still grasps it), so the
Level-3 disturbance rates were raised: displacement probability 0.9 and knock probability 0.7
give **76.25 / 50 / 23.75 %** (paper 80 / 55 / 25 %), the frozen :data:`CALIBRATION`.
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
    "grasp_centring_sigma_m": 0.05,
    "grasp_width_sigma_m": 0.002,
    "grasp_success_max": 1.0,
    "detect_recall_max": 1.0,
    "confusion": [],
    "slip_rate_per_s": 0.001,
    "displace_prob": 0.9,
    "knock_prob": 0.7,
}
"""Overrides of :class:`anchor.sim.SimSettings` defaults (field -> value), each explained in
:data:`CALIBRATION_NOTES`."""

CALIBRATION_NOTES: dict[str, str] = {
    "grasp_tilt_tolerance_deg": (
        "45 deg instead of 20: a parallel jaw holds a round or boxy object from any approach "
        "within 45 deg of top-down or level; OK-Robot's rank prefers such oblique grasps"
    ),
    "grasp_centring_sigma_m": (
        "5 cm instead of 1.5: closing fingers push an off-centre object towards the middle, so "
        "success halves only at ~6 cm offset (an object outside the fingers still fails: the "
        "capture test comes first); single-frame proposals on partial views are off by 1-4 cm. "
        "Chosen over 3 and 4 cm by the calibration (L1 65 / 67.5 / 70 %)"
    ),
    "grasp_width_sigma_m": (
        "2 mm instead of 6: with the X5's 88 mm stroke an orange (76 mm) leaves 12 mm and a mug "
        "6 mm; success now falls only below ~4 mm of clearance"
    ),
    "grasp_success_max": (
        "1.0 instead of 0.97: no unexplained failure on top of the geometric model; every miss "
        "has a cause in the executed pose"
    ),
    "detect_recall_max": (
        "1.0 instead of 0.97: a fully visible object in range is always detected; occlusion, "
        "range and pixel count still lower the recall"
    ),
    "confusion": (
        "none instead of DEFAULT_CONFUSIONS: with look-alike confusions on, OK-Robot* measured "
        "60 / 57.5 / 20 % (L1 20 pp below the band); the confusion model stays available "
        "(SimSettings.confusion) and tested, but the protocol runs without it"
    ),
    "slip_rate_per_s": (
        "0.001 /s instead of 0.004: a held item slips about once in 17 minutes of carrying "
        "instead of once in 4 (a firm two-finger grip on a rigid object); at 0.004 /s OK-Robot* "
        "lost 3 of 20 Level-1 items in transport"
    ),
    "displace_prob": (
        "0.9 instead of 0.6 (Level 3 only): nearly every Level-3 episode moves the object after "
        "the robot arrives; with reachable displacements OK-Robot* re-segments the moved object "
        "and often still grasps it, and measured 41 % at Level 3 with 0.6 (80 trials)"
    ),
    "knock_prob": (
        "0.7 instead of 0.3 (Level 3 only): the object is knocked from the gripper in transport "
        "in most Level-3 episodes; with 0.9 / 0.3 OK-Robot* measured 41 %, with 0.9 / 0.5 35 %, "
        "with 0.9 / 0.7 23.75 % at Level 3 (80 trials each; paper 25 %)"
    ),
}
"""Why each override has its value."""

_NOISE_OFF = {
    "arm_joint_noise_rad": 0.0,
    "base_speed_noise_frac": 0.0,
    "base_speed_noise_mps": 0.0,
    "base_yaw_rate_noise_rps": 0.0,
    "depth_dropout_prob": 0.0,
    "localization_noise_m": 0.0,
    "localization_noise_rad": 0.0,
}

_LENIENT = {
    **_NOISE_OFF,
    "confusion": [],
    "detect_recall_max": 1.0,
    "grasp_centring_sigma_m": 0.03,
    "grasp_success_max": 1.0,
    "grasp_tilt_tolerance_deg": 45.0,
    "slip_rate_per_s": 0.0,
}

_LENIENT_GRASP = {
    "grasp_centring_sigma_m": 0.03,
    "grasp_tilt_tolerance_deg": 45.0,
    "grasp_width_sigma_m": 0.003,
}

_CLEAN = {
    **_LENIENT_GRASP,
    "confusion": [],
    "detect_recall_max": 1.0,
    "grasp_success_max": 1.0,
    "slip_rate_per_s": 0.001,
}

_SESSION4 = {
    **_CLEAN,
    "grasp_centring_sigma_m": 0.05,
    "grasp_width_sigma_m": 0.002,
}

CALIBRATION_LOG: dict[str, Any] = {
    "method": "okrobot",
    "script": "benchmarks/calibrate_okrobot.py --trials 40 --seed 1000|2000 --workers 2 --candidate ...",
    "trials_per_level": 80,
    "base_seeds": [1000, 2000],
    "target_sr_percent": {"1": 80.0, "2": 55.0, "3": 25.0},
    "tolerance_pp": 10.0,
    "sessions": [
        {
            "measured_at_commits": ["c9b8530", "4bd1290"],
            "baseline": "own grasp and place execution",
            "trials_per_level": 10,
            "candidates": [
                {"overrides": {}, "okrobot_sr_percent": {"1": 0.0, "2": 0.0, "3": 0.0}},
                {"overrides": _LENIENT, "okrobot_sr_percent": {"1": 0.0, "2": 0.0, "3": 0.0}},
            ],
            "chosen": {},
        },
        {
            "measured_at_commits": ["6c23f55+working tree (session 2)"],
            "baseline": "OK-Robot's rules on the shared execution and navigation stack",
            "trials_per_level": 10,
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
        {
            "measured_at_commits": ["126983f"],
            "baseline": "OK-Robot*, both objects localised before the pick, raised look poses",
            "trials_per_level": 40,
            "candidates": [
                {
                    "overrides": _LENIENT_GRASP,
                    "trials_per_level": 20,
                    "okrobot_sr_percent": {"1": 40.0, "2": 50.0, "3": 10.0},
                },
                {
                    "overrides": {**_LENIENT_GRASP, "slip_rate_per_s": 0.001},
                    "trials_per_level": 20,
                    "okrobot_sr_percent": {"1": 50.0, "2": 55.0, "3": 10.0},
                },
                {
                    "overrides": _CLEAN,
                    "okrobot_sr_percent": {"1": 65.0, "2": 50.0, "3": 25.0},
                },
                {
                    "overrides": {**_CLEAN, **_NOISE_OFF},
                    "okrobot_sr_percent": {"1": 65.0, "2": 50.0, "3": 17.5},
                },
                {
                    "overrides": {
                        **_CLEAN,
                        "grasp_centring_sigma_m": 0.04,
                        "grasp_width_sigma_m": 0.002,
                    },
                    "okrobot_sr_percent": {"1": 67.5, "2": 50.0, "3": 25.0},
                },
                {
                    "overrides": {**_SESSION4, "confusion": "DEFAULT_CONFUSIONS"},
                    "okrobot_sr_percent": {"1": 60.0, "2": 57.5, "3": 20.0},
                },
                {"overrides": _SESSION4, "okrobot_sr_percent": {"1": 70.0, "2": 50.0, "3": 25.0}},
            ],
            "chosen": _SESSION4,
        },
        {
            "measured_at_commits": ["a169018"],
            "baseline": "confirmation: shared raised look poses, displacements at most 0.15 m deep",
            "trials_per_level": 40,
            "candidates": [
                {"overrides": _SESSION4, "okrobot_sr_percent": {"1": 70.0, "2": 50.0, "3": 22.5}},
            ],
            "chosen": _SESSION4,
            "evaluation_seeds_okrobot_sr_percent": {"1": 45.0, "2": 55.0, "3": 15.0},
            "other_seed_sets_level1_okrobot_sr_percent": {"2000": 55.0, "3000": 57.5},
            "evaluation_seeds_note": (
                "the evaluation's own seeds (base seed 0, 20 trials per level) put Level 1 35 pp "
                "below the paper, and two more seed sets of 40 Level-1 trials (base seeds 2000, "
                "3000) gave 55 and 57.5 %: over the 140 Level-1 trials measured with these "
                "settings OK-Robot* succeeds in 58.6 %, so the calibration seeds' 70 % was a "
                "favourable draw. Its Level-1 failures are mostly its place rule (drops on the "
                "rim of a bowl seen from the side, place points above a floor receptacle out of "
                "the arm's reach from its >= 0.4 m endpoint) and single grasp attempts"
            ),
        },
        {
            "measured_at_commits": ["74b98b6 + the baseline changes of this commit"],
            "baseline": (
                "OK-Robot* with a memory that outlives expired tracks and its place point from "
                "the receptacle as last seen with the hand empty"
            ),
            "trials_per_level": 80,
            "base_seeds": [1000, 2000],
            "candidates": [
                {
                    "overrides": _SESSION4,
                    "okrobot_sr_percent_by_seed": {
                        "1000": {"1": 75.0, "2": 47.5, "3": 37.5},
                        "2000": {"1": 77.5, "2": 52.5, "3": 47.5},
                    },
                    "okrobot_sr_percent": {"1": 76.25, "2": 50.0, "3": 42.5},
                },
                {
                    "overrides": {**_SESSION4, "displace_prob": 0.9},
                    "okrobot_sr_percent": {"3": 41.25},
                },
                {
                    "overrides": {**_SESSION4, "displace_prob": 0.9, "knock_prob": 0.5},
                    "okrobot_sr_percent": {"3": 35.0},
                },
                {
                    "overrides": {
                        **_SESSION4,
                        "displace_prob": 1.0,
                        "knock_prob": 0.7,
                        "occlude_prob": 0.7,
                    },
                    "okrobot_sr_percent": {"3": 22.5},
                },
                {
                    "overrides": CALIBRATION,
                    "okrobot_sr_percent_by_seed": {
                        "1000": {"3": 25.0},
                        "2000": {"3": 22.5},
                    },
                    "okrobot_sr_percent": {"1": 76.25, "2": 50.0, "3": 23.75},
                },
            ],
            "chosen": CALIBRATION,
        },
    ],
    "chosen": CALIBRATION,
    "within_band": True,
    "verdict": (
        "within the band on the calibration seeds (base seeds 1000 and 2000, 80 trials per "
        "level, about +-10 pp each): 76.25 / 50 / 23.75 %"
    ),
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
