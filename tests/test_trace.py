import json

import pytest

from anchor.errors import AnchorParseError, AnchorValueError
from anchor.predicates.state import Atom, Evidence, SymbolicState
from anchor.recovery import Failure, FailureKind, RecoveryLayer
from anchor.recovery.policy import RecoveryDecision, TerminationCause
from anchor.trace import TraceRecord, metrics, read_jsonl, split_episodes, stage_of, write_jsonl

FIND = "(obj_find robot orange)"
FINDB = "(obj_find robot bowl)"
ALIGN = "(align robot orange)"
GRASP = "(grasp robot orange)"
PLACE = "(place robot orange bowl)"


def cyc(ep, i, action, ok, failure=None, decision=None, t=None):
    return TraceRecord(
        "cycle",
        ep,
        i,
        float(i if t is None else t),
        action=action,
        outcome="succeeded" if ok else "failed",
        failure=failure,
        decision=decision,
    )


def end(ep, n, success, t=None):
    return TraceRecord(
        "end", ep, n, float(n if t is None else t), status="x", success=success, wall=1.5
    )


def l1(action, kind=FailureKind.EMPTY_GRASP, attempt=1):
    return Failure(kind, action), RecoveryDecision(RecoveryLayer.L1, attempt, "r", action, kind)


def episodes():
    f, d = l1(GRASP)
    a = [
        cyc("a", 0, FIND, True),
        cyc("a", 1, ALIGN, True),
        cyc("a", 2, GRASP, False, f, d),
        cyc("a", 3, GRASP, True),
        cyc("a", 4, FINDB, True),
        cyc("a", 5, PLACE, True),
        end("a", 6, True),
    ]
    disp = Failure(FailureKind.TARGET_DISPLACED, GRASP)
    dd = RecoveryDecision(RecoveryLayer.L2, 1, "moved", GRASP, disp.kind)
    f2, d2 = l1(GRASP)
    esc = RecoveryDecision(RecoveryLayer.L2, 1, "N exhausted", GRASP, f2.kind)
    b = [
        cyc("b", 0, FIND, True),
        cyc("b", 1, GRASP, False, disp, dd),
        cyc("b", 2, FIND, True),
        cyc("b", 3, GRASP, False, f2, d2),
        cyc("b", 4, GRASP, False, f2, esc),
        cyc("b", 5, GRASP, True),
        cyc("b", 6, FINDB, False, *l1(FINDB, FailureKind.TARGET_NOT_DETECTED)),
        end("b", 7, False),
    ]
    f3 = Failure(FailureKind.EMPTY_GRASP, GRASP)
    term = RecoveryDecision(
        RecoveryLayer.TERMINATE, 0, "no", GRASP, f3.kind, (), TerminationCause.NO_RECOVERY
    )
    missing = Failure(FailureKind.TARGET_MISSING, FIND)
    c = [cyc("c", 0, FIND, True), cyc("c", 1, GRASP, False, f3, term), end("c", 2, False)]
    d = [cyc("d", 0, FIND, False, missing), end("d", 1, False)]
    return [a, b, c, d]


def test_metrics_known_answer():
    m = metrics(episodes())
    assert m.episodes == 4 and m.successes == 1 and m.sr == 0.25
    # find: a ok, b fails (bowl never found), c ok, d fails
    assert (m.stages["find"].attempted, m.stages["find"].succeeded) == (4, 2)
    assert (m.stages["align"].attempted, m.stages["align"].succeeded) == (1, 1)
    assert (m.stages["grasp"].attempted, m.stages["grasp"].succeeded) == (3, 2)
    assert (m.stages["place"].attempted, m.stages["place"].succeeded) == (1, 1)
    assert m.ssr["place"] == 1.0
    # L1: a's empty grasp (recovered), b's bowl not detected (not), c's empty grasp (terminated)
    # L2: b's displacement incident (one incident; joined by the escalated empty grasps; recovered)
    assert (m.l1_recovered, m.l1_total) == (1, 3)
    assert (m.l2_recovered, m.l2_total) == (1, 1)
    assert m.rr == pytest.approx(2 / 4)
    assert m.mean_steps == pytest.approx((6 + 7 + 2 + 1) / 4)
    assert m.mean_time_s == pytest.approx((6 + 7 + 2 + 1) / 4)
    assert json.dumps(m.to_dict())


def test_jsonl_roundtrip(tmp_path):
    recs = [r for ep in episodes() for r in ep]
    path = tmp_path / "t.jsonl"
    assert write_jsonl(recs, path) == len(recs)
    back = read_jsonl(path)
    assert [r.to_dict() for r in back] == [r.to_dict() for r in recs]
    assert metrics(split_episodes(back)) == metrics(episodes())


def test_cycle_record_carries_state_evidence():
    atom = Atom("near", ("robot", "orange"))
    ev = Evidence(atom, True, {"distance_m": 0.5}, {"eps_near_m": 0.8}, 0.3, ("robot", "orange#0"))
    state = SymbolicState(2.0, frozenset({atom}), {atom: ev})
    rec = TraceRecord.cycle_record(
        "e",
        0,
        2.0,
        state,
        action=ALIGN,
        outcome="succeeded",
        geometry={"base_pose": (1.0, 2.0, 0.5)},
    )
    d = rec.to_dict()
    assert d["atoms"] == ["(near robot orange)"]
    assert d["evidence"][0]["values"] == {"distance_m": 0.5}
    assert d["geometry"]["base_pose"] == [1.0, 2.0, 0.5]
    assert rec.stage == "align"


def test_bad_traces(tmp_path):
    p = tmp_path / "bad.jsonl"
    p.write_text('{"format": "anchor.trace/1", "kind": "cycle"}\n')
    with pytest.raises(AnchorParseError, match=":1:"):
        read_jsonl(p)
    p.write_text("not json\n")
    with pytest.raises(AnchorParseError):
        read_jsonl(p)
    with pytest.raises(AnchorValueError, match="end records"):
        metrics([[cyc("x", 0, FIND, True)]])
    with pytest.raises(AnchorValueError):
        metrics([42])  # type: ignore[list-item]
    with pytest.raises(AnchorValueError):
        TraceRecord("weird", "e", 0, 0.0)


def test_stage_of():
    assert stage_of(FIND) == "find" and stage_of(PLACE) == "place" and stage_of("") == ""


def test_metrics_count_ground_truth_contacts_beside_reported_collisions():
    hit = Failure(FailureKind.COLLISION, ALIGN)
    decision = RecoveryDecision(RecoveryLayer.L1, 1, "retry", ALIGN, hit.kind)

    def end_with(ep, n, found):
        truth = {"in_container": True, "contacts": found}
        return TraceRecord("end", ep, n, float(n), success=True, geometry={"ground_truth": truth})

    one = {"t": 3.5, "part": "base chassis", "with": "desk"}
    arm = {"t": 9.0, "part": "arm link3", "with": "bookshelf"}
    a = [
        cyc("a", 0, ALIGN, False, hit, decision),
        cyc("a", 1, ALIGN, True),
        end_with("a", 2, [one]),
    ]
    b = [cyc("b", 0, FIND, True), end_with("b", 1, [one, arm])]
    c = [cyc("c", 0, FIND, True), end_with("c", 1, [])]
    m = metrics([a, b, c])
    assert (m.contacts, m.contact_episodes, m.reported_collisions) == (3, 3, 1)
    assert m.contacts_per_episode == pytest.approx(1.0)
    assert m.to_dict()["contacts_per_episode"] == pytest.approx(1.0)
    # a trace without ground truth (a real robot's) has no contact count, only the reported ones
    plain = metrics([[cyc("d", 0, ALIGN, False, hit, decision), end("d", 1, True)]])
    assert plain.contacts is None and plain.contacts_per_episode is None
    assert plain.reported_collisions == 1
    bad = [end_with("e", 0, "desk")]
    with pytest.raises(AnchorValueError, match="contacts"):
        metrics([bad])
