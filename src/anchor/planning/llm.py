"""An OpenAI-compatible chat-completions :class:`~anchor.interfaces.LanguageModel` (extra ``llm``).

Works with any server speaking ``POST {base_url}/chat/completions`` (a hosted model, vLLM,
llama.cpp, Ollama's OpenAI endpoint). Base URL, model and key come from the arguments or the
environment (``ANCHOR_LLM_BASE_URL`` / ``OPENAI_BASE_URL``, ``ANCHOR_LLM_MODEL`` /
``OPENAI_MODEL``, ``ANCHOR_LLM_API_KEY`` / ``OPENAI_API_KEY``). Timeouts, HTTP errors and
malformed responses become :mod:`anchor.errors` exceptions; 429 and 5xx responses and connection
failures are retried with a fixed exponential back-off, or after the server's ``Retry-After``
on 429/503 (up to ``max_retry_after_s``). Every request has one deadline, ``timeout_s``, for
connecting and receiving the whole body (a server trickling bytes cannot stall it), and a body
larger than ``max_response_bytes`` is refused unread.
"""

from __future__ import annotations

import email.utils
import json
import math
import os
import time
from typing import Any

from anchor.errors import AnchorAdapterError, AnchorTimeoutError, AnchorValueError, require
from anchor.interfaces import LanguageModel

__all__ = ["OpenAIChatModel"]

_RETRY_STATUS = frozenset({408, 409, 429, 500, 502, 503, 504})
_RETRY_AFTER_STATUS = frozenset({429, 503})
SYSTEM_PROMPT = (
    "You translate household instructions into PDDL problem files for a fixed domain. "
    "Reply only in the requested format."
)
"""The system message sent before every prompt."""


def _env(*names: str) -> str | None:
    for name in names:
        value = os.environ.get(name)
        if value:
            return value
    return None


class OpenAIChatModel(LanguageModel):
    """A chat-completions endpoint as a :class:`~anchor.interfaces.LanguageModel`.

    Args:
        base_url: API root, e.g. ``"https://api.openai.com/v1"`` or ``"http://127.0.0.1:8000/v1"``.
        model: Model name sent in the request.
        api_key: Bearer token; optional for local servers.
        timeout_s: Per-request timeout [s] (connect, read and write).
        max_retries: Extra attempts after a timeout, a connection error, 429 or 5xx.
        backoff_s: First back-off delay [s]; doubles per retry.
        temperature: Sampling temperature (0 for the most repeatable replies).
        max_tokens: Reply length cap sent to the server.
        max_retry_after_s: Longest ``Retry-After`` honoured [s]; a longer one fails at once.
        max_response_bytes: Largest response body read [bytes].

    Raises:
        AnchorValueError: No base URL or model given and none in the environment, or a bad
            timeout / retry count.
        AnchorDependencyError: ``httpx`` is missing (``pip install 'anchor-robotics[llm]'``).
    """

    def __init__(
        self,
        *,
        base_url: str | None = None,
        model: str | None = None,
        api_key: str | None = None,
        timeout_s: float = 60.0,
        max_retries: int = 2,
        backoff_s: float = 0.5,
        temperature: float = 0.0,
        max_tokens: int = 1024,
        max_retry_after_s: float = 30.0,
        max_response_bytes: int = 1_000_000,
    ) -> None:
        self._httpx = require("httpx", "llm")
        url = base_url or _env("ANCHOR_LLM_BASE_URL", "OPENAI_BASE_URL")
        if not url:
            raise AnchorValueError(
                "no language-model base URL: pass base_url= (e.g. 'https://api.openai.com/v1') "
                "or set ANCHOR_LLM_BASE_URL"
            )
        if not url.startswith(("http://", "https://")):
            raise AnchorValueError(f"base_url must start with http:// or https://, got {url!r}")
        name = model or _env("ANCHOR_LLM_MODEL", "OPENAI_MODEL")
        if not name:
            raise AnchorValueError(
                "no language-model name: pass model= (e.g. 'gpt-4o-mini') or set ANCHOR_LLM_MODEL"
            )
        if not isinstance(timeout_s, int | float) or not math.isfinite(timeout_s) or timeout_s <= 0:
            raise AnchorValueError(
                f"timeout_s must be a positive number of seconds, got {timeout_s!r}"
            )
        if not isinstance(max_retries, int) or max_retries < 0:
            raise AnchorValueError(f"max_retries must be an int >= 0, got {max_retries!r}")
        self.base_url = url.rstrip("/")
        self.model = name
        self.timeout_s = float(timeout_s)
        self.max_retries = max_retries
        self.backoff_s = float(backoff_s)
        self.temperature = float(temperature)
        self.max_tokens = int(max_tokens)
        if not (math.isfinite(max_retry_after_s) and max_retry_after_s >= 0):
            raise AnchorValueError(
                f"max_retry_after_s must be a finite number of seconds >= 0, got {max_retry_after_s!r}"
            )
        if not isinstance(max_response_bytes, int) or max_response_bytes < 1:
            raise AnchorValueError(
                f"max_response_bytes must be an int >= 1, got {max_response_bytes!r}"
            )
        self.max_retry_after_s = float(max_retry_after_s)
        self.max_response_bytes = max_response_bytes
        key = api_key or _env("ANCHOR_LLM_API_KEY", "OPENAI_API_KEY")
        self._headers = {"Content-Type": "application/json"}
        if key:
            self._headers["Authorization"] = f"Bearer {key}"

    def complete(self, prompt: str) -> str:
        """Send ``prompt`` as the user message and return the reply text.

        Raises:
            AnchorTimeoutError: Every attempt timed out.
            AnchorAdapterError: An HTTP error (after retries for 429/5xx), a connection failure,
                or a response that is not a chat completion with text content.
        """
        if not isinstance(prompt, str):
            raise AnchorValueError(f"prompt must be text, got {type(prompt).__name__}")
        httpx = self._httpx
        body = {
            "model": self.model,
            "messages": [
                {"role": "system", "content": SYSTEM_PROMPT},
                {"role": "user", "content": prompt},
            ],
            "temperature": self.temperature,
            "max_tokens": self.max_tokens,
        }
        url = f"{self.base_url}/chat/completions"
        last = ""
        delay = 0.0
        for attempt in range(self.max_retries + 1):
            if attempt:
                time.sleep(delay or self.backoff_s * 2 ** (attempt - 1))
            delay = 0.0
            try:
                status, headers, text = self._post(url, body)
            except httpx.TimeoutException:
                last = f"timed out after {self.timeout_s} s"
                continue
            except httpx.HTTPError as exc:
                last = f"{type(exc).__name__}: {str(exc)[:200]}"
                continue
            if status in _RETRY_STATUS:
                last = f"HTTP {status}: {text[:200]!r}"
                if status in _RETRY_AFTER_STATUS and headers.get("retry-after"):
                    delay = self._retry_after(url, status, headers["retry-after"])
                continue
            if status != 200:
                raise AnchorAdapterError(
                    f"language model at {url} answered HTTP {status}: {text[:200]!r}"
                )
            return self._content(url, text)
        tries = self.max_retries + 1
        if last.startswith("timed out"):
            raise AnchorTimeoutError(f"language model at {url} {last} ({tries} attempt(s))")
        raise AnchorAdapterError(f"language model at {url} failed {tries} time(s); last: {last}")

    def _post(self, url: str, body: dict[str, Any]) -> tuple[int, Any, str]:
        """POST ``body``; the status, headers and body text, within one ``timeout_s`` deadline.

        Raises:
            httpx.TimeoutException: The deadline passed (connecting, waiting or reading).
            AnchorAdapterError: The body is larger than ``max_response_bytes``.
        """
        httpx = self._httpx
        deadline = time.monotonic() + self.timeout_s
        with httpx.stream(
            "POST", url, json=body, headers=self._headers, timeout=self.timeout_s
        ) as response:
            declared = response.headers.get("content-length", "")
            if declared.isdigit() and int(declared) > self.max_response_bytes:
                raise AnchorAdapterError(
                    f"language model at {url} sent {declared} bytes; at most "
                    f"{self.max_response_bytes} are read"
                )
            chunks: list[bytes] = []
            size = 0
            for chunk in response.iter_bytes():
                size += len(chunk)
                if size > self.max_response_bytes:
                    raise AnchorAdapterError(
                        f"language model at {url} sent more than {self.max_response_bytes} bytes"
                    )
                if time.monotonic() > deadline:
                    raise httpx.ReadTimeout(f"no complete response within {self.timeout_s} s")
                chunks.append(chunk)
            text = b"".join(chunks).decode(response.encoding or "utf-8", errors="replace")
            return response.status_code, response.headers, text

    def _retry_after(self, url: str, status: int, value: str) -> float:
        """Seconds to wait per a ``Retry-After`` header (delta-seconds or an HTTP date).

        Raises:
            AnchorAdapterError: The server asks for more than ``max_retry_after_s``.
        """
        value = value.strip()
        if value.isdigit():
            seconds = float(value)
        else:
            try:
                when = email.utils.parsedate_to_datetime(value)
            except (TypeError, ValueError):
                return 0.0  # unparsable: fall back to the back-off
            seconds = max(0.0, when.timestamp() - time.time())
        if seconds > self.max_retry_after_s:
            raise AnchorAdapterError(
                f"language model at {url} answered HTTP {status} with Retry-After {value[:40]!r} "
                f"({seconds:.0f} s), more than max_retry_after_s={self.max_retry_after_s:g} s"
            )
        return seconds

    @staticmethod
    def _content(url: str, text: str) -> str:
        try:
            data: Any = json.loads(text)
            content = data["choices"][0]["message"]["content"]
        except (json.JSONDecodeError, KeyError, IndexError, TypeError) as exc:
            raise AnchorAdapterError(
                f"language model at {url} sent a response that is not a chat completion "
                f"({type(exc).__name__}): {text[:200]!r}"
            ) from exc
        if not isinstance(content, str):
            raise AnchorAdapterError(
                f"language model at {url} sent non-text content: {type(content).__name__}"
            )
        return content
