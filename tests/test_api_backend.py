"""The api backend against a small OpenAI-compatible server on loopback."""

from __future__ import annotations

import hashlib
import json
import os
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from unittest import mock

import pytest
from conftest import run_main

from evals.backends import api
from evals.backends.api import APIBackend
from evals.cli import main

KEY = "sk-test-secret-123"


class Server:
    """Answers `FINAL ANSWER: k` with k from a hash of the prompt; scripted failures."""

    def __init__(self, mode: str = "ok") -> None:
        self.mode = mode
        self.seen: dict[str, int] = {}
        self.answers: dict[str, str] = {}
        self.lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                assert self.path == "/v1/chat/completions"
                auth_ok = self.headers.get("Authorization") == f"Bearer {KEY}"
                status, payload = server.reply(body, auth_ok)
                data = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def reply(self, body: dict, auth_ok: bool):
        if not auth_ok or self.mode == "unauthorised":
            return 401, {"error": {"message": "bad key"}}
        content = body["messages"][0]["content"]
        if isinstance(content, list):  # image prompts: text parts and base64 PNG parts
            self.images = getattr(self, "images", 0) + sum(
                p["type"] == "image_url" for p in content
            )
            text = "".join(
                p.get("text", "") + p.get("image_url", {}).get("url", "") for p in content
            )
        else:
            text = content
        digest = hashlib.sha256(text.encode()).digest()
        with self.lock:
            self.seen[text] = self.seen.get(text, 0) + 1
            attempt = self.seen[text]
        if self.mode == "flaky" and digest[1] % 3 == 0 and attempt == 1:
            return 500, {"error": "try again"}
        if self.mode == "flaky" and digest[1] % 7 == 1:
            return 200, b"<html>not json</html>"
        answer = f"Tracking...\nFINAL ANSWER: {digest[0] % 3 + 1}"
        with self.lock:
            self.answers[text] = answer
        return 200, {
            "choices": [
                {"message": {"role": "assistant", "content": answer}, "finish_reason": "stop"}
            ],
            "usage": {"prompt_tokens": 10, "completion_tokens": 5},
        }

    def close(self):
        self.httpd.shutdown()


@pytest.fixture
def server(request):
    srv = Server(getattr(request, "param", "ok"))
    yield srv
    srv.close()


def _run(server, out, extra=()):
    """`evals metbench run --backend api` against `server`, in this process, its waits between
    retries skipped (the waits are the backend's tests below)."""
    argv = ["metbench", "run", "--backend", "api", "--model", "m", "--base-url", server.url]
    argv += ["--api-key-env", "LOOPBACK_KEY", "--domains", "shell", "--limit", "40"]
    argv += ["--actions", "4", "--workers", "4", "--retries", "2", "--output", str(out), *extra]
    with (
        mock.patch.dict(os.environ, {"LOOPBACK_KEY": KEY}),
        mock.patch.object(api.time, "sleep", lambda seconds: None),
    ):
        return run_main(main, *argv)


def _rows(out):
    return [json.loads(x) for x in (out / "shell-text.jsonl").read_text().splitlines()]


def test_api_run_scores_exactly_what_the_server_answered(server, tmp_path):
    out = tmp_path / "api"
    proc = _run(server, out)
    assert proc.returncode == 0, proc.stderr
    rows = _rows(out)
    assert len(rows) == 40
    from data_gen.domain import task_messages

    # every row holds the server's answer to exactly that prompt
    selection = json.loads((out / "shell-selection.json").read_text())["examples"]
    assert [r["example_id"] for r in rows] == [e["example_id"] for e in selection]
    correct = 0
    for row in rows:
        assert row["response"] in server.answers.values()
        correct += row["response"].endswith(f": {row['target']}")
    summary = json.loads((out / "summary.json").read_text())["shell/text"]
    assert summary["accuracy"] == correct / 40 and summary["errors"] == 0
    for path in out.iterdir():
        assert KEY not in path.read_text()
    # the server saw exactly the paper prompts of the selected examples
    from evals.metbench_run import MetbenchOptions, plan

    (chosen,) = plan(MetbenchOptions(domains=["shell"], actions=[4], limit=40))
    expected = {task_messages(e, "shell", "text", "paper")[0]["content"] for e in chosen.examples}
    assert set(server.answers) == expected


@pytest.mark.parametrize("server", ["flaky"], indirect=True)
def test_retries_and_garbage_become_error_rows_then_resume_fixes_them(server, tmp_path):
    out = tmp_path / "flaky"
    proc = _run(server, out)
    rows = _rows(out)
    errors = [r for r in rows if r.get("error")]
    assert proc.returncode == 1 and errors  # garbage replies are errors, not wrong answers
    assert all(r["error_detail"] == "malformed response from server" for r in errors)
    retried = [t for t, n in server.seen.items() if n > 1]
    assert retried  # 500s were retried and then answered
    summary = json.loads((out / "summary.json").read_text())["shell/text"]
    assert summary["errors"] == len(errors) and summary["count"] == 40 - len(errors)
    server.mode = "ok"
    assert _run(server, out, ["--resume"]).returncode == 0
    rows = _rows(out)
    assert len(rows) == 40 and not any(r.get("error") for r in rows)


@pytest.mark.parametrize("server", ["unauthorised"], indirect=True)
def test_unauthorised_stops_the_run_naming_the_key_variable(server, tmp_path):
    out = tmp_path / "denied"
    proc = _run(server, out)
    assert proc.returncode == 2
    (line,) = proc.stderr.strip().splitlines()
    assert "LOOPBACK_KEY" in line and "401" in line and KEY not in line
    assert sum(server.seen.values()) < 40  # the rest were never sent


class RawServer:
    """A TCP server on loopback that answers every request with the same raw bytes."""

    def __init__(self, reply: bytes) -> None:
        import socket

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.url = f"http://127.0.0.1:{self.sock.getsockname()[1]}/v1"
        self.reply = reply
        self.count = 0
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            with conn:
                conn.settimeout(5)
                data = b""
                while b"\r\n\r\n" not in data:
                    data += conn.recv(65536)
                head, _, body = data.partition(b"\r\n\r\n")
                length = int(head.lower().split(b"content-length:")[1].split(b"\r\n")[0])
                while len(body) < length:
                    body += conn.recv(65536)
                self.count += 1
                conn.sendall(self.reply)


OK_BODY = json.dumps({"choices": [{"message": {"content": "FINAL ANSWER: 2"}}]}).encode()


@pytest.mark.parametrize(
    "reply,detail",
    [
        (
            b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: 500\r\n\r\n"
            + OK_BODY[:20],
            "IncompleteRead",
        ),
        (b"SSH-2.0-OpenSSH_9.2\r\n", "BadStatusLine"),
        (b"", "RemoteDisconnected"),
    ],
)
def test_transport_failures_become_error_rows_after_retries(monkeypatch, reply, detail):
    monkeypatch.setenv("K", KEY)
    server = RawServer(reply)
    backend = APIBackend("m", base_url=server.url, api_key_env="K", retries=2, backoff=0.01)
    (row,) = backend.generate(["hello"])
    assert row["error"] == "APIError" and detail in row["error_detail"]
    assert server.count == 3  # the first try and two retries


def test_retry_after_is_honoured(monkeypatch):
    import time

    monkeypatch.setenv("K", KEY)
    times = []

    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args):
            pass

        def do_POST(self):
            self.rfile.read(int(self.headers["Content-Length"]))
            times.append(time.monotonic())
            if len(times) == 1:
                self.send_response(429)
                self.send_header("Retry-After", "2")
                self.send_header("Content-Length", "0")
                self.end_headers()
                return
            self.send_response(200)
            self.send_header("Content-Length", str(len(OK_BODY)))
            self.end_headers()
            self.wfile.write(OK_BODY)

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    url = f"http://127.0.0.1:{httpd.server_address[1]}/v1"
    backend = APIBackend("m", base_url=url, api_key_env="K", retries=2, backoff=0.01)
    (row,) = backend.generate(["hello"])
    httpd.shutdown()
    assert row["response"] == "FINAL ANSWER: 2"
    assert len(times) == 2 and times[1] - times[0] >= 2.0


@pytest.mark.parametrize("value", ["-1", "0", "nan"])
def test_bad_timeouts_are_one_line_errors(value, tmp_path, monkeypatch):
    monkeypatch.setenv("K", KEY)
    argv = ["metbench", "run", "--backend", "api", "--model", "m", "--api-key-env", "K"]
    proc = run_main(main, *argv, "--timeout", value, "--output", str(tmp_path / "x"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "--timeout" in proc.stderr
    assert not (tmp_path / "x").exists()


def test_missing_key_and_bad_url_are_config_errors(monkeypatch):
    from common.errors import ConfigError

    monkeypatch.delenv("NO_SUCH_KEY", raising=False)
    with pytest.raises(ConfigError, match="NO_SUCH_KEY"):
        APIBackend("m", base_url="http://127.0.0.1:1/v1", api_key_env="NO_SUCH_KEY")
    monkeypatch.setenv("K", "x")
    with pytest.raises(ConfigError, match="credentials"):
        APIBackend("m", base_url="http://user:pw@127.0.0.1/v1", api_key_env="K")


def test_image_prompts_send_base64_png_parts(server, tmp_path):
    import base64

    out = tmp_path / "img"
    proc = _run(server, out, ["--modalities", "image", "text", "--limit", "6"])
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"shell/image", "shell/text"}
    assert server.images == 6 * 4  # one image per action
    urls = [t for t in server.seen if "data:image/png;base64," in t]
    assert urls
    png = base64.b64decode(urls[0].split("data:image/png;base64,")[1].split("The shells")[0])
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_perception_asks_one_image_per_prompt(server, tmp_path):
    out = tmp_path / "perceive"
    extra = ["--modalities", "image", "--tasks", "perception", "--limit", "3"]
    proc = _run(server, out, extra)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"shell/perception"}  # tracking was not asked
    assert server.images == sum(server.seen.values()) == 3 * 4  # one image per prompt
    rows = [json.loads(x) for x in (out / "shell-perception.jsonl").read_text().splitlines()]
    # 3 shells: 3 distinct swap images, so 3 distinct prompts, each answered the same
    assert {r["response"] for r in rows} == set(server.answers.values())
    # the server names one shell, never a pair: every answer is unread, none right
    assert summary["shell/perception"]["invalid_pred_count"] == 12
    assert summary["shell/perception"]["fields"]["swap"]["accuracy"] == 0.0
