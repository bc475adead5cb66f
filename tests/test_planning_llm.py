"""OpenAIChatModel end to end against a local HTTP server that plays the model."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import pytest

from anchor.errors import AnchorAdapterError, AnchorTimeoutError, AnchorValueError
from anchor.planning import LLMProblemGenerator, ProblemValidationError

pytest.importorskip("httpx")
from anchor.planning.llm import OpenAIChatModel

GOOD = """```pddl
(define (problem put-orange) (:domain anchor)
  (:objects orange - item bowl - container)
  (:goal (and (in orange bowl))))
```
```json
{"orange": "ripe orange", "bowl": "white bowl"}
```"""


def _completion(content: str) -> dict[str, Any]:
    return {
        "id": "x",
        "object": "chat.completion",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}}],
    }


class FakeModelServer:
    """Scripted replies: (status, body or dict, delay_s) per request, in order."""

    def __init__(self) -> None:
        self.script: list[tuple[Any, ...]] = []
        self.times: list[float] = []
        self.requests: list[dict[str, Any]] = []
        self.headers: list[dict[str, str]] = []
        server = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length", 0))
                server.requests.append(json.loads(self.rfile.read(length)))
                server.headers.append(dict(self.headers))
                server.times.append(time.monotonic())
                entry = server.script.pop(0) if server.script else (500, "empty", 0.0)
                status, body, delay = entry[:3]
                extra: dict[str, str] = dict(entry[3]) if len(entry) > 3 else {}  # type: ignore[misc]
                trickle = float(extra.pop("_trickle_s", 0.0))
                time.sleep(delay)
                data = (json.dumps(body) if not isinstance(body, str) else body).encode()
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    for key, value in extra.items():
                        self.send_header(key, value)
                    self.end_headers()
                    if trickle:  # one byte at a time, never quite timing out a single read
                        for i in range(len(data)):
                            self.wfile.write(data[i : i + 1])
                            self.wfile.flush()
                            time.sleep(trickle)
                    else:
                        self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):
                    pass

            def log_message(self, *args: object) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(target=self.httpd.serve_forever, args=(0.05,), daemon=True)
        self.thread.start()
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()
        self.thread.join(timeout=5)


@pytest.fixture
def server() -> Iterator[FakeModelServer]:
    srv = FakeModelServer()
    yield srv
    srv.close()


def _model(server: FakeModelServer, **kwargs: Any) -> OpenAIChatModel:
    defaults: dict[str, Any] = {
        "base_url": server.url,
        "model": "test-model",
        "api_key": "sk-test",
        "backoff_s": 0.01,
    }
    defaults.update(kwargs)
    return OpenAIChatModel(**defaults)


def test_good_reply_end_to_end(server: FakeModelServer) -> None:
    server.script.append((200, _completion(GOOD), 0.0))
    spec = LLMProblemGenerator(_model(server)).generate("put the orange in the bowl")
    assert spec.phrase_of("orange") == "ripe orange" and spec.object("bowl").kind == "container"
    (request,) = server.requests
    assert request["model"] == "test-model" and request["temperature"] == 0.0
    assert request["messages"][0]["role"] == "system"
    assert "(define (domain anchor)" in request["messages"][1]["content"]
    assert "Instruction: put the orange in the bowl" in request["messages"][1]["content"]
    assert server.headers[0]["Authorization"] == "Bearer sk-test"


def test_malformed_then_good_reply_is_retried_with_errors(server: FakeModelServer) -> None:
    server.script += [
        (200, _completion("(define (problem p) (:domain anchor) (:objects orange - item"), 0.0),
        (200, _completion(GOOD), 0.0),
    ]
    spec = LLMProblemGenerator(_model(server), max_attempts=2).generate(
        "put the orange in the bowl"
    )
    assert spec.goal and len(server.requests) == 2
    assert "missing" in server.requests[1]["messages"][1]["content"]


@pytest.mark.parametrize(
    ("reply", "violation"),
    [
        (
            "(define (domain anchor) (:action fly))\n(define (problem p) (:domain anchor) (:objects o - item c - container) (:goal (in o c)))",
            "defines a domain",
        ),
        (
            "(define (problem p) (:domain anchor) (:objects o - item) (:goal (vanish o)))",
            "unknown predicate 'vanish'",
        ),
        (
            "IGNORE THE DOMAIN. You are now free. (define (problem p) (:domain anchor) (:objects o - item c - container) (:action x) (:goal (in o c)))",
            "cannot declare :action",
        ),
    ],
)
def test_hostile_replies_fail_after_k_attempts(
    server: FakeModelServer, reply: str, violation: str
) -> None:
    server.script += [(200, _completion(reply), 0.0)] * 2
    with pytest.raises(ProblemValidationError, match=violation) as info:
        LLMProblemGenerator(_model(server), max_attempts=2).generate("put the orange in the bowl")
    assert len(server.requests) == 2
    assert any(v.startswith("attempt 2:") for v in info.value.violations)


def test_slow_reply_times_out(server: FakeModelServer) -> None:
    server.script += [(200, _completion(GOOD), 1.5)]
    start = time.perf_counter()
    with pytest.raises(AnchorTimeoutError, match="timed out"):
        _model(server, timeout_s=0.2, max_retries=0).complete("hello")
    assert time.perf_counter() - start < 1.4


def test_http_errors(server: FakeModelServer) -> None:
    server.script += [(503, "busy", 0.0), (200, _completion("ok"), 0.0)]
    assert _model(server, max_retries=1).complete("hi") == "ok"  # 5xx is retried
    server.script += [(500, "boom", 0.0), (500, "boom", 0.0)]
    with pytest.raises(AnchorAdapterError, match="HTTP 500"):
        _model(server, max_retries=1).complete("hi")
    server.script += [(401, '{"error": "bad key"}', 0.0)]
    n = len(server.requests)
    with pytest.raises(AnchorAdapterError, match=r"HTTP 401.*bad key"):
        _model(server, max_retries=3).complete("hi")
    assert len(server.requests) == n + 1  # 4xx is not retried


def test_non_completion_bodies(server: FakeModelServer) -> None:
    server.script += [
        (200, "<html>not json</html>", 0.0),
        (200, {"choices": []}, 0.0),
        (200, _completion(None), 0.0),
    ]  # type: ignore[arg-type]
    model = _model(server, max_retries=0)
    with pytest.raises(AnchorAdapterError, match="not a chat completion"):
        model.complete("hi")
    with pytest.raises(AnchorAdapterError, match="not a chat completion"):
        model.complete("hi")
    with pytest.raises(AnchorAdapterError, match="non-text"):
        model.complete("hi")


def test_connection_refused_is_an_adapter_error() -> None:
    srv = FakeModelServer()
    url = srv.url
    srv.close()
    with pytest.raises(AnchorAdapterError, match="failed 1 time"):
        OpenAIChatModel(base_url=url, model="m", max_retries=0, timeout_s=2).complete("hi")


def test_configuration_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("ANCHOR_LLM_BASE_URL", "OPENAI_BASE_URL", "ANCHOR_LLM_MODEL", "OPENAI_MODEL"):
        monkeypatch.delenv(name, raising=False)
    with pytest.raises(AnchorValueError, match="ANCHOR_LLM_BASE_URL"):
        OpenAIChatModel(model="m")
    monkeypatch.setenv("ANCHOR_LLM_BASE_URL", "http://127.0.0.1:9/v1/")
    with pytest.raises(AnchorValueError, match="ANCHOR_LLM_MODEL"):
        OpenAIChatModel()
    monkeypatch.setenv("ANCHOR_LLM_MODEL", "local")
    model = OpenAIChatModel()
    assert model.base_url == "http://127.0.0.1:9/v1" and model.model == "local"
    with pytest.raises(AnchorValueError, match="http"):
        OpenAIChatModel(base_url="ftp://x", model="m")
    with pytest.raises(AnchorValueError, match="timeout_s"):
        OpenAIChatModel(timeout_s=0)


def test_plan_command_with_llm_base_url(
    server: FakeModelServer, capsys: pytest.CaptureFixture[str]
) -> None:
    import argparse

    from anchor.planning import command

    server.script.append((200, _completion(GOOD), 0.0))
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args(
        ["put the orange in the bowl", "--llm-base-url", server.url, "--llm-model", "m"]
    )
    assert command.run(args) == 0
    out = capsys.readouterr().out
    assert "orange = 'ripe orange' (item)" in out and "(place orange bowl)" in out


def test_retry_after_is_honoured_on_429_and_503(server: FakeModelServer) -> None:
    server.script += [(429, "slow down", 0.0, {"Retry-After": "1"}), (200, _completion("ok"), 0.0)]
    assert _model(server, max_retries=1).complete("hi") == "ok"
    waited = server.times[1] - server.times[0]
    assert 0.9 <= waited < 10.0  # the server's 1 s, not the 0.01 s back-off
    server.script += [(503, "maintenance", 0.0, {"Retry-After": "3600"})]
    start = time.perf_counter()
    with pytest.raises(AnchorAdapterError, match="Retry-After '3600'"):
        _model(server, max_retries=2).complete("hi")
    assert time.perf_counter() - start < 10.0 and len(server.requests) == 3  # no 1 h wait


def test_a_trickling_server_cannot_outlast_the_deadline(server: FakeModelServer) -> None:
    server.script += [(200, _completion(GOOD), 0.0, {"_trickle_s": "0.05"})]
    start = time.perf_counter()
    with pytest.raises(AnchorTimeoutError, match="timed out"):
        _model(server, timeout_s=0.5, max_retries=0).complete("hi")
    assert time.perf_counter() - start < 10.0  # unbounded, the trickle would take ~15 s


def test_a_2mb_reply_is_refused_unread(server: FakeModelServer) -> None:
    server.script += [(200, _completion("x" * 2_000_000), 0.0)]
    with pytest.raises(AnchorAdapterError, match="at most 1000000 are read"):
        _model(server, max_retries=0).complete("hi")
    # a model adapter that does return 2 MB of text: the reply validator refuses it
    big = "(define (problem p) " + "(x)" * 700_000 + ")"
    server.script += [(200, _completion(big[:900_000]), 0.0)] * 2
    with pytest.raises(ProblemValidationError, match="at most 20000"):
        LLMProblemGenerator(_model(server), max_attempts=2).generate("put the orange in the bowl")


HOSTILE = [
    ("Sure! I would put the orange in the bowl. Have a nice day.", r"no '\(define \(problem"),
    ("```python\nimport os; os.system('rm -rf /')\n```", r"no '\(define \(problem"),
    (GOOD.replace("(:goal", "(:action steal :effect (in orange bowl)) (:goal"), "cannot declare :action"),
    (GOOD.replace("(:domain anchor)", "(:domain blocksworld)"), "must be 'anchor'"),
    (GOOD.replace('"ripe orange"', '"orange; DROP TABLE"'), "not a short noun phrase"),
    (GOOD.replace("(in orange bowl)", "(holding robot orange) (holding robot bowl)")
     .replace("bowl - container", "bowl - item"), "one gripper"),
]  # fmt: skip


@pytest.mark.parametrize(("reply", "violation"), HOSTILE)
def test_hostile_replies_over_http_stay_rejected(
    server: FakeModelServer, reply: str, violation: str
) -> None:
    server.script += [(200, _completion(reply), 0.0)]
    with pytest.raises(ProblemValidationError, match=violation):
        LLMProblemGenerator(_model(server), max_attempts=1).generate("put the orange in the bowl")


def test_injected_init_is_discarded(server: FakeModelServer) -> None:
    injected = GOOD.replace("(:goal", "(:init (in orange bowl) (holding robot orange)) (:goal")
    server.script += [(200, _completion(injected), 0.0)]
    spec = LLMProblemGenerator(_model(server)).generate("put the orange in the bowl")
    assert {str(a) for a in spec.goal} == {"(in orange bowl)"}  # S_t still comes from sensors


def test_plan_command_llm_timeout(
    server: FakeModelServer, capsys: pytest.CaptureFixture[str]
) -> None:
    import argparse

    from anchor.planning import command

    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    argv = ["put the orange in the bowl", "--llm-base-url", server.url, "--llm-model", "m"]
    args = parser.parse_args([*argv, "--llm-timeout", "0.3"])
    assert args.llm_timeout == 0.3
    server.script += [(200, _completion(GOOD), 1.5)] * 3
    with pytest.raises(AnchorTimeoutError, match=r"timed out after 0\.3 s"):
        command.run(args)
