r"""``anchor fit-shell``: sample mu(p) (Eq. 3) for an arm and fit its dual-ellipsoid shell (Eq. 4-6).

Examples::

    # the shipped Go2/ARX shell (5 cm grid, 60 orientations; a few minutes on 2 cores)
    anchor fit-shell --robot go2_arx --preset fine --workers 2 \\
        --out src/anchor/robots/go2_arx/shell.json --plot shell.png

    # any URDF (package:// meshes are found next to the URDF, on ROS_PACKAGE_PATH, ...)
    anchor fit-shell --urdf panda.urdf --base-frame panda_link0 --ee-frame panda_hand \\
        --ee-rotation +z --srdf panda.srdf --out panda_shell.json --resolution 0.08
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from anchor.errors import AnchorValueError

__all__ = ["DEFAULT_MU_THRESHOLD", "add_arguments", "main", "run"]

DEFAULT_MU_THRESHOLD = 0.3
"""Default mu_th of Eq. (4): a position counts as operable when at least 30 % of the sampled
grasp orientations have a collision-free IK solution."""

_ROBOTS = ("go2_arx",)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the ``fit-shell`` options on ``parser``."""
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--robot", choices=_ROBOTS, help="a built-in reference robot")
    src.add_argument(
        "--urdf", type=Path, help="URDF file of any arm (with --base-frame/--ee-frame)"
    )
    parser.add_argument("--base-frame", help="arm mounting frame (with --urdf)")
    parser.add_argument("--ee-frame", help="TCP frame, +x = approach (with --urdf)")
    parser.add_argument(
        "--ground-z", type=float, default=None, help="ground height in the base frame [m] (--urdf)"
    )
    parser.add_argument(
        "--package-dir",
        action="append",
        default=[],
        help="directory holding the packages of package:// meshes (searched first; then the "
        "URDF's ancestors, ROS_PACKAGE_PATH, AMENT_PREFIX_PATH, installed description wheels)",
    )
    parser.add_argument(
        "--srdf", type=Path, default=None, help="SRDF whose disable_collisions pairs are skipped"
    )
    parser.add_argument(
        "--ee-rotation",
        default=None,
        help="approach axis of --ee-frame (+x default; +z for ROS-Industrial tool0) or 'r,p,y' [rad]",
    )
    parser.add_argument("--out", type=Path, required=True, help="shell JSON to write")
    parser.add_argument("--plot", type=Path, default=None, help="also write Fig. 4 (PNG/PDF)")
    parser.add_argument("--samples-out", type=Path, default=None, help="save mu(p) samples (.npz)")
    parser.add_argument(
        "--samples-in", type=Path, default=None, help="fit saved samples instead of sampling"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of sampling and fit (0)")
    parser.add_argument(
        "--preset", choices=("coarse", "fine"), default="coarse", help="sampling preset (coarse)"
    )
    parser.add_argument(
        "--resolution", type=float, default=None, help="grid spacing [m] (overrides the preset)"
    )
    parser.add_argument(
        "--mu-threshold",
        type=float,
        default=DEFAULT_MU_THRESHOLD,
        help=f"mu_th of Eq. 4 ({DEFAULT_MU_THRESHOLD})",
    )
    parser.add_argument(
        "--precision-weight", type=float, default=None, help="fit weight on precision in (0, 1)"
    )
    parser.add_argument("--workers", type=int, default=1, help="worker processes (1)")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def run(args: argparse.Namespace) -> int:
    """Execute ``anchor fit-shell``; returns the exit code (0 on success).

    Raises:
        AnchorValueError: Inconsistent options (e.g. ``--urdf`` without frames, a bad
            threshold or resolution).
    """
    from anchor.reachability.fit import fit_shell
    from anchor.reachability.kinematics import ArmModel
    from anchor.reachability.sampling import (
        ManipulabilitySamples,
        SamplingConfig,
        sample_manipulability,
    )

    if not (math.isfinite(args.mu_threshold) and 0.0 < args.mu_threshold <= 1.0):
        raise AnchorValueError(f"--mu-threshold must be in (0, 1], got {args.mu_threshold}")
    if args.robot == "go2_arx":
        from anchor.robots.go2_arx.model import arm_model

        arm = arm_model()
        robot = "go2_arx"
    else:
        if not args.base_frame or not args.ee_frame:
            raise AnchorValueError("--urdf needs --base-frame and --ee-frame")
        arm = ArmModel.from_urdf(
            args.urdf,
            args.base_frame,
            args.ee_frame,
            ground_z=args.ground_z,
            package_dirs=args.package_dir,
            srdf=args.srdf,
            ee_rotation=args.ee_rotation,
        )
        robot = Path(args.urdf).stem
    config = SamplingConfig.fine() if args.preset == "fine" else SamplingConfig.coarse()
    if args.resolution is not None:
        if not (math.isfinite(args.resolution) and args.resolution > 0.0):
            raise AnchorValueError(f"--resolution must be > 0 [m], got {args.resolution}")
        config = dataclasses.replace(config, resolution_m=float(args.resolution))
    if args.samples_in is not None:
        samples = ManipulabilitySamples.load(args.samples_in)
    else:
        samples = sample_manipulability(
            arm, config, seed=args.seed, workers=args.workers, progress=not args.no_progress
        )
    if args.samples_out is not None:
        samples.save(args.samples_out)
    sampling = {
        **samples.config.to_dict(),
        "n_positions": len(samples),
        "n_orientations": samples.n_trials,
        "seed": samples.seed,
        "wall_time_s": round(samples.wall_time_s, 3),
        "command": _command_line(args, robot, samples.config, samples.seed),
    }
    from anchor.reachability.fit import DEFAULT_PRECISION_WEIGHT

    weight = DEFAULT_PRECISION_WEIGHT if args.precision_weight is None else args.precision_weight
    result = fit_shell(
        samples.positions,
        samples.mu,
        args.mu_threshold,
        seed=args.seed,
        robot=robot,
        arm_base_frame=arm.base_frame,
        ee_frame=arm.ee_frame,
        sampling=sampling,
        precision_weight=float(weight),
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    result.shell.to_json(args.out)
    m, s = result.metrics, result.single_metrics
    print(
        f"{robot}: {len(samples)} positions x {samples.n_trials} orientations sampled in "
        f"{samples.wall_time_s:.1f} s; {int((samples.mu >= args.mu_threshold).sum())} with "
        f"mu >= {args.mu_threshold}"
    )
    print(
        f"dual shell  P={m.precision:.3f} R={m.recall:.3f} F1={m.f1:.3f} IoU={m.iou:.3f}; "
        f"single P={s.precision:.3f} R={s.recall:.3f} F1={s.f1:.3f} IoU={s.iou:.3f}; "
        f"fit {result.fit_time_s:.1f} s -> {args.out}"
    )
    if args.plot is not None:
        from anchor.reachability.plot import plot_shell

        plot_shell(samples.positions, samples.mu, result.shell, path=args.plot)
        print(f"plot -> {args.plot}")
    return 0


def _command_line(args: argparse.Namespace, robot: str, config: object, seed: int) -> str:
    """The ``anchor fit-shell`` command that reproduces these samples and this fit."""
    from anchor.reachability.sampling import SamplingConfig

    src = (
        f"--robot {robot}"
        if args.robot
        else (f"--urdf {args.urdf} --base-frame {args.base_frame} --ee-frame {args.ee_frame}")
    )
    if not args.robot and getattr(args, "srdf", None) is not None:
        src += f" --srdf {args.srdf}"
    if not args.robot and getattr(args, "ee_rotation", None) is not None:
        src += f" --ee-rotation {args.ee_rotation}"
    if config == SamplingConfig.fine():
        preset = "--preset fine"
    elif config == SamplingConfig.coarse():
        preset = "--preset coarse"
    else:
        res = getattr(config, "resolution_m", None)
        preset = f"--preset coarse --resolution {res} (custom orientation set)"
    line = f"anchor fit-shell {src} {preset} --seed {seed} --mu-threshold {args.mu_threshold}"
    if args.precision_weight is not None:
        line += f" --precision-weight {args.precision_weight}"
    return line


def main(argv: Sequence[str] | None = None) -> int:
    """Stand-alone entry point, ``python -m anchor.reachability.command`` (same as the CLI)."""
    from anchor.errors import AnchorError

    parser = argparse.ArgumentParser(prog="anchor fit-shell", description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except AnchorError as exc:
        print(f"anchor fit-shell: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
