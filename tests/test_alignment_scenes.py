"""The benchmark's alignment scene families: deterministic per seed, on the shipped robot."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from alignment_scenes import FAMILIES, ROBOT_FAMILIES, make_scene


@pytest.mark.parametrize("family", FAMILIES)
def test_scene_families_are_deterministic_per_seed(family):
    a, b = make_scene(1003, 2000, family), make_scene(1003, 2000, family)
    np.testing.assert_array_equal(a.cloud, b.cloud)
    np.testing.assert_array_equal(a.target, b.target)
    np.testing.assert_array_equal(a.approach, b.approach)
    np.testing.assert_array_equal(a.target_points, b.target_points)
    assert a.start == b.start and a.yaw == b.yaw
    assert all(
        np.array_equal(p, q) and np.array_equal(r, s)
        for (p, r), (q, s) in zip(a.boxes, b.boxes, strict=True)
    )
    other = make_scene(1004, 2000, family)
    assert not np.array_equal(a.cloud, other.cloud)
    assert a.cloud.shape == (2000, 3) and np.isfinite(a.cloud).all()


@pytest.mark.parametrize("family", ROBOT_FAMILIES)
def test_robot_families_put_the_target_on_its_support_at_household_heights(family):
    for seed in range(1000, 1010):
        sc = make_scene(seed, 2000, family)
        lo, hi = sc.boxes[-1]  # the target object, scene frame
        assert np.allclose((lo + hi) / 2.0, np.linalg.inv(_rz(sc.yaw)) @ sc.target)
        assert 0.30 <= lo[2] <= 0.72 + 1e-9
        support = [b for b in sc.boxes[:-1] if abs(b[1][2] - lo[2]) < 1e-9]
        assert support, "the object rests on a box top"
        s_lo, s_hi = support[0]
        assert np.all(lo[:2] >= s_lo[:2] - 1e-9) and np.all(hi[:2] <= s_hi[:2] + 1e-9)


def test_families_differ_for_the_same_seed():
    clouds = [make_scene(1000, 500, f).cloud for f in FAMILIES]
    for i in range(len(clouds)):
        for j in range(i + 1, len(clouds)):
            assert not np.array_equal(clouds[i], clouds[j])


def _rz(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
