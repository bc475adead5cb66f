"""Calibrate the simulator's difficulty on the OK-Robot* baseline only (issue 7, "Calibration").

Runs OK-Robot* (never ANCHOR) for each candidate set of SimSettings overrides and prints its
success rate per level next to the paper's 80 / 55 / 25 %. The chosen overrides are then frozen
in ``anchor.evaluation.calibration.CALIBRATION`` with this script's output in
``CALIBRATION_LOG``. Calibration uses a base seed different from the evaluation's (default 1000
vs 0), so the evaluation's episodes are not the ones the settings were fitted on.

Usage::

    python benchmarks/calibrate_okrobot.py --trials 20 --workers 2 \
        --candidate '{}' --candidate '{"grasp_centring_sigma_m": 0.01}'
    python benchmarks/calibrate_okrobot.py --current   # the frozen calibration
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

from anchor.evaluation.calibration import CALIBRATION
from anchor.evaluation.executors import make_executor
from anchor.evaluation.methods import run_trial
from anchor.evaluation.protocol import PAPER, Method, trial_specs
from anchor.evaluation.report import failure_reasons
from anchor.evaluation.trial import TrialJob
from anchor.sim.settings import SimSettings


def settings_map(overrides: dict[str, object]) -> dict[str, object]:
    data = dataclasses.asdict(dataclasses.replace(SimSettings(), **overrides))
    return dict(json.loads(json.dumps(data)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--levels", default="1,2,3")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--candidate", action="append", default=[], help="JSON overrides")
    parser.add_argument("--current", action="store_true", help="evaluate CALIBRATION")
    args = parser.parse_args()
    candidates = [json.loads(c) for c in args.candidate]
    if args.current or not candidates:
        candidates.insert(0, dict(CALIBRATION))
    levels = tuple(int(v) for v in args.levels.split(","))
    specs = trial_specs([Method.OKROBOT], levels, args.trials, args.seed)
    paper = PAPER["table2_sr_by_level"]["okrobot"]
    executor = make_executor("local", args.workers)
    for overrides in candidates:
        start = time.perf_counter()
        jobs = [TrialJob(s, settings_map(overrides)) for s in specs]
        outcomes = executor.map(run_trial, jobs)
        wall = time.perf_counter() - start
        cells = []
        for level in levels:
            mine = [o for o in outcomes if o.spec.level == level]
            rate = 100.0 * sum(o.success for o in mine) / len(mine)
            cells.append(f"L{level} {rate:5.1f}% (paper {paper[str(level)]}%)")
        print(json.dumps(overrides, sort_keys=True))
        print("   ", " | ".join(cells), f"| {wall:.0f} s")
        reasons: dict[str, int] = {}
        for o in outcomes:
            r = failure_reasons(o)
            if r is not None:
                key = f"L{o.spec.level} {r}"
                reasons[key] = reasons.get(key, 0) + 1
        for key, n in sorted(reasons.items()):
            print(f"      {key}: {n}")


if __name__ == "__main__":
    main()
