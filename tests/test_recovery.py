import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from anchor.errors import AnchorConfigError, AnchorValueError
from anchor.recovery import (
    ATTRIBUTION,
    Failure,
    FailureKind,
    Layer,
    NoRecoveryPolicy,
    RecoveryConfig,
    RecoveryLayer,
    RecoveryPolicy,
    TerminationCause,
)

GRASP = "(grasp robot orange)"


def test_every_kind_is_attributed():
    assert set(ATTRIBUTION) == set(FailureKind)
    assert ATTRIBUTION[FailureKind.EMPTY_GRASP].layer is Layer.EXECUTION
    assert ATTRIBUTION[FailureKind.IK_INFEASIBLE].layer is Layer.COORDINATION
    assert ATTRIBUTION[FailureKind.TARGET_NOT_DETECTED].layer is Layer.PERCEPTION
    assert ATTRIBUTION[FailureKind.TARGET_DISPLACED].minimum is RecoveryLayer.L2
    assert ATTRIBUTION[FailureKind.TARGET_MISSING].minimum is RecoveryLayer.TERMINATE


def test_failure_roundtrip_and_defaults():
    f = Failure(FailureKind.EMPTY_GRASP, GRASP, {"width_m": 0.001, "bad": float("nan")}, time=3.0)
    assert f.layer is Layer.EXECUTION
    g = Failure.from_dict(f.to_dict())
    assert g.kind is f.kind and g.action == GRASP and g.time == 3.0
    assert g.evidence["bad"] == "nan"
    with pytest.raises(AnchorValueError):
        Failure.from_dict({"kind": "nonsense"})
    with pytest.raises(AnchorValueError):
        Failure(FailureKind.SLIP, time=float("inf"))


def test_l1_then_l2_after_exactly_n():
    policy = RecoveryPolicy(RecoveryConfig(max_l1_attempts=3))
    layers = [policy.decide(Failure(FailureKind.EMPTY_GRASP, GRASP)).layer for _ in range(4)]
    assert layers == [RecoveryLayer.L1] * 3 + [RecoveryLayer.L2]
    assert [d.attempt for d in policy.history] == [1, 2, 3, 1]
    # the L1 count restarts after escalation
    assert policy.decide(Failure(FailureKind.EMPTY_GRASP, GRASP)).layer is RecoveryLayer.L1


def test_success_resets_l1_count():
    policy = RecoveryPolicy(RecoveryConfig(max_l1_attempts=1))
    assert policy.decide(Failure(FailureKind.EMPTY_GRASP, GRASP)).layer is RecoveryLayer.L1
    policy.notify_success(GRASP)
    assert policy.decide(Failure(FailureKind.EMPTY_GRASP, GRASP)).layer is RecoveryLayer.L1
    assert policy.decide(Failure(FailureKind.EMPTY_GRASP, GRASP)).layer is RecoveryLayer.L2


def test_coordination_l1_realigns_execution_does_not():
    policy = RecoveryPolicy()
    d = policy.decide(Failure(FailureKind.IK_INFEASIBLE, GRASP))
    assert d.steps == ("reperceive", "realign", "retry")
    d = policy.decide(Failure(FailureKind.EMPTY_GRASP, "(grasp robot mug)"))
    assert "realign" not in d.steps


def test_displacement_goes_to_l2_at_once_and_budget_terminates():
    policy = RecoveryPolicy(RecoveryConfig(max_l2_replans=2))
    d1 = policy.decide(Failure(FailureKind.TARGET_DISPLACED, GRASP))
    d2 = policy.decide(Failure(FailureKind.EMPTY_GRASP, GRASP, escalate=True))
    d3 = policy.decide(Failure(FailureKind.SCENE_CHANGED, GRASP))
    assert (d1.layer, d2.layer) == (RecoveryLayer.L2, RecoveryLayer.L2)
    assert d3.layer is RecoveryLayer.TERMINATE and d3.cause is TerminationCause.BUDGET_EXHAUSTED


def test_target_missing_terminates():
    d = RecoveryPolicy().decide(Failure(FailureKind.TARGET_MISSING, "(obj_find robot orange)"))
    assert d.layer is RecoveryLayer.TERMINATE and d.cause is TerminationCause.TARGET_MISSING


def test_no_recovery_policy_terminates_first_anomaly():
    policy = NoRecoveryPolicy()
    d = policy.decide(Failure(FailureKind.EMPTY_GRASP, GRASP))
    assert d.layer is RecoveryLayer.TERMINATE and d.cause is TerminationCause.NO_RECOVERY
    assert policy.escalate(GRASP, "x").layer is RecoveryLayer.TERMINATE


def test_bad_inputs():
    with pytest.raises(AnchorConfigError):
        RecoveryConfig(max_l1_attempts=-1)
    with pytest.raises(AnchorValueError):
        RecoveryPolicy().decide("empty grasp")  # type: ignore[arg-type]

    class Bad(RecoveryPolicy):
        def choose(self, failure, l1_attempts):
            return "L1"

    with pytest.raises(AnchorValueError):
        Bad().decide(Failure(FailureKind.SLIP, GRASP))


class Greedy(RecoveryPolicy):
    """A hook that always asks for L1: the driver must still cap it at N."""

    def choose(self, failure, l1_attempts):
        return RecoveryLayer.L1


@settings(max_examples=200, deadline=None)
@given(
    n=st.integers(0, 4),
    l2=st.integers(0, 4),
    script=st.lists(
        st.tuples(
            st.sampled_from(sorted(FailureKind, key=lambda k: k.value)),
            st.sampled_from(["(grasp robot a)", "(place robot a b)", "(align robot a)"]),
            st.booleans(),
        ),
        max_size=40,
    ),
    greedy=st.booleans(),
)
def test_budgets_hold_for_any_failure_sequence(n, l2, script, greedy):
    policy = (Greedy if greedy else RecoveryPolicy)(RecoveryConfig(n, l2))
    consecutive: dict[str, int] = {}
    for kind, action, succeeded_after in script:
        d = policy.decide(Failure(kind, action))
        if d.layer is RecoveryLayer.TERMINATE:
            break
        if d.layer is RecoveryLayer.L1:
            consecutive[action] = consecutive.get(action, 0) + 1
            assert consecutive[action] <= n
            assert d.attempt == consecutive[action]
        else:
            consecutive[action] = 0
            assert d.attempt <= l2
        if succeeded_after:
            policy.notify_success(action)
            consecutive[action] = 0
    assert policy.l2_replans <= l2
    assert len(policy.history) <= len(script)
