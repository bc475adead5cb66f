"""An OpenAI-compatible chat-completions :class:`~anchor.interfaces.LanguageModel` (extra ``llm``).

Works with any server speaking ``POST {base_url}/chat/completions`` (a hosted model, vLLM,
llama.cpp, Ollama's OpenAI endpoint). Base URL, model and key come from the arguments or the
environment (``ANCHOR_LLM_BASE_URL`` / ``OPENAI_BASE_URL``, ``ANCHOR_LLM_MODEL`` /
``OPENAI_MODEL``, ``ANCHOR_LLM_API_KEY`` / ``OPENAI_API_KEY``). Timeouts, HTTP errors and
malformed responses become :mod:`anchor.errors` exceptions; 429 and 5xx responses and connection
failures are retried with a fixed exponential back-off.
"""

from __future__ import annotations

import json
import math
import os
import time
from typing import Any

from anchor.errors import AnchorAdapterError, AnchorTimeoutError, AnchorValueError, require
from anchor.interfaces import LanguageModel

__all__ = ["OpenAIChatModel"]

_RETRY_STATUS = frozenset({408, 409, 429, 500, 502, 503, 504})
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
        for attempt in range(self.max_retries + 1):
            if attempt:
                time.sleep(self.backoff_s * 2 ** (attempt - 1))
            try:
                response = httpx.post(url, json=body, headers=self._headers, timeout=self.timeout_s)
            except httpx.TimeoutException:
                last = f"timed out after {self.timeout_s} s"
                continue
            except httpx.HTTPError as exc:
                last = f"{type(exc).__name__}: {exc}"
                continue
            if response.status_code in _RETRY_STATUS:
                last = f"HTTP {response.status_code}: {response.text[:200]!r}"
                continue
            if response.status_code != 200:
                raise AnchorAdapterError(
                    f"language model at {url} answered HTTP {response.status_code}: "
                    f"{response.text[:200]!r}"
                )
            return self._content(url, response.text)
        tries = self.max_retries + 1
        if last.startswith("timed out"):
            raise AnchorTimeoutError(f"language model at {url} {last} ({tries} attempt(s))")
        raise AnchorAdapterError(f"language model at {url} failed {tries} time(s); last: {last}")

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
