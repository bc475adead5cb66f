"""Fast paths that must give exactly what the plain formulations give (perf rewrites)."""

import numpy as np
import pytest

from anchor.geometry import Pose3
from anchor.primitives import PrimitiveConfig
from anchor.primitives.grasp import gripper_path_clear, hand_boxes, hand_clear

CFG = PrimitiveConfig()


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0.0:
        q[:, 0] = -q[:, 0]
    return q


def _hand_clear_plain(T, opening, obstacles, support_z, config):
    """hand_clear as first written: every point against every grown box."""
    boxes = hand_boxes(opening, config, config.pregrasp_offset_m)
    lo, hi = boxes[:, 0], boxes[:, 1]
    bits = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
    corners = (lo[:, None, :] + bits[None] * (hi - lo)[:, None, :]).reshape(-1, 3)
    if float(T.apply(corners)[:, 2].min()) < support_z + config.support_clearance_m:
        return False
    obs = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)
    if obs.shape[0] == 0:
        return True
    local = (obs - T.translation) @ T.rotation
    g = config.hand_clearance_m
    inside = np.any(
        np.all((local[:, None, :] >= lo[None] - g) & (local[:, None, :] <= hi[None] + g), axis=2),
        axis=1,
    )
    return int(np.count_nonzero(inside)) <= config.max_obstacle_points


@pytest.mark.parametrize("seed", range(40))
def test_hand_clear_matches_the_plain_test(seed: int) -> None:
    rng = np.random.default_rng(seed)
    T = Pose3(_random_rotation(rng), rng.uniform(-0.2, 0.2, 3))
    n = int(rng.integers(0, 400))
    # points around the hand (a few inside, many near the faces) plus far clutter
    local = rng.uniform(-0.3, 0.2, (n, 3)) * rng.uniform(0.2, 1.0)
    obstacles = T.apply(local) if n else np.zeros((0, 3))
    opening = float(rng.uniform(0.02, 0.088))
    for support_z in (-1.0, float(rng.uniform(-0.3, 0.1))):
        want = _hand_clear_plain(T, opening, obstacles, support_z, CFG)
        assert hand_clear(T, opening, obstacles, support_z, CFG) is want


def _gripper_path_clear_plain(T, obstacles, radius_m, length_m, max_points):
    """gripper_path_clear as first written: the distance of every point to the segment."""
    if obstacles.shape[0] == 0:
        return True
    a = T.rotation[:, 0]
    start = T.translation - 0.02 * a
    s = np.clip((obstacles - start) @ (-a), 0.0, length_m)
    d = np.linalg.norm(obstacles - (start - np.outer(s, a)), axis=1)
    return int(np.count_nonzero(d <= radius_m)) <= max_points


@pytest.mark.parametrize("seed", range(40))
def test_gripper_path_clear_matches_the_plain_test(seed: int) -> None:
    rng = np.random.default_rng(seed)
    T = Pose3(_random_rotation(rng), rng.uniform(-0.5, 0.5, 3))
    n = int(rng.integers(0, 600))
    pts = T.translation + rng.uniform(-0.4, 0.4, (n, 3)) * rng.uniform(0.1, 1.0)
    radius, length = float(rng.uniform(0.0, 0.08)), float(rng.uniform(0.0, 0.3))
    # some points exactly on the capsule's surface at its radius
    a = T.rotation[:, 0]
    ring = T.translation - (0.02 + length / 2) * a + radius * T.rotation[:, 1]
    pts = np.vstack([pts, np.repeat(ring[None], 3, axis=0)]) if n else np.zeros((0, 3))
    for max_points in (0, 3, 10):
        want = _gripper_path_clear_plain(T, pts, radius, length, max_points)
        assert gripper_path_clear(T, pts, radius, length, max_points) is want
