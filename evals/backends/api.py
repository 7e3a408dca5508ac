"""The OpenAI-compatible API backend: POST /chat/completions, concurrent requests with
retries and backoff."""

from __future__ import annotations

import http.client
import json
import os
import random
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any
from urllib.parse import urlsplit

from common.errors import ConfigError
from evals.backends import Prompt, as_messages

ABORT_STATUS = (400, 401, 402, 403, 404)  # not worth retrying: stop the run


AUTH_STATUS = (401, 403)  # the key was refused: the run stops with a one-line message
MAX_RETRY_AFTER = 300.0  # seconds; a longer Retry-After is capped


class BackendError(Exception):
    """A request failure with an HTTP status code and a Retry-After delay, when there are."""

    def __init__(
        self, message: str, status_code: int | None = None, retry_after: float | None = None
    ) -> None:
        super().__init__(message)
        self.status_code = status_code
        self.retry_after = retry_after


def retry_after_seconds(value: str | None) -> float | None:
    """A Retry-After header (seconds or an HTTP date) as seconds from now, capped."""
    if not value:
        return None
    value = value.strip()
    try:
        seconds = float(value)
    except ValueError:
        from email.utils import parsedate_to_datetime

        try:
            when = parsedate_to_datetime(value)
        except (TypeError, ValueError):
            return None
        seconds = when.timestamp() - time.time()
    if seconds != seconds:  # NaN
        return None
    return min(max(seconds, 0.0), MAX_RETRY_AFTER)


def check_base_url(url: str) -> None:
    parts = urlsplit(url)
    if parts.scheme not in ("http", "https") or not parts.netloc:
        raise ConfigError(f"--base-url must be an http(s) URL, got {url!r}")
    if parts.username or parts.password or parts.query:
        raise ConfigError("--base-url may not carry credentials or a query; use --api-key-env")


class APIBackend:
    """POST /chat/completions with retries and exponential backoff; a 400-404 status stops the
    run (the remaining prompts become `Aborted` rows)."""

    def __init__(
        self,
        model: str,
        base_url: str = "https://api.openai.com/v1",
        api_key_env: str = "OPENAI_API_KEY",
        max_tokens: int = 4096,
        token_parameter: str = "max_completion_tokens",
        temperature: str | float = 0,
        reasoning_effort: str | None = None,
        timeout: float = 180,
        workers: int = 4,
        retries: int = 3,
        backoff: float = 1.0,
    ) -> None:
        check_base_url(base_url)
        self.url = base_url.rstrip("/") + "/chat/completions"
        self.model = model
        self.api_key_env = api_key_env
        if not os.environ.get(api_key_env):
            raise ConfigError(f"environment variable {api_key_env} (the API key) is not set")
        self.max_tokens = max_tokens
        self.token_parameter = token_parameter
        self.temperature = temperature
        self.reasoning_effort = reasoning_effort
        self.timeout = timeout
        self.workers = workers
        self.retries = retries
        self.backoff = backoff
        self.stop = threading.Event()

    def _body(self, prompt: Prompt) -> bytes:
        body: dict[str, Any] = {
            "model": self.model,
            "messages": as_messages(prompt),
            self.token_parameter: self.max_tokens,
        }
        if self.temperature != "omit":
            body["temperature"] = float(self.temperature)
        if self.reasoning_effort:
            body["reasoning_effort"] = self.reasoning_effort
        return json.dumps(body).encode()

    def _request(self, body: bytes) -> dict:
        request = urllib.request.Request(
            self.url,
            data=body,
            headers={
                "Content-Type": "application/json",
                "Authorization": f"Bearer {os.environ.get(self.api_key_env, '')}",
            },
        )
        try:
            with urllib.request.urlopen(request, timeout=self.timeout) as response:
                payload = response.read()
        except urllib.error.HTTPError as exc:
            delay = retry_after_seconds(exc.headers.get("Retry-After") if exc.headers else None)
            raise BackendError(f"HTTP {exc.code}", exc.code, delay) from None
        except (urllib.error.URLError, OSError, http.client.HTTPException) as exc:
            # refused or reset connections, timeouts, truncated bodies, non-HTTP replies
            raise BackendError(f"transport failed: {type(exc).__name__}") from None
        try:
            data = json.loads(payload)
            choice = data["choices"][0]
            content = choice["message"].get("content") or ""
        except (ValueError, KeyError, IndexError, TypeError, AttributeError):
            raise BackendError("malformed response from server") from None
        if not isinstance(content, str):
            raise BackendError("malformed response from server")
        usage = data.get("usage") if isinstance(data.get("usage"), dict) else None
        return {"response": content, "finish_reason": choice.get("finish_reason"), "usage": usage}

    def _one(self, prompt: Prompt) -> dict:
        if self.stop.is_set():
            return {"error": "Aborted", "status_code": None}
        body = self._body(prompt)
        for attempt in range(self.retries + 1):
            try:
                return self._request(body)
            except BackendError as exc:
                status = exc.status_code
                final = attempt == self.retries or status in ABORT_STATUS
                if final:
                    if status in ABORT_STATUS:
                        self.stop.set()
                        if status in AUTH_STATUS:
                            self.refused = status
                    return {
                        "error": "APIError",
                        "status_code": status,
                        "error_detail": str(exc)[:500],
                    }
                delay = self.backoff * 2**attempt * (0.5 + random.random())
                time.sleep(max(delay, exc.retry_after or 0.0))
        raise AssertionError("unreachable")

    refused: int | None = None

    def generate(self, prompts: Sequence[Prompt]) -> list[dict]:
        with ThreadPoolExecutor(max_workers=self.workers) as pool:
            results = list(pool.map(self._one, prompts))
        if self.refused is not None:
            raise ConfigError(
                f"the server refused the API key from ${self.api_key_env} "
                f"(HTTP {self.refused}); rows finished so far are saved"
            )
        return results
