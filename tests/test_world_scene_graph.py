import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.errors import AnchorValueError
from anchor.geometry import Box2
from anchor.world import SceneGraph, points_in_polygon


def _graph(p_d=0.8):
    g = SceneGraph(detection_probability=p_d, false_alarm_probability=0.01, outside_belief=0.3)
    g.add_room("kitchen", Box2([0, 0], [5, 4]))
    g.add_region("kitchen", "table", Box2([1, 1], [2, 2]), prior=0.5)
    g.add_region("kitchen", "counter", Box2([3, 0], [5, 1]), prior=0.2)
    g.add_region("kitchen", "floor", Box2([0, 0], [5, 4]), prior=0.1)
    return g


def test_region_at_prefers_smallest_and_outside_is_none():
    g = _graph()
    assert g.region_at([1.5, 1.5]) == "table"
    assert g.region_at([4.0, 0.5]) == "counter"
    assert g.region_at([0.5, 3.0]) == "floor"
    assert g.region_at([9.0, 9.0]) is None
    np.testing.assert_allclose(
        g.belief_at([[1.5, 1.5], [4, 0.5], [0.5, 3], [9, 9]], "mug"), [0.5, 0.2, 0.1, 0.3]
    )


def test_fully_viewed_region_without_target_loses_belief_hand_computed():
    g = _graph(p_d=0.8)
    viewed = np.array([[0.9, 0.9], [2.1, 0.9], [2.1, 2.1], [0.9, 2.1]])
    upd = g.observe("red mug", viewed_polygon_xy=viewed)
    # b' = b (1 - p_d) / (b (1 - p_d) + 1 - b) = 0.5 * 0.2 / (0.1 + 0.5)
    assert g.belief("table", "red mug") == pytest.approx(0.1 / 0.6)
    assert "counter" not in upd  # not viewed: unchanged
    assert g.belief("counter", "red mug") == pytest.approx(0.2)
    # the big floor region was viewed in part only: smaller drop
    f = 1.44 / 20.0
    expected = 0.1 * (1 - 0.8 * f) / (0.1 * (1 - 0.8 * f) + 0.9)
    assert g.belief("floor", "red mug") == pytest.approx(expected, abs=2e-3)
    # queries are independent and normalised
    assert g.belief("table", "orange") == pytest.approx(0.5)
    assert g.belief("table", "  Red   Mug ") == pytest.approx(0.1 / 0.6)


def test_seen_target_goes_to_near_one():
    g = _graph()
    g.observe("mug", viewed_polygon_xy=[[0, 0], [5, 0], [5, 4], [0, 4]], detections_xy=[[1.5, 1.2]])
    b = g.belief("table", "mug")
    assert b == pytest.approx(0.5 * 0.8 / (0.5 * 0.8 + 0.5 * 0.01))
    assert b > 0.98
    assert g.belief("counter", "mug") < 0.2


def test_viewed_points_mode_matches_area():
    g = _graph()
    xs, ys = np.meshgrid(np.arange(1.05, 1.5, 0.1), np.arange(1.05, 2.0, 0.1))
    pts = np.column_stack([xs.ravel(), ys.ravel()])  # covers half of the table
    frac = g.viewed_fraction(viewed_points_xy=pts, point_area_m2=0.01)
    assert frac["table"] == pytest.approx(0.5)
    assert frac["counter"] == 0.0
    with pytest.raises(AnchorValueError, match="point_area_m2"):
        g.viewed_fraction(viewed_points_xy=pts)


@settings(max_examples=40, deadline=None)
@given(
    prior=st.floats(0.01, 0.99),
    n=st.integers(1, 6),
)
def test_repeated_misses_decrease_monotonically(prior, n):
    g = SceneGraph()
    g.add_room("r")
    g.add_region("r", "a", Box2([0, 0], [1, 1]), prior=prior)
    prev = prior
    for _ in range(n):
        g.observe("x", viewed_polygon_xy=[[-1, -1], [2, -1], [2, 2], [-1, 2]])
        b = g.belief("a", "x")
        assert 0.0 <= b < prev
        prev = b


def test_bad_input_and_unknown_names():
    g = _graph()
    with pytest.raises(AnchorValueError, match="unknown room"):
        g.add_region("attic", "box", Box2([0, 0], [1, 1]))
    with pytest.raises(AnchorValueError, match="already exists"):
        g.add_region("kitchen", "table", Box2([0, 0], [1, 1]))
    with pytest.raises(AnchorValueError, match="unknown region"):
        g.belief("sofa", "mug")
    with pytest.raises(AnchorValueError, match="prior"):
        g.add_region("kitchen", "shelf", Box2([0, 0], [1, 1]), prior=1.5)
    with pytest.raises(AnchorValueError, match="exactly one"):
        g.observe("mug")
    before = g.beliefs("mug")
    with pytest.raises(AnchorValueError):
        g.observe("mug", viewed_polygon_xy=[[0, 0], [1, 0], [1, 1]], detections_xy=[[np.nan, 0]])
    assert g.beliefs("mug") == before


def test_objects_attach_to_regions():
    g = _graph()
    g.add_object("mug#0", "mug", [1.5, 1.5])
    g.add_object("plate#0", "plate", [4.5, 0.5])
    assert [o.anchor_id for o in g.objects_in("table")] == ["mug#0"]
    assert g.objects["plate#0"].region == "counter"
    g.add_object("mug#0", "mug", [4.2, 0.2])
    assert [o.anchor_id for o in g.objects_in("counter")] == ["mug#0", "plate#0"]


def test_points_in_polygon_square_and_triangle():
    sq = [[0, 0], [1, 0], [1, 1], [0, 1]]
    assert points_in_polygon([[0.5, 0.5], [1.5, 0.5], [-0.1, 0.2]], sq).tolist() == [
        True,
        False,
        False,
    ]
    tri = [[0, 0], [2, 0], [0, 2]]
    assert points_in_polygon([[0.5, 0.5], [1.2, 1.2]], tri).tolist() == [True, False]


def test_region_hint_raises_unobserved_matching_regions_only():
    g = SceneGraph()
    g.add_room("kitchen", Box2((0.0, 0.0), (4.0, 4.0)))
    g.add_room("office", Box2((4.0, 0.0), (8.0, 4.0)))
    g.add_region("kitchen", "counter_area", Box2((0.0, 0.0), (1.0, 1.0)), prior=0.5)
    g.add_region("office", "side_table_area", Box2((4.0, 0.0), (5.0, 1.0)), prior=0.5)
    g.add_region("office", "desk_area", Box2((6.0, 0.0), (7.0, 1.0)), prior=0.5)
    assert g.hinted_regions("kitchen") == ["counter_area"]
    assert g.hinted_regions("table") == ["side_table_area"]
    assert g.hinted_regions("garage") == []
    g.observe("mug", viewed_polygon_xy=[(5.9, -0.1), (7.1, -0.1), (7.1, 1.1), (5.9, 1.1)])
    observed = g.belief("desk_area", "mug")
    assert observed < 0.5
    assert g.apply_hint("mug", "office desk") == ["side_table_area"]
    assert g.belief("side_table_area", "mug") == pytest.approx(0.9)
    assert g.belief("desk_area", "mug") == observed  # evidence wins over the hint
    assert g.belief("counter_area", "mug") == 0.5
