"""Test doubles and the adapter conformance suite users run against their own robot.

* :mod:`anchor.testing.scripted`: scripted doubles of every interface (queues of outcomes, in the
  style of py_trees' ``StatusQueue``) and the small kinematic :class:`ScriptedScene` they share.
* :mod:`anchor.testing.faults`: :class:`FaultInjector` wraps any robot so its adapter calls
  raise, hang or return corrupted readings at seeded per-method rates.
* The exact in-process planner for tests is :class:`anchor.planning.ReferencePlanner`
  (uniform-cost search over the fixed domain; no binary needed).
* :mod:`anchor.testing.checks`: :func:`run_conformance` checks adapters against the contracts of
  :mod:`anchor.interfaces`; ``pytest --pyargs anchor.testing.conformance`` runs the same checks as
  tests, against the factory named by ``ANCHOR_CONFORMANCE_FACTORY=module:function``.
"""

from anchor.testing.checks import ConformanceCheck as ConformanceCheck
from anchor.testing.checks import ConformanceReport as ConformanceReport
from anchor.testing.checks import run_conformance as run_conformance
from anchor.testing.faults import FaultInjector as FaultInjector
from anchor.testing.faults import FaultKind as FaultKind
from anchor.testing.faults import InjectedFaultError as InjectedFaultError
from anchor.testing.faults import InjectedFaultRecord as InjectedFaultRecord
from anchor.testing.scripted import AUTO as AUTO
from anchor.testing.scripted import EMPTY as EMPTY
from anchor.testing.scripted import MISS as MISS
from anchor.testing.scripted import STOPPED as STOPPED
from anchor.testing.scripted import Hang as Hang
from anchor.testing.scripted import OutcomeQueue as OutcomeQueue
from anchor.testing.scripted import ScriptedArm as ScriptedArm
from anchor.testing.scripted import ScriptedBase as ScriptedBase
from anchor.testing.scripted import ScriptedGraspProposer as ScriptedGraspProposer
from anchor.testing.scripted import ScriptedLanguageModel as ScriptedLanguageModel
from anchor.testing.scripted import ScriptedPerception as ScriptedPerception
from anchor.testing.scripted import ScriptedScene as ScriptedScene
from anchor.testing.scripted import ScriptExhaustedError as ScriptExhaustedError
from anchor.testing.scripted import scripted_model as scripted_model
from anchor.testing.scripted import scripted_shell as scripted_shell

__all__ = [
    "AUTO",
    "EMPTY",
    "MISS",
    "STOPPED",
    "ConformanceCheck",
    "ConformanceReport",
    "FaultInjector",
    "FaultKind",
    "Hang",
    "InjectedFaultError",
    "InjectedFaultRecord",
    "OutcomeQueue",
    "ScriptExhaustedError",
    "ScriptedArm",
    "ScriptedBase",
    "ScriptedGraspProposer",
    "ScriptedLanguageModel",
    "ScriptedPerception",
    "ScriptedScene",
    "run_conformance",
    "scripted_model",
    "scripted_shell",
]
