"""Fast Downward (``seq-sat-lama-2011``) as the planner of record (paper Sec. III-A.4).

Per call, the PDDL task is translated to SAS+ **in this interpreter** with the installed
``fast_downward.translate`` package (the domain is parsed once), and only the C++ search binary
that ``up-fast-downward`` ships is started as a child process: no Python interpreter start-up per
call. The child runs in its own process group with an address-space limit and a CPU-time
backstop (applied before it reads its input); on timeout or error the whole group is killed and
reaped. Every ``plan*`` file the anytime search wrote (``plan.1``, ``plan.2``, ... or ``plan``)
is read; plans cut short by the kill (no cost trailer) are discarded.

Limitations: the in-process translation is serialised by a lock, temporarily redirects
``sys.stdout`` (the translator prints its log), and is not covered by the time and memory
limits, which bound only the search process (translating the anchor domain takes milliseconds).
"""

from __future__ import annotations

import contextlib
import copy
import importlib
import importlib.util
import io
import math
import os
import re
import resource
import select
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from types import MappingProxyType, ModuleType

from anchor.errors import (
    AnchorDependencyError,
    AnchorParseError,
    AnchorPlanningError,
    AnchorValueError,
)
from anchor.planning.domain import domain_text
from anchor.planning.planner import Planner
from anchor.planning.plans import (
    CandidatePlan,
    PlannedAction,
    PlanStatus,
    PlanValidator,
    SearchOutcome,
)
from anchor.planning.render import ProblemText

__all__ = ["LAMA_2011_FIRST", "LAMA_2011_NON_UNIT", "LAMA_2011_UNIT", "FastDownwardPlanner"]

_LM = "landmark_sum(lm_reasonable_orders_hps(lm_rhw()),pref=true)"
LAMA_2011_UNIT = (
    f"let(hlm, {_LM},let(hff, ff(),iterated(["
    "lazy_greedy([hff,hlm],preferred=[hff,hlm]),"
    "lazy_wastar([hff,hlm],preferred=[hff,hlm],w=5),"
    "lazy_wastar([hff,hlm],preferred=[hff,hlm],w=3),"
    "lazy_wastar([hff,hlm],preferred=[hff,hlm],w=2),"
    "lazy_wastar([hff,hlm],preferred=[hff,hlm],w=1)],repeat_last=true)))"
)
"""The ``seq-sat-lama-2011`` search for unit-cost tasks (Richter, Westphal & Helmert 2011)."""

LAMA_2011_NON_UNIT = (
    f"let(hlm1, eval_modify_costs({_LM},cost_type=one),"
    "let(hff1, eval_modify_costs(ff(),cost_type=one),"
    f"let(hlm2, eval_modify_costs({_LM},cost_type=plusone),"
    "let(hff2, eval_modify_costs(ff(),cost_type=plusone),iterated(["
    "lazy_greedy([hff1,hlm1],preferred=[hff1,hlm1],cost_type=one,reopen_closed=false),"
    "lazy_greedy([hff2,hlm2],preferred=[hff2,hlm2],reopen_closed=false),"
    "lazy_wastar([hff2,hlm2],preferred=[hff2,hlm2],w=5),"
    "lazy_wastar([hff2,hlm2],preferred=[hff2,hlm2],w=3),"
    "lazy_wastar([hff2,hlm2],preferred=[hff2,hlm2],w=2),"
    "lazy_wastar([hff2,hlm2],preferred=[hff2,hlm2],w=1)],repeat_last=true)))))"
)
"""The ``seq-sat-lama-2011`` search for tasks with action costs (the anchor domain's case)."""

LAMA_2011_FIRST = (
    f"let(hlm, eval_modify_costs({_LM},cost_type=one),"
    "let(hff, eval_modify_costs(ff(),cost_type=one),"
    "lazy_greedy([hff,hlm],preferred=[hff,hlm],cost_type=one,reopen_closed=false)))"
)
"""The first iteration of ``seq-sat-lama-2011`` alone: stop at the first plan."""

_EXIT_UNSOLVABLE = frozenset({10, 11})
_EXIT_INCOMPLETE = 12
_EXIT_OOM = frozenset({1, 20, 22, 24})
_EXIT_TIMEOUT = frozenset({2, 3, 21, 23})
_PLAN_FILE = re.compile(r"^plan(?:\.(\d+))?$")
_COST_LINE = re.compile(r"^;\s*cost\s*=\s*(\d+(?:\.\d+)?)")
_TRANSLATE_LOCK = threading.Lock()


def _import(module: str, package: str) -> ModuleType:
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise AnchorDependencyError(
            f"{module!r} is missing; FastDownwardPlanner needs it: pip install {package}"
        ) from exc


def default_downward_binary() -> Path:
    """The search binary that ``up-fast-downward`` installs.

    Raises:
        AnchorDependencyError: ``up-fast-downward`` is not installed.
        AnchorPlanningError: The package is there but the binary is missing or not executable.
    """
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is None or spec.origin is None:
        raise AnchorDependencyError(
            "Fast Downward is missing; FastDownwardPlanner needs it: pip install up-fast-downward"
        )
    binary = Path(spec.origin).parent / "downward" / "builds" / "release" / "bin" / "downward"
    if not os.access(binary, os.X_OK):
        raise AnchorPlanningError(
            f"the Fast Downward search binary {binary} is missing or not executable; "
            "reinstall it: pip install --force-reinstall up-fast-downward"
        )
    return binary


class _Translator:
    """Fast Downward's translator, run in-process on a domain parsed once."""

    def __init__(self) -> None:
        self._lisp = _import("fast_downward.translate.pddl_parser.lisp_parser", "up-fast-downward")
        self._parsing = _import(
            "fast_downward.translate.pddl_parser.parsing_functions", "up-fast-downward"
        )
        self._normalize = _import("fast_downward.translate.normalize", "up-fast-downward")
        self._main = _import("fast_downward.translate.main", "up-fast-downward")
        options = _import("fast_downward.translate.options", "up-fast-downward")
        if options.options is None:
            options.set_options(["domain.pddl", "problem.pddl"])
        self._domain = self._lisp.parse_nested_list(domain_text().splitlines(keepends=True))

    def translate(self, problem_text: str) -> tuple[str, bool]:
        """SAS+ text for the problem, and whether every operator costs 1 (unit cost)."""
        with _TRANSLATE_LOCK, contextlib.redirect_stdout(io.StringIO()):
            problem = self._lisp.parse_nested_list(problem_text.splitlines(keepends=True))
            task = self._parsing.parse_task(copy.deepcopy(self._domain), problem)
            self._normalize.normalize(task)
            sas_task = self._main.pddl_to_sas(task)
        out = io.StringIO()
        sas_task.output(out)
        unit = not sas_task.metric or all(op.cost == 1 for op in sas_task.operators)
        return out.getvalue(), unit


_TRANSLATOR: _Translator | None = None


def _translator() -> _Translator:
    global _TRANSLATOR
    if _TRANSLATOR is None:
        _TRANSLATOR = _Translator()
    return _TRANSLATOR


def _limit_child(pid: int, memory_bytes: int, cpu_s: int) -> None:
    """Cap the child's address space and CPU time (applied before it receives its input)."""
    with contextlib.suppress(ProcessLookupError, PermissionError, OSError):
        resource.prlimit(pid, resource.RLIMIT_AS, (memory_bytes, memory_bytes))
        resource.prlimit(pid, resource.RLIMIT_CPU, (cpu_s, cpu_s + 1))


_PIPE_SAFE_BYTES = 60_000
"""Inputs up to this size fit a pipe's buffer (64 KiB on Linux): writing them cannot block."""


def _feed_and_wait(proc: subprocess.Popen[bytes], data: bytes, timeout_s: float) -> None:
    """``proc.communicate(data, timeout=timeout_s)``, waking as soon as the child exits.

    ``communicate`` waits for the exit by polling with sleeps that double up to 50 ms, which
    overshoots a 20 ms search by up to ~10 ms; a pidfd (Linux >= 5.3) becomes readable at the
    exit itself. Large inputs, or no pidfd support, fall back to ``communicate``.

    Raises:
        subprocess.TimeoutExpired: The child is still running after ``timeout_s``.
        BrokenPipeError: The child exited before reading its input.
    """
    pidfd_open = getattr(os, "pidfd_open", None)
    if pidfd_open is None or len(data) > _PIPE_SAFE_BYTES or proc.stdin is None:
        proc.communicate(data, timeout=timeout_s)
        return
    try:
        fd = pidfd_open(proc.pid)
    except OSError:
        proc.communicate(data, timeout=timeout_s)
        return
    try:
        proc.stdin.write(data)
        proc.stdin.close()
        ready, _, _ = select.select([fd], [], [], timeout_s)
        if not ready:
            raise subprocess.TimeoutExpired(proc.args, timeout_s)
        proc.wait()
    finally:
        os.close(fd)


def _kill_group(proc: subprocess.Popen[bytes], grace_s: float) -> None:
    """Stop the child's process group (SIGTERM, then SIGKILL after ``grace_s``) and reap it.

    The group id is only signalled while its leader is still unreaped, so it cannot have been
    reused by an unrelated process.
    """
    if proc.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=grace_s)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def read_plan_files(directory: Path, start_ns: int | None = None) -> tuple[CandidatePlan, ...]:
    """Every complete plan Fast Downward wrote in ``directory``, in the order found.

    Reads ``plan`` and ``plan.N`` alike (the anytime search numbers its plans). A file without
    the ``; cost = ...`` trailer was cut short and is skipped. ``found_after_s`` comes from the
    file's modification time, so it is only as fine as the file system's timestamps.
    """
    found: list[tuple[int, CandidatePlan]] = []
    for path in directory.iterdir():
        match = _PLAN_FILE.match(path.name)
        if match is None:
            continue
        lines = path.read_text(encoding="ascii", errors="replace").splitlines()
        actions: list[PlannedAction] = []
        cost: float | None = None
        for line in lines:
            stripped = line.strip()
            if not stripped:
                continue
            cost_match = _COST_LINE.match(stripped)
            if cost_match:
                cost = float(cost_match.group(1))
            elif not stripped.startswith(";"):
                try:
                    actions.append(PlannedAction.parse(stripped))
                except AnchorParseError:
                    cost = None
                    break
        if cost is None:
            continue
        found_after = None
        if start_ns is not None:
            found_after = max(0.0, (path.stat().st_mtime_ns - start_ns) / 1e9)
        found.append((int(match.group(1) or 0), CandidatePlan(tuple(actions), cost, found_after)))
    return tuple(c for _, c in sorted(found, key=lambda item: item[0]))


class FastDownwardPlanner(Planner):
    """Fast Downward with ``seq-sat-lama-2011``: all candidates within a budget, cheapest wins.

    Args:
        time_budget_s: Wall-clock budget of one search [s]. The anytime search is stopped when
            it runs out; the plans found until then are the candidates Pi_t.
        memory_limit_mb: Address-space limit of the search process [MiB].
        anytime: Run every LAMA 2011 iteration (plan improvement); ``False`` stops at the first
            plan (LAMA's first iteration only), the fastest answer.
        search: A Fast Downward ``--search`` expression replacing LAMA 2011 (experts only).
        downward: Path of the search binary; defaults to the one ``up-fast-downward`` installs.
        grace_s: How long a stopped search may take to exit before SIGKILL [s].
        cache_size: Plan-cache capacity (problems, by hash); 0 disables it.
        validate: Validate the chosen plan with unified-planning's sequential plan validator.
        validator: A replacement plan validator.
        eliminate_redundant: Also consider each plan with its redundant actions removed.

    Raises:
        AnchorValueError: A budget or limit is not a positive finite number.
        AnchorDependencyError: ``up-fast-downward`` (binary and translator) is not installed.
    """

    def __init__(
        self,
        *,
        time_budget_s: float = 1.0,
        memory_limit_mb: int = 2048,
        anytime: bool = True,
        search: str | None = None,
        downward: str | os.PathLike[str] | None = None,
        grace_s: float = 0.1,
        cache_size: int = 256,
        validate: bool = True,
        validator: PlanValidator | None = None,
        eliminate_redundant: bool = True,
    ) -> None:
        super().__init__(
            cache_size=cache_size,
            validate=validate,
            validator=validator,
            eliminate_redundant=eliminate_redundant,
        )
        for name, value in (("time_budget_s", time_budget_s), ("grace_s", grace_s)):
            if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise AnchorValueError(
                    f"{name} must be a positive number of seconds, got {value!r}"
                )
        if not isinstance(memory_limit_mb, int) or memory_limit_mb < 64:
            raise AnchorValueError(
                f"memory_limit_mb must be an int >= 64 (MiB), got {memory_limit_mb!r}"
            )
        self.time_budget_s = float(time_budget_s)
        self.memory_limit_mb = memory_limit_mb
        self.anytime = bool(anytime)
        self.search = search
        self.grace_s = float(grace_s)
        self.downward = Path(downward) if downward is not None else default_downward_binary()
        if not os.access(self.downward, os.X_OK):
            raise AnchorPlanningError(
                f"Fast Downward binary {self.downward} is missing or not executable"
            )
        _translator()
        self.last_search_pid: int | None = None
        """Process id (and process-group id) of the most recent search child."""

    def _search_expression(self, unit_cost: bool) -> str:
        if self.search is not None:
            return self.search
        if not self.anytime:
            return LAMA_2011_FIRST
        return LAMA_2011_UNIT if unit_cost else LAMA_2011_NON_UNIT

    def _solve(self, problem: ProblemText) -> SearchOutcome:
        t0 = time.perf_counter()
        try:
            sas, unit_cost = _translator().translate(problem.text)
        except (Exception, SystemExit) as exc:
            return SearchOutcome(
                PlanStatus.ERROR,
                timings={"translate_s": time.perf_counter() - t0},
                message=f"translator failed: {type(exc).__name__}: {exc}",
            )
        t1 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="anchor-fd-") as tmp:
            directory = Path(tmp)
            status, message, returncode, start_ns = self._run_search(directory, sas, unit_cost)
            t2 = time.perf_counter()
            candidates = read_plan_files(directory, start_ns)
        timings: dict[str, float] = {"translate_s": t1 - t0, "search_s": t2 - t1}
        if candidates:
            status = PlanStatus.SOLVED
        elif status is PlanStatus.SOLVED:
            status, message = PlanStatus.ERROR, f"exit code {returncode} but no plan file"
        return SearchOutcome(status, candidates, MappingProxyType(timings), message)

    def _run_search(
        self, directory: Path, sas: str, unit_cost: bool
    ) -> tuple[PlanStatus, str, int, int]:
        memory = self.memory_limit_mb * 2**20
        cpu = math.ceil(self.time_budget_s) + 2
        command = [
            str(self.downward),
            "--search",
            self._search_expression(unit_cost),
            "--internal-plan-file",
            str(directory / "plan"),
        ]
        with open(directory / "search.log", "wb") as log:
            start_ns = time.time_ns()
            try:
                proc = subprocess.Popen(
                    command,
                    stdin=subprocess.PIPE,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    cwd=directory,
                    start_new_session=True,
                )
            except OSError as exc:
                raise AnchorPlanningError(
                    f"cannot start Fast Downward {command[0]}: {exc}"
                ) from exc
            self.last_search_pid = proc.pid
            timed_out = False
            try:
                # Limits first: the search cannot allocate before it has read its input.
                _limit_child(proc.pid, memory, cpu)
                _feed_and_wait(proc, sas.encode("ascii"), self.time_budget_s)
            except subprocess.TimeoutExpired:
                timed_out = True
            except BrokenPipeError:
                pass  # the search died early; its exit code says why
            finally:
                _kill_group(proc, self.grace_s)
                if proc.stdin is not None:
                    with contextlib.suppress(OSError):
                        proc.stdin.close()
        code = proc.returncode
        if timed_out:
            return PlanStatus.TIMEOUT, f"time budget {self.time_budget_s} s reached", code, start_ns
        if code == 0:
            return PlanStatus.SOLVED, "", code, start_ns
        if code in _EXIT_UNSOLVABLE:
            return PlanStatus.UNSOLVABLE, "Fast Downward proved the task unsolvable", code, start_ns
        if code == _EXIT_INCOMPLETE:
            return (
                PlanStatus.UNSOLVABLE,
                "the search space was exhausted without a plan",
                code,
                start_ns,
            )
        if code in _EXIT_TIMEOUT or code == -signal.SIGXCPU:
            return (
                PlanStatus.TIMEOUT,
                f"Fast Downward ran out of time (exit {code})",
                code,
                start_ns,
            )
        if code in _EXIT_OOM:
            return (
                PlanStatus.ERROR,
                f"Fast Downward ran out of memory (limit {self.memory_limit_mb} MiB, exit {code})",
                code,
                start_ns,
            )
        tail = (directory / "search.log").read_text(errors="replace")[-400:]
        return (
            PlanStatus.ERROR,
            f"Fast Downward failed with exit code {code}: {tail}",
            code,
            start_ns,
        )
