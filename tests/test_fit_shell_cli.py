"""``anchor fit-shell``: options, output JSON, errors."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from anchor.reachability import command
from anchor.reachability.shell import DualEllipsoidShell
from anchor.robots.go2_arx import model as go2


def test_parser_options() -> None:
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(["--robot", "go2_arx", "--out", "x.json", "--seed", "3"])
    assert args.robot == "go2_arx" and args.seed == 3 and args.preset == "coarse"
    assert args.mu_threshold == command.DEFAULT_MU_THRESHOLD
    with pytest.raises(SystemExit):
        parser.parse_args(["--robot", "go2_arx", "--urdf", "a.urdf", "--out", "x.json"])
    with pytest.raises(SystemExit):
        parser.parse_args(["--robot", "go2_arx"])  # --out is required


def test_fit_shell_go2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "shell.json"
    samples = tmp_path / "s.npz"
    argv = ["--robot", "go2_arx", "--out", str(out), "--resolution", "0.15", "--no-progress"]
    assert (
        command.main([*argv, "--samples-out", str(samples), "--plot", str(tmp_path / "f.png")]) == 0
    )
    shell = DualEllipsoidShell.from_json(out)
    assert shell.robot == "go2_arx" and shell.arm_base_frame == "arm_base"
    assert shell.mu_threshold == command.DEFAULT_MU_THRESHOLD
    for key in ("precision", "recall", "f1", "iou", "n_samples"):
        assert key in shell.fit
    assert shell.sampling["resolution_m"] == 0.15
    assert "P=" in capsys.readouterr().out
    assert (tmp_path / "f.png").stat().st_size > 0
    # Refitting the saved samples gives the identical shell (deterministic per seed).
    again = tmp_path / "again.json"
    argv2 = ["--robot", "go2_arx", "--out", str(again), "--samples-in", str(samples)]
    assert command.main([*argv2, "--resolution", "0.15"]) == 0
    a = json.loads(out.read_text())
    b = json.loads(again.read_text())
    assert a["outer"] == b["outer"] and a["inner"] == b["inner"]


def test_fit_shell_any_urdf(tmp_path: Path) -> None:
    out = tmp_path / "shell.json"
    argv = ["--urdf", str(go2.URDF_PATH), "--base-frame", "arm_base", "--ee-frame", "ee"]
    argv += ["--out", str(out), "--resolution", "0.15", "--no-progress", "--mu-threshold", "0.2"]
    assert command.main(argv) == 0
    shell = DualEllipsoidShell.from_json(out)
    assert shell.robot == "go2_arx" and shell.mu_threshold == 0.2
    # The fitted region lies in front of and above the mount, within the arm's reach.
    assert shell.max_reach < 1.2
    assert np.linalg.norm(shell.outer.center) < 0.6


def test_errors_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = str(tmp_path / "s.json")
    assert command.main(["--urdf", str(go2.URDF_PATH), "--out", out]) == 2
    assert "--base-frame" in capsys.readouterr().err
    assert command.main(["--robot", "go2_arx", "--out", out, "--mu-threshold", "1.5"]) == 2
    assert command.main(["--robot", "go2_arx", "--out", out, "--resolution", "-1"]) == 2
    missing = str(tmp_path / "missing.npz")
    assert command.main(["--robot", "go2_arx", "--out", out, "--samples-in", missing]) == 2
    assert not (tmp_path / "s.json").exists()


def test_dispatch_through_the_anchor_cli(tmp_path: Path) -> None:
    from anchor import cli

    cli.build_parser()  # every subcommand's module imports
    out = str(tmp_path / "s.json")
    assert cli.main(["fit-shell", "--robot", "go2_arx", "--out", out, "--mu-threshold", "2"]) == 2
