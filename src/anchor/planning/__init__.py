"""Physically anchored task planning (paper Sec. III-A.3-4, Fig. 3, Algorithm 1).

A fixed ``domain.pddl``; a :class:`TaskSpec` (objects, detector phrases, goal) from an
instruction; ``problem.pddl`` rendered with ``:init`` = S_t; Fast Downward (``seq-sat-lama-2011``)
as the planner of record; receding-horizon execution of the first action only.
"""

from __future__ import annotations

from anchor.planning.domain import ACTION_COSTS as ACTION_COSTS
from anchor.planning.domain import ACTIONS as ACTIONS
from anchor.planning.domain import PREDICATES as PREDICATES
from anchor.planning.domain import domain_text as domain_text
from anchor.planning.fast_downward import FastDownwardPlanner as FastDownwardPlanner
from anchor.planning.generators import LLMProblemGenerator as LLMProblemGenerator
from anchor.planning.generators import ProblemGenerator as ProblemGenerator
from anchor.planning.generators import TemplateProblemGenerator as TemplateProblemGenerator
from anchor.planning.planner import CandidatePlan as CandidatePlan
from anchor.planning.planner import PlanCheck as PlanCheck
from anchor.planning.planner import PlannedAction as PlannedAction
from anchor.planning.planner import Planner as Planner
from anchor.planning.planner import PlanResult as PlanResult
from anchor.planning.planner import PlanStatus as PlanStatus
from anchor.planning.planner import SearchOutcome as SearchOutcome
from anchor.planning.receding import ActionExecutor as ActionExecutor
from anchor.planning.receding import ActionOutcome as ActionOutcome
from anchor.planning.receding import CycleRecord as CycleRecord
from anchor.planning.receding import CycleTimings as CycleTimings
from anchor.planning.receding import DefaultRecovery as DefaultRecovery
from anchor.planning.receding import DriverResult as DriverResult
from anchor.planning.receding import DriverStatus as DriverStatus
from anchor.planning.receding import RecedingHorizonDriver as RecedingHorizonDriver
from anchor.planning.receding import RecoveryDecision as RecoveryDecision
from anchor.planning.receding import RecoveryHook as RecoveryHook
from anchor.planning.receding import ReplanKind as ReplanKind
from anchor.planning.receding import StateSource as StateSource
from anchor.planning.render import ProblemText as ProblemText
from anchor.planning.render import render_problem as render_problem
from anchor.planning.search import ReferencePlanner as ReferencePlanner
from anchor.planning.spec import TaskObject as TaskObject
from anchor.planning.spec import TaskSpec as TaskSpec
from anchor.planning.validate import ProblemValidationError as ProblemValidationError
from anchor.planning.validate import parse_problem_reply as parse_problem_reply
from anchor.planning.validate import validate_plan as validate_plan

render = render_problem
"""Alias of :func:`render_problem`."""
