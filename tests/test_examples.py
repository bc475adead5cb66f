"""Every example in examples/ runs with fast settings and gives the answer it documents."""

import importlib.util
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def load(name):
    path = EXAMPLES / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"example_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses need the module registered
    try:
        spec.loader.exec_module(module)
    finally:
        sys.modules.pop(spec.name, None)
    assert module.__doc__ and module.__doc__.startswith(f"Example {name[:2]}:")
    return module


def test_every_example_is_tested():
    tested = {"01_predicates", "02_plan_from_instruction", "04_base_alignment"}
    tested |= {"05_closed_loop_sim", "06_custom_robot_adapter"}
    assert {p.stem for p in EXAMPLES.glob("*.py")} == tested


def test_01_predicates(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    states = load("01_predicates").main(fast=True)
    assert not states["first frame"].holds("found", "orange")
    assert states["seen in 3 of 5 frames"].holds("found", "orange")
    near = states["0.5 m behind the orange"]
    assert near.holds("aligned", "robot", "orange") and near.holds("near", "robot", "orange")
    assert states["grasped and lifted"].holds("holding", "robot", "orange")
    assert not states["carried over the bowl"].holds("in", "orange", "bowl")
    released = states["released into the bowl"]
    assert released.holds("in", "orange", "bowl") and released.holds("handempty", "robot")
    assert "phi_xy" in capsys.readouterr().out


def test_02_plan_from_instruction(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    executed = load("02_plan_from_instruction").main(fast=True)
    names = [a.name for a in executed]
    # two items found, aligned, grasped and placed; the bowl found once
    assert names.count("grasp") == 2 and names.count("place") == 2
    assert names.count("obj_find") == 3
    out = capsys.readouterr().out
    assert "goal holds" in out and "(:init" in out and "white bowl" in out


def test_04_base_alignment(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = load("04_base_alignment").main(fast=True, output=tmp_path / "landscape.png")
    assert result.feasible and result.footprint_hits == 0 and result.target_d_out <= 1.0
    png = (tmp_path / "landscape.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 10_000


def test_05_closed_loop_sim(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    result = load("05_closed_loop_sim").main(fast=True, trace_path=tmp_path / "trace.jsonl")
    assert result.status.value != "error", result.reason
    assert 1 <= result.cycles <= 10 and result.trace[-1].kind == "end"
    # Level 1: the target is in the first camera frame (the container's search may still meet
    # the kinematic backend's random slip of a carried item)
    first_find = next(r for r in result.trace if r.action == "(obj_find orange)")
    assert first_find.outcome == "succeeded", first_find.note
    lines = (tmp_path / "trace.jsonl").read_text().splitlines()
    assert len(lines) == len(result.trace)
    assert "obj_find" in capsys.readouterr().out


def test_06_custom_robot_adapter(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    module = load("06_custom_robot_adapter")
    report = module.main(fast=True)
    assert report.passed
    ran = [c for c in report.checks if c.passed is not None]
    assert len(ran) >= 14  # every check except the language model's ran and passed


def test_06_adapter_breaks_are_caught(tmp_path):
    """The suite would notice if the example adapter broke a contract."""
    from anchor.geometry import Pose3
    from anchor.testing import run_conformance
    from anchor.types import MotionResult, MotionStatus

    module = load("06_custom_robot_adapter")
    robot = module.make_robot(workdir=tmp_path)
    robot.arm.move_to = lambda T, timeout_s=10.0: MotionResult(MotionStatus.SUCCEEDED)
    report = run_conformance(robot)
    assert [c.name for c in report.failures] == ["arm.unreachable_is_a_status"]
    assert robot.arm.home().ok and isinstance(robot.arm.T_armbase_ee, Pose3)
