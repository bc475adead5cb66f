"""The evaluation protocol: intervals, trial grid, report from traces, executors, CLI."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from anchor.errors import AnchorValueError
from anchor.evaluation.executors import LocalExecutor, make_executor
from anchor.evaluation.protocol import (
    CATEGORIES,
    Method,
    TrialSpec,
    parse_levels,
    parse_methods,
    trial_specs,
)
from anchor.evaluation.report import build_report, load_outcomes, render_markdown, write_report
from anchor.evaluation.stats import mean_interval, wilson_interval
from anchor.evaluation.trial import TrialJob, TrialOutcome, error_outcome
from anchor.recovery.failures import Failure, FailureKind
from anchor.recovery.policy import RecoveryDecision, RecoveryLayer, TerminationCause
from anchor.trace import TraceRecord, metrics

# ----------------------------------------------------------------------------- intervals


def test_wilson_known_values() -> None:
    p = wilson_interval(16, 20)
    assert p.rate == 0.8
    assert (p.low, p.high) == pytest.approx((0.5840, 0.9193), abs=1e-4)
    zero = wilson_interval(0, 20)
    assert zero.low == 0.0 and zero.high == pytest.approx(0.1611, abs=1e-4)
    full = wilson_interval(20, 20)
    assert full.high == 1.0 and full.low == pytest.approx(0.8389, abs=1e-4)
    empty = wilson_interval(0, 0)
    assert empty.rate is None and (empty.low, empty.high) == (0.0, 1.0)
    with pytest.raises(AnchorValueError, match="successes <= trials"):
        wilson_interval(3, 2)
    with pytest.raises(AnchorValueError, match="confidence"):
        wilson_interval(1, 2, confidence=1.5)


def test_t_interval_known_values() -> None:
    m = mean_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    assert m.mean == 3.0
    assert m.std == pytest.approx(math.sqrt(2.5))
    # t_{4, 0.975} = 2.7764451
    half = 2.7764451 * math.sqrt(2.5) / math.sqrt(5)
    assert (m.low, m.high) == pytest.approx((3.0 - half, 3.0 + half), rel=1e-6)
    one = mean_interval([4.0])
    assert one.mean == 4.0 and math.isnan(one.low)
    assert mean_interval([]).to_dict()["mean"] is None
    with pytest.raises(AnchorValueError, match="finite"):
        mean_interval([1.0, float("nan")])


def test_wilson_coverage_is_near_nominal() -> None:
    rng = np.random.default_rng(3)
    p_true, n = 0.55, 20
    hits = 0
    for k in rng.binomial(n, p_true, size=4000):
        ci = wilson_interval(int(k), n)
        hits += ci.low <= p_true <= ci.high
    assert 0.92 <= hits / 4000 <= 0.98


# ----------------------------------------------------------------------------- trial grid


def test_same_episodes_for_every_method() -> None:
    specs = trial_specs(list(Method), (1, 2, 3), 20, base_seed=7)
    assert len(specs) == 4 * 3 * 20
    by_method: dict[str, list[tuple[int, int, int, str, str]]] = {}
    for s in specs:
        by_method.setdefault(s.method, []).append(
            (s.level, s.index, s.seed, s.scenario, s.category)
        )
    grids = list(by_method.values())
    assert all(g == grids[0] for g in grids)
    level1 = [s for s in specs if s.method == "anchor" and s.level == 1]
    assert {s.scenario for s in level1} == {"lab", "home_office"}
    assert {s.category for s in level1} == set(CATEGORIES)
    assert len({s.seed for s in specs}) == 60
    assert trial_specs([Method.ANCHOR], (2,), 3, 7)[1].seed == next(
        s.seed for s in specs if s.level == 2 and s.index == 1
    )


def test_parsers_reject_bad_input() -> None:
    assert parse_levels("1, 3") == (1, 3)
    assert parse_methods(["okrobot,anchor"]) == (Method.OKROBOT, Method.ANCHOR)
    with pytest.raises(AnchorValueError, match="valid levels"):
        parse_levels("4")
    with pytest.raises(AnchorValueError, match="integers"):
        parse_levels("one")
    with pytest.raises(AnchorValueError, match="choose from"):
        parse_methods(["ok-robot"])
    with pytest.raises(AnchorValueError, match=">= 1"):
        trial_specs([Method.ANCHOR], (1,), 0)


# ----------------------------------------------------------------------------- synthetic traces


def synthetic_trial(job: TrialJob) -> TrialOutcome:
    """A deterministic stand-in episode: random stage failures with L1/L2 recoveries."""
    spec = job.spec
    rng = np.random.default_rng(spec.seed + 1000 * len(spec.method))
    recover = spec.method in ("anchor", "anchor_no_align")
    ep = spec.key
    recs: list[TraceRecord] = []
    t = 0.0
    cycle = 0
    success = True
    actions = [
        "(obj_find robot orange)",
        "(align robot orange)",
        "(grasp robot orange)",
        "(obj_find robot bowl)",
        "(place robot orange bowl)",
    ]
    for action in actions:
        done = False
        for attempt in range(1, 4):
            t += float(rng.uniform(5, 20))
            if rng.random() < 0.8:
                recs.append(TraceRecord("cycle", ep, cycle, t, action=action, outcome="succeeded"))
                cycle += 1
                done = True
                break
            kind = FailureKind.EMPTY_GRASP if "grasp" in action else FailureKind.TARGET_DISPLACED
            fail = Failure(kind, action=action, time=t)
            if recover and attempt < 3:
                layer = RecoveryLayer.L1 if kind is FailureKind.EMPTY_GRASP else RecoveryLayer.L2
                dec = RecoveryDecision(layer, attempt, "retry", action, kind)
            else:
                dec = RecoveryDecision(
                    RecoveryLayer.TERMINATE,
                    0,
                    "stop",
                    action,
                    kind,
                    (),
                    TerminationCause.NO_RECOVERY,
                )
            recs.append(
                TraceRecord(
                    "cycle",
                    ep,
                    cycle,
                    t,
                    action=action,
                    outcome="failed",
                    failure=fail,
                    decision=dec,
                )
            )
            cycle += 1
            if dec.layer is RecoveryLayer.TERMINATE:
                break
        if not done:
            success = False
            break
    status = "succeeded" if success else "terminated"
    hits = [{"t": 1.0, "part": "base chassis", "with": "desk"}] * int(rng.integers(0, 3))
    truth = {"in_container": success, "contacts": hits}
    recs.append(
        TraceRecord(
            "end",
            ep,
            cycle,
            t + 1.0,
            status=status,
            success=success,
            geometry={"ground_truth": truth},
        )
    )
    return TrialOutcome(spec, success, status, tuple(r.to_dict() for r in recs), 0.0)


PROTO = {
    "trials": 6,
    "levels": [1, 2],
    "methods": [m.value for m in Method],
    "base_seed": 5,
    "scenarios": ["lab", "home_office"],
    "categories": list(CATEGORIES),
}


def synthetic_outcomes(executor: str = "local", workers: int = 1) -> list[TrialOutcome]:
    specs = trial_specs(list(Method), (1, 2), 6, base_seed=5)
    return make_executor(executor, workers).map(synthetic_trial, [TrialJob(s) for s in specs])


def test_report_numbers_recomputed_from_stored_traces(tmp_path: Path) -> None:
    outcomes = synthetic_outcomes()
    report = build_report(outcomes, protocol=PROTO, settings={"x": 1})
    # SR of each (method, level) cell equals the count of successful episodes.
    for method in Method:
        for level in (1, 2):
            mine = [o for o in outcomes if o.spec.method == method.value and o.spec.level == level]
            cell = report["results"][method.value]["levels"][str(level)]
            assert cell["sr"]["k"] == sum(o.success for o in mine)
            assert cell["sr"]["n"] == 6
            m = metrics([[TraceRecord.from_dict(r) for r in o.trace] for o in mine])
            assert cell["recovery"]["l1"]["k"] == m.l1_recovered
            assert cell["recovery"]["l2"]["n"] == m.l2_total
            assert cell["steps"]["mean"] == pytest.approx(m.mean_steps)
            assert cell["time_s"]["mean"] == pytest.approx(m.mean_time_s)
            assert cell["contacts"]["total"] == m.contacts
            assert m.contacts == sum(
                len(o.trace[-1]["geometry"]["ground_truth"]["contacts"]) for o in mine
            )
            assert cell["contacts"]["per_episode"]["mean"] == pytest.approx(m.contacts / 6)
    # No-recovery methods never recover; recovering ones do on this data.
    assert report["results"]["okrobot"]["overall"]["recovery"]["rr"]["k"] == 0
    assert report["results"]["anchor"]["overall"]["recovery"]["rr"]["k"] > 0
    write_report(report, outcomes, tmp_path)
    assert {p.name for p in tmp_path.iterdir()} >= {
        "report.json",
        "report.md",
        "sr_by_level.png",
        "ssr.png",
        "recovery.png",
        "traces",
    }
    assert (tmp_path / "sr_by_level.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    reloaded = load_outcomes(tmp_path)
    again = build_report(reloaded, protocol=PROTO, settings={"x": 1})
    stored = json.loads((tmp_path / "report.json").read_text())
    assert again["results"] == stored["results"]
    assert again["failures"] == stored["failures"]


def test_markdown_has_the_papers_tables() -> None:
    report = build_report(synthetic_outcomes(), protocol=PROTO, settings={})
    md = render_markdown(report)
    for title in ("Table II", "Table III", "Table IV", "Table V"):
        assert title in md
    assert "(80.0%)" in md and "(71.4%)" in md and "(13/17)" in md
    assert "| OK-Robot* |" in md and "| w/o Hier. Recovery |" in md
    assert "## Contacts per episode" in md
    total = report["results"]["anchor"]["overall"]["contacts"]["total"]
    assert f"({total}; reported 0)" in md


def test_error_outcome_counts_as_failure() -> None:
    spec = TrialSpec("anchor", 1, 0, 1, "lab", "orange")
    bad = error_outcome(spec, "Traceback ...\nRuntimeError: boom")
    report = build_report([bad], protocol=PROTO, settings={})
    cell = report["results"]["anchor"]["overall"]
    assert cell["sr"]["k"] == 0 and cell["errors"] == 1
    assert report["failures"]["anchor"]["terminal"]["1"] == {"end: error": 1}


# ----------------------------------------------------------------------------- executors


def test_local_pool_matches_in_process_run() -> None:
    serial = synthetic_outcomes("local", 1)
    pooled = synthetic_outcomes("local", 2)
    assert [o.spec for o in pooled] == [o.spec for o in serial]
    assert [o.trace for o in pooled] == [o.trace for o in serial]
    seen: list[int] = []
    LocalExecutor(2).map(abs, [-3, 1, -2], progress=seen.append)
    assert seen == [1, 1, 1]
    assert LocalExecutor(2).map(abs, [-3, 1, -2]) == [3, 1, 2]
    with pytest.raises(AnchorValueError, match="workers"):
        LocalExecutor(0)
    with pytest.raises(AnchorValueError, match="executor"):
        make_executor("slurm")


@pytest.mark.slow
def test_ray_report_identical_to_local(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    local = build_report(synthetic_outcomes("local", 2), protocol=PROTO, settings={})
    ray_report = build_report(synthetic_outcomes("ray", 2), protocol=PROTO, settings={})
    local.pop("run")
    ray_report.pop("run")
    assert json.dumps(local, sort_keys=True) == json.dumps(ray_report, sort_keys=True)


def test_mean_interval_lower_bound() -> None:
    m = mean_interval([0.0, 0.0, 9.0], lower_bound=0.0)
    assert m.low == 0.0 and m.high > 9.0


def test_bench_paper_command_writes_report(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import argparse

    import anchor.evaluation.methods as methods
    from anchor.evaluation import command

    monkeypatch.setattr(methods, "run_trial", synthetic_trial)
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(
        [
            "paper",
            "--trials",
            "3",
            "--levels",
            "1,2",
            "--methods",
            "okrobot",
            "anchor",
            "--seed",
            "5",
            "--workers",
            "1",
            "--out",
            str(tmp_path),
            "--quiet",
            "--no-charts",
        ]
    )
    assert command.run(args) == 0
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["protocol"]["methods"] == ["okrobot", "anchor"]
    assert len(report["trials"]) == 12
    assert report["run"]["executor"] == "local"
    again = parser.parse_args(["report", str(tmp_path), "--no-charts"])
    assert command.run(again) == 0
    assert json.loads((tmp_path / "report.json").read_text())["results"] == report["results"]
    with pytest.raises(AnchorValueError, match="valid levels"):
        command.run(parser.parse_args(["paper", "--levels", "5", "--out", str(tmp_path)]))


@pytest.mark.slow
def test_real_trial_is_deterministic_and_judged_by_ground_truth() -> None:
    from anchor.evaluation.calibration import settings_mapping
    from anchor.evaluation.methods import run_trial

    spec = trial_specs([Method.OKROBOT], (1,), 1, base_seed=0)[0]
    job = TrialJob(spec, settings_mapping())
    first, second = run_trial(job), run_trial(job)
    assert first.status != "error", first.error
    end = first.trace[-1]
    assert end["kind"] == "end" and "ground_truth" in end["geometry"]
    assert end["success"] == end["geometry"]["ground_truth"]["in_container"] == first.success
    assert isinstance(end["geometry"]["ground_truth"]["contacts"], list)

    def strip(trace):
        return [{k: v for k, v in r.items() if k not in ("wall", "timings")} for r in trace]

    assert strip(first.trace) == strip(second.trace)


def test_sr_is_ground_truth_and_recovery_needs_the_methods_own_success() -> None:
    spec = TrialSpec("anchor_no_recovery", 1, 0, 3, "lab", "orange")
    action = "(place orange bowl)"
    fail = Failure(FailureKind.PLACEMENT_MISS, action=action, time=5.0)
    stop = RecoveryDecision(
        RecoveryLayer.TERMINATE, 0, "stop", action, fail.kind, (), TerminationCause.NO_RECOVERY
    )
    recs = [
        TraceRecord(
            "cycle", spec.key, 0, 0.0, action=action, outcome="failed", failure=fail, decision=stop
        ).to_dict(),
        TraceRecord(
            "end",
            spec.key,
            1,
            6.0,
            status="terminated_on_failure",
            success=False,
            geometry={"ground_truth": {"in_container": True}, "claimed_success": False},
        ).to_dict(),
    ]
    outcome = TrialOutcome(spec, True, "terminated_on_failure", tuple(recs), 0.0)
    cell = build_report([outcome], protocol=PROTO, settings={})["results"][spec.method]["overall"]
    assert cell["sr"]["k"] == 1 and cell["claimed_successes"] == 0
    assert (cell["recovery"]["l1"]["k"], cell["recovery"]["l1"]["n"]) == (0, 1)


def _children(pid: int) -> set[int]:
    kids = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) != pid:
                continue
            try:
                cmdline = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if b"spawn_main" in cmdline:  # pool workers (not the resource tracker)
                kids.add(int(entry.name))
    return kids


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc (Linux)")
def test_sigterm_to_the_parent_leaves_no_worker_behind() -> None:
    import signal
    import subprocess
    import time

    code = (
        "import time\n"
        "from anchor.evaluation.executors import LocalExecutor\n"
        "LocalExecutor(2).map(time.sleep, [2.0] * 8)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code])
    try:
        deadline = time.monotonic() + 60.0
        workers: set[int] = set()
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.2)
            workers = _children(parent.pid)
        assert len(workers) >= 2, "the pool's workers did not start"
        parent.send_signal(signal.SIGTERM)
        assert parent.wait(timeout=60.0) == 128 + signal.SIGTERM
        alive = workers
        for _ in range(50):  # a worker may take a moment to exit
            alive = {w for w in workers if Path(f"/proc/{w}").exists()}
            if not alive:
                break
            time.sleep(0.1)
        assert not alive, f"workers left behind: {sorted(alive)}"
    finally:
        if parent.poll() is None:
            parent.kill()


def test_contacts_table_of_a_stored_run(tmp_path: Path) -> None:
    """benchmarks/contacts.py recounts the ground-truth contacts of a written run."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "contacts.py"
    spec = importlib.util.spec_from_file_location("bench_contacts", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    outcomes = synthetic_outcomes()
    write_report(build_report(outcomes, protocol=PROTO, settings={}), outcomes, tmp_path)
    table = module.contacts_by_method(tmp_path)
    for method in Method:
        mine = [o for o in outcomes if o.spec.method == method.value]
        total = sum(len(o.trace[-1]["geometry"]["ground_truth"]["contacts"]) for o in mine)
        assert table[method.value]["overall"]["contacts"] == total
        assert table[method.value]["overall"]["episodes"] == len(mine) == 12
        assert table[method.value]["1"]["episodes"] == 6
    rows = module.contact_causes(tmp_path)
    assert len(rows) == sum(t["overall"]["contacts"] for t in table.values())
    assert "| anchor |" in module.render(table)
