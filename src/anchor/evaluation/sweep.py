"""``anchor bench sweep``: how each method's success rate depends on the simulator's assumptions.

The protocol's settings (:class:`anchor.sim.SimSettings` defaults) are chosen once from physics;
where a value is assumed rather than published, this study shows how much it matters instead of
tuning it. Each :class:`SweepAxis` varies one group of settings over a few values, the others at
their defaults, and runs every method on the same episodes at every value (a seed set's trial
grid, ``calibration`` by default): SR per method against each axis, with Wilson intervals, in
``sweep.json``, ``sweep.md`` and ``sweep.png``, and at each value the order of the methods by SR,
so a reader sees where the ordering holds and where it flips.

Axes (:data:`SWEEP_AXES`): the Level-3 disturbance rates (displacement and occlusion
probability together; Level 3 only), the detector's recall of a fully visible object, the scale
of the look-alike confusion rates and the depth camera's subpixel noise. An episode whose
settings equal the defaults is run once and shared by every axis.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from anchor.errors import AnchorValueError
from anchor.evaluation.protocol import LEVELS, Method, TrialSpec, protocol_settings, trial_specs
from anchor.evaluation.stats import wilson_interval
from anchor.evaluation.trial import TrialJob, TrialOutcome

__all__ = [
    "SWEEP_AXES",
    "SWEEP_FORMAT",
    "SweepAxis",
    "add_sweep_arguments",
    "run_sweep_command",
    "sweep_jobs",
    "sweep_results",
    "write_sweep",
]

SWEEP_FORMAT = "anchor.bench-sweep/1"
"""The ``format`` tag of ``sweep.json``."""


def _confusion_scaled(scale: float) -> dict[str, Any]:
    from anchor.sim.settings import DEFAULT_CONFUSIONS

    return {"confusion": [(a, b, min(1.0, p * scale)) for a, b, p in DEFAULT_CONFUSIONS]}


@dataclass(frozen=True)
class SweepAxis:
    """One group of settings varied together."""

    name: str
    """Axis id (``--axes`` value)."""
    label: str
    """Plot label with units."""
    values: tuple[float, ...]
    """The grid, including :attr:`default`."""
    default: float
    """The protocol's value."""
    levels: tuple[int, ...]
    """Levels the axis affects (others are not run for it)."""
    overrides: Callable[[float], dict[str, Any]]
    """Value -> :class:`anchor.sim.SimSettings` overrides."""


SWEEP_AXES: dict[str, SweepAxis] = {
    "disturbance": SweepAxis(
        "disturbance",
        "Level-3 displacement = occlusion probability",
        (0.25, 0.5, 1.0),
        0.5,
        (3,),
        lambda v: {"displace_prob": v, "occlude_prob": v},
    ),
    "recall": SweepAxis(
        "recall",
        "detector recall of a fully visible object",
        (0.7, 0.85, 0.97),
        0.97,
        LEVELS,
        lambda v: {"detect_recall_max": v},
    ),
    "confusion": SweepAxis(
        "confusion",
        "look-alike confusion rates (x DEFAULT_CONFUSIONS)",
        (0.0, 1.0, 2.0),
        1.0,
        LEVELS,
        _confusion_scaled,
    ),
    "depth_noise": SweepAxis(
        "depth_noise",
        "depth subpixel noise s [px] (D435i: 0.05-0.1)",
        (0.05, 0.08, 0.2),
        0.08,
        LEVELS,
        lambda v: {"depth_subpixel": v},
    ),
}
"""The sensitivity study's axes (defaults: the protocol's values)."""

DEFAULT_SWEEP_TRIALS = 15
"""Trials per grid point and method (spread evenly over the axis's levels)."""


def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """The sweep's own options (seed and executor options are added by the caller)."""
    parser.add_argument(
        "--trials",
        type=int,
        default=DEFAULT_SWEEP_TRIALS,
        help=f"trials per grid point and method, spread over the axis's levels "
        f"(default {DEFAULT_SWEEP_TRIALS})",
    )
    parser.add_argument(
        "--axes",
        nargs="+",
        default=list(SWEEP_AXES),
        metavar="AXIS",
        help=f"axes to sweep (default all): {', '.join(SWEEP_AXES)}",
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        default=[m.value for m in Method],
        metavar="METHOD",
        help=f"methods (default all): {', '.join(m.value for m in Method)}",
    )
    parser.add_argument("--out", type=Path, default=Path("bench-sweep"), help="output directory")


def _parse_axes(names: Sequence[str]) -> list[SweepAxis]:
    items = [n.strip() for name in names for n in name.split(",") if n.strip()]
    bad = [n for n in items if n not in SWEEP_AXES]
    if bad or not items:
        raise AnchorValueError(f"unknown sweep axis {bad or items}; choose from {list(SWEEP_AXES)}")
    return [SWEEP_AXES[n] for n in dict.fromkeys(items)]


def _key(spec: TrialSpec, settings: Mapping[str, Any]) -> str:
    return spec.key + "|" + json.dumps(settings, sort_keys=True)


def sweep_jobs(
    axes: Sequence[SweepAxis], methods: Sequence[Method], trials: int, base_seed: int
) -> tuple[list[TrialJob], list[tuple[str, float, int]]]:
    """The unique jobs of the sweep and, per job, every (axis, value, job index) it serves.

    Returns:
        ``(jobs, uses)``: ``uses`` has one ``(axis name, value, index into jobs)`` per grid
        cell and trial; an episode with the default settings is one job shared by every axis.

    Raises:
        AnchorValueError: ``trials`` smaller than an axis's number of levels.
    """
    jobs: list[TrialJob] = []
    index: dict[str, int] = {}
    uses: list[tuple[str, float, int]] = []
    for axis in axes:
        per_level = trials // len(axis.levels)
        if per_level < 1:
            raise AnchorValueError(
                f"--trials {trials} is fewer than the {len(axis.levels)} levels of axis "
                f"{axis.name!r}; use at least {len(axis.levels)}"
            )
        specs = trial_specs(methods, axis.levels, per_level, base_seed)
        for value in axis.values:
            same = math.isclose(value, axis.default)
            settings = protocol_settings(**({} if same else axis.overrides(value)))
            for spec in specs:
                key = _key(spec, settings)
                if key not in index:
                    index[key] = len(jobs)
                    jobs.append(TrialJob(spec, settings))
                uses.append((axis.name, value, index[key]))
    return jobs, uses


def sweep_results(
    axes: Sequence[SweepAxis],
    jobs: Sequence[TrialJob],
    uses: Sequence[tuple[str, float, int]],
    outcomes: Sequence[TrialOutcome],
) -> dict[str, Any]:
    """Per axis, value and method: SR with its Wilson interval; per value the methods' order."""
    out: dict[str, Any] = {}
    for axis in axes:
        cells: dict[str, dict[float, list[bool]]] = {}
        for name, value, i in uses:
            if name == axis.name:
                by_value = cells.setdefault(jobs[i].spec.method, {})
                by_value.setdefault(value, []).append(bool(outcomes[i].success))
        results = {
            method: [
                {"value": v, **wilson_interval(sum(s), len(s)).to_dict()}
                for v, s in sorted(by_value.items())
            ]
            for method, by_value in cells.items()
        }
        order = []
        for k, value in enumerate(axis.values):
            rates = {m: r[k]["rate"] for m, r in results.items()}
            ranked = sorted(rates, key=lambda m: -(rates[m] or 0.0))
            order.append({"value": value, "methods_by_sr": ranked})
        out[axis.name] = {
            "label": axis.label,
            "values": list(axis.values),
            "default": axis.default,
            "levels": list(axis.levels),
            "results": results,
            "order": order,
        }
    return out


def _ranking(axis: Mapping[str, Any], k: int) -> str:
    """``"ANCHOR > OK-Robot*"`` at grid value ``k`` (``=`` between equal rates)."""
    methods = axis["order"][k]["methods_by_sr"]
    text = Method(methods[0]).label
    for prev, m in itertools.pairwise(methods):
        same = axis["results"][prev][k]["rate"] == axis["results"][m][k]["rate"]
        text += (" = " if same else " > ") + Method(m).label
    return text


def render_sweep_markdown(sweep: Mapping[str, Any]) -> str:
    """``sweep.md``: one table per axis (SR per method and value, [95 % Wilson interval])."""
    lines = [
        "# Sensitivity of success rates to the simulator's assumptions",
        "",
        f"Seed set {sweep['seed_set']} (base seed {sweep['base_seed']}), "
        f"{sweep['trials']} trials per grid point and method; default values in bold. "
        "Every method runs the same episodes at every value.",
        "",
    ]
    for name, axis in sweep["axes"].items():
        methods = list(axis["results"])
        lines += [f"## {axis['label']} (`{name}`, levels {axis['levels']})", ""]
        head = "| Value | " + " | ".join(Method(m).label for m in methods) + " | Order by SR |"
        lines += [head, "|---" * (len(methods) + 2) + "|"]
        for k, value in enumerate(axis["values"]):
            shown = f"**{value:g}**" if math.isclose(value, axis["default"]) else f"{value:g}"
            cells = []
            for m in methods:
                e = axis["results"][m][k]
                lo, hi = e["ci"]
                cells.append(f"{100 * e['rate']:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]")
            ranked = _ranking(axis, k)
            lines.append(f"| {shown} | " + " | ".join(cells) + f" | {ranked} |")
        lines.append("")
    return "\n".join(lines)


def write_sweep_chart(sweep: Mapping[str, Any], path: Path) -> Path:
    """``sweep.png``: one panel per axis, SR per method against the value (95 % Wilson bars)."""
    from matplotlib.figure import Figure

    axes_data = list(sweep["axes"].items())
    fig = Figure(figsize=(4.2 * len(axes_data), 3.6))
    panels = fig.subplots(1, len(axes_data), squeeze=False)[0]
    for ax, (name, axis) in zip(panels, axes_data, strict=True):
        for method, entries in axis["results"].items():
            xs = [e["value"] for e in entries]
            ys = [100 * e["rate"] for e in entries]
            err = [
                [100 * (e["rate"] - e["ci"][0]) for e in entries],
                [100 * (e["ci"][1] - e["rate"]) for e in entries],
            ]
            ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label=Method(method).label)
        ax.axvline(axis["default"], color="0.6", linestyle=":", linewidth=1)
        ax.set_xlabel(axis["label"], fontsize=8)
        ax.set_ylim(-2, 102)
        ax.set_title(name, fontsize=9)
    panels[0].set_ylabel("success rate [%]")
    panels[-1].legend(fontsize=7, loc="lower right")
    fig.suptitle(
        f"SR against the simulator's assumptions (seed set {sweep['seed_set']}, "
        f"{sweep['trials']} trials per point; dotted: protocol value)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def write_sweep(sweep: Mapping[str, Any], out_dir: str | Path, *, chart: bool = True) -> Path:
    """Write ``sweep.json``, ``sweep.md`` and (optionally) ``sweep.png``; returns the JSON path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "sweep.json"
    path.write_text(json.dumps(sweep, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    (out / "sweep.md").write_text(render_sweep_markdown(sweep), encoding="utf-8")
    if chart:
        write_sweep_chart(sweep, out / "sweep.png")
    return path


def run_sweep_command(args: argparse.Namespace) -> int:
    """``anchor bench sweep``; returns the exit code."""
    from tqdm import tqdm

    from anchor.evaluation.command import run_info, seed_of, source_commit
    from anchor.evaluation.executors import make_executor
    from anchor.evaluation.methods import run_trial
    from anchor.evaluation.protocol import parse_methods

    if args.trials < 1:
        raise AnchorValueError(f"--trials must be >= 1, got {args.trials}")
    if args.workers is not None and args.workers < 1:
        raise AnchorValueError(f"--workers must be >= 1, got {args.workers}")
    axes = _parse_axes(args.axes)
    methods = parse_methods(args.methods)
    seed_set, base_seed = seed_of(args)
    jobs, uses = sweep_jobs(axes, methods, args.trials, base_seed)
    commit = source_commit()
    executor = make_executor(args.executor, args.workers)
    print(
        f"anchor bench sweep: {len(jobs)} episodes ({len(methods)} methods, axes "
        f"{[a.name for a in axes]}), seed set {seed_set} (base seed {base_seed})",
        file=sys.stderr,
    )
    start = time.perf_counter()
    with tqdm(total=len(jobs), unit="trial", disable=args.quiet, file=sys.stderr) as bar:
        outcomes = executor.map(run_trial, jobs, progress=bar.update)
    wall = time.perf_counter() - start
    sweep = {
        "format": SWEEP_FORMAT,
        "seed_set": seed_set,
        "base_seed": base_seed,
        "trials": args.trials,
        "methods": [m.value for m in methods],
        "axes": sweep_results(axes, jobs, uses, outcomes),
        "errors": sum(1 for o in outcomes if o.status == "error"),
        "run": run_info(executor.name, getattr(executor, "workers", None), wall, len(jobs), commit),
    }
    path = write_sweep(sweep, args.out)
    print(render_sweep_markdown(sweep))
    print(f"wall time {wall:.1f} s for {len(jobs)} episodes; sweep: {path}")
    return 1 if sweep["errors"] == len(outcomes) else 0
