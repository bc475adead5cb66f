"""Fast paths that must give exactly what the plain formulations give (perf rewrites)."""

import numpy as np
import pytest

from anchor.geometry import Pose3
from anchor.primitives import PrimitiveConfig
from anchor.primitives.grasp import hand_boxes, hand_clear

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
