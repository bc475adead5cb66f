import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from anchor.errors import AnchorValueError
from anchor.geometry import Pose2
from anchor.testing import (
    Hang,
    ScriptedLanguageModel,
    ScriptedScene,
    run_conformance,
)
from anchor.testing.conformance import load_factory
from anchor.types import Detection, MotionResult, MotionStatus, Observation


def test_scripted_robot_conforms():
    s = ScriptedScene()
    s.add_object("orange", "orange", (0.8, 0.0, 0.45), (0.07, 0.07, 0.07))
    report = run_conformance(s.robot(), language_model=ScriptedLanguageModel([], "ok"))
    assert report.passed, report.summary()
    assert all(c.passed for c in report.checks)


class LyingPerception(ScriptedScene().perception.__class__):
    def observe(self, queries):
        obs = super().observe(queries)
        pts = np.array([[1.0, 0.0, 0.5]])
        return Observation(obs.timestamp, obs.camera_pose, (Detection("cat", 0.9, pts),))


def test_broken_adapters_are_reported_not_raised():
    s = ScriptedScene()
    hang = Hang(30.0)
    s.base.navigate.extend([hang])
    s.arm.move.extend([RuntimeError("driver crashed")])

    class NoEmpty(type(s.grasps)):
        def propose(self, points_world, colors=None):
            if len(points_world) == 0:
                raise ValueError("empty cloud")
            return super().propose(points_world, colors)

    class Teleport(type(s.base)):
        def navigate_to(self, goal, *, via=(), timeout_s=60.0):
            self.scene.base_pose = Pose2(goal.x + 1.0, goal.y, goal.theta)
            return MotionResult(MotionStatus.SUCCEEDED)

    report = run_conformance(
        {"base": Teleport(s), "arm": s.arm, "perception": LyingPerception(s), "grasps": NoEmpty(s)},
        timeout_s=0.5,
    )
    failed = {c.name for c in report.failures}
    assert {
        "base.navigate_to_current_pose",
        "arm.unreachable_is_a_status",
        "perception.labels_subset",
        "perception.unknown_phrase",
        "grasps.empty_cloud",
    } <= failed
    assert report.check("model.fields").passed is None  # skipped, no model given
    assert not report.passed

    # the queued hang is still there: a hanging navigate_to fails its check by timeout
    report = run_conformance({"base": s.base}, timeout_s=0.3)
    hang.release()
    assert report.check("base.pose").passed
    nav = report.check("base.navigate_to_current_pose")
    assert nav.passed is False and "did not return within" in nav.message


def test_wrong_types_and_keys():
    assert not run_conformance({"arm": object()}).passed
    assert not run_conformance({"wheels": object()}).passed


def test_load_factory_errors():
    with pytest.raises(AnchorValueError):
        load_factory("no colon")
    with pytest.raises(AnchorValueError):
        load_factory("anchor_missing_module_xyz:f")
    with pytest.raises(AnchorValueError):
        load_factory("anchor.testing:not_there")


def test_pytest_pyargs_runs_against_a_user_factory(tmp_path):
    (tmp_path / "my_adapters.py").write_text(
        textwrap.dedent(
            """
            from anchor.testing import ScriptedScene

            def make_robot():
                s = ScriptedScene()
                s.arm.move.extend([RuntimeError("boom")])
                return s.robot()
            """
        )
    )
    env = dict(
        os.environ, PYTHONPATH=str(tmp_path), ANCHOR_CONFORMANCE_FACTORY="my_adapters:make_robot"
    )
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "--pyargs",
            "anchor.testing.conformance",
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out
    assert "1 failed" in out and "arm.unreachable_is_a_status" in out


def test_simulator_adapters_conform():
    sim = pytest.importorskip("anchor.sim")
    world = sim.HouseholdSim(sim.load_scenario("lab"), seed=0)
    report = run_conformance(world.robot(), queries=("apple", "bowl"))
    assert report.passed, report.summary()


def test_an_arm_stop_that_outlives_its_motion_fails_its_check():
    from anchor.types import MotionResult, MotionStatus

    s = ScriptedScene()

    class StickyStop(type(s.arm)):
        halted = False

        def stop(self):
            self.halted = True  # never cleared: every later motion is aborted

        def home(self, *, timeout_s=10.0):
            if self.halted:
                return MotionResult(MotionStatus.ABORTED, "halted")
            return super().home(timeout_s=timeout_s)

    report = run_conformance({"arm": StickyStop(s)}, timeout_s=0.5)
    assert "arm.stop" in {c.name for c in report.failures}
    assert "arm.stop" not in {c.name for c in run_conformance({"arm": s.arm}).failures}
