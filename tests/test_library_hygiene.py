"""Library code leaves global state alone (matplotlib backend, pyplot figures) and logs its events."""

from __future__ import annotations

import logging
import subprocess
import sys
import textwrap
from types import SimpleNamespace

from anchor.agent import AgentEventKind, AnchorAgent


def test_plots_leave_the_matplotlib_backend_and_pyplot_alone(tmp_path) -> None:
    # a fresh interpreter whose backend is a notebook-like choice ("svg" stands in for inline)
    script = textwrap.dedent(
        f"""
        import matplotlib
        matplotlib.use("svg")
        import matplotlib.pyplot as plt
        import numpy as np
        from anchor.geometry import Pose2
        from anchor.reachability.plot import plot_shell
        from anchor.reachability.shell import DualEllipsoidShell, Ellipsoid
        from anchor.sim import load_scenario
        from anchor.sim.levels import episode
        from anchor.sim.plot import plot_episode

        shell = DualEllipsoidShell(
            Ellipsoid.sphere([0.0, 0.0, 0.0], 0.6), Ellipsoid.sphere([0.0, 0.0, 0.0], 0.2), 0.5
        )
        pts = np.random.default_rng(0).uniform(-0.7, 0.7, (500, 3))
        plot_shell(pts, shell.soft_membership(pts, 5.0), shell, path={str(tmp_path / "s.png")!r})
        e = episode(load_scenario("home_office"), 1, 0)
        sim = e.make_sim()
        plot_episode(sim, e, [], {str(tmp_path / "e.png")!r})
        print(matplotlib.get_backend(), len(plt.get_fignums()))
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=True
    )
    assert out.stdout.split() == ["svg", "0"]
    assert (tmp_path / "s.png").stat().st_size > 1000 and (tmp_path / "e.png").stat().st_size > 1000


def test_agent_events_are_logged_under_anchor(caplog) -> None:
    seen = []
    stub = SimpleNamespace(on_event=seen.append, callback_errors=[])
    with caplog.at_level(logging.DEBUG, logger="anchor"):
        AnchorAgent._emit(stub, AgentEventKind.ACTION, 3, 12.5, "(obj_find apple)", {"a": 1})
        AnchorAgent._emit(stub, AgentEventKind.RECOVERY, 4, 13.0, "L1 (attempt 1): retry", {})
        AnchorAgent._emit(stub, AgentEventKind.CYCLE_START, 5, 14.0, "cycle 5")
    records = [r for r in caplog.records if r.name == "anchor.agent"]
    assert [r.levelno for r in records] == [logging.INFO, logging.WARNING, logging.DEBUG]
    assert records[0].anchor_event == "action" and records[0].anchor_data == {"a": 1}
    assert "cycle 3 t=12.50 action: (obj_find apple)" in records[0].getMessage()
    assert len(seen) == 3  # the callback still gets every event
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="anchor"):
        AnchorAgent._emit(stub, AgentEventKind.PREDICATES, 6, 15.0, "+(found apple)")
    assert not [r for r in caplog.records if r.name == "anchor.agent"]
