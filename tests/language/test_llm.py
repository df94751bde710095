import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from rivervln.language import decompose
from rivervln.language.llm import LLMConfig, LLMDecomposer, LLMUnavailable

TEXT = "Pass through the left opening of the bridge, then stop beside the red building."
GOOD = {"phases": [
    {"phase": "search", "target": "bridge_opening", "attributes": {"side": "left"}},
    {"phase": "approach", "target": "bridge_opening", "attributes": {"side": "left"}},
    {"phase": "pass", "target": "bridge_opening", "attributes": {"side": "left"}},
    {"phase": "stop", "target": None, "attributes": {}}]}


class FakeEndpoint(BaseHTTPRequestHandler):
    mode = "good"
    requests: list = []

    def do_POST(self):  # noqa: N802 - http.server's naming
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        type(self).requests.append(body)
        mode = type(self).mode
        if mode == "timeout":
            time.sleep(1.5)
        if mode == "500":
            self.send_response(500)
            self.end_headers()
            self.wfile.write(b"internal error")
            return
        content = {"good": json.dumps(GOOD), "malformed": "{not json", "timeout": json.dumps(GOOD),
                   "invented": json.dumps({"phases": [{"phase": "teleport", "target": "bridge", "attributes": {}},
                                                      {"phase": "stop", "target": None, "attributes": {}}]})}[mode]
        payload = json.dumps({"choices": [{"message": {"role": "assistant", "content": content}}]}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(payload)))
        self.end_headers()
        self.wfile.write(payload)

    def log_message(self, *args):
        pass


@pytest.fixture()
def endpoint():
    FakeEndpoint.requests = []
    server = ThreadingHTTPServer(("127.0.0.1", 0), FakeEndpoint)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/v1"
    server.shutdown()
    server.server_close()


def decomposer(url, **kw):
    return LLMDecomposer(LLMConfig(base_url=url, timeout_s=0.5, retries=1, **kw))


def test_good_answer_is_validated_and_cached(endpoint):
    FakeEndpoint.mode = "good"
    d = decomposer(endpoint, api_key="secret")
    plan = d.decompose(TEXT)
    assert plan.instruction == TEXT and plan.names == ["search", "approach", "pass", "stop"]
    assert d.decompose(TEXT) is plan and d.calls == 1, "one call per instruction"
    req = FakeEndpoint.requests[0]
    assert req["model"] == "Qwen2.5-7B-Instruct" and req["response_format"]["type"] == "json_schema"
    assert "stop-near-target" in req["messages"][0]["content"] and req["messages"][1]["content"] == TEXT


@pytest.mark.parametrize("mode", ["malformed", "invented", "500", "timeout"])
def test_bad_answers_fall_back_to_the_rules_with_a_warning(endpoint, mode):
    FakeEndpoint.mode = mode
    d = decomposer(endpoint)
    with pytest.warns(UserWarning, match="rule decomposer"):
        plan = d.decompose(TEXT)
    assert plan == decompose(TEXT)
    assert d.calls == 2, "bounded retries: one attempt plus one retry"
    with pytest.raises(LLMUnavailable):
        d.ask(TEXT)


def test_no_endpoint_configured_warns_and_uses_rules(monkeypatch):
    monkeypatch.delenv("RIVERVLN_LLM_BASE_URL", raising=False)
    with pytest.warns(UserWarning, match="no LLM endpoint"):
        plan = decompose(TEXT, backend="llm")
    assert plan == decompose(TEXT)


def test_config_from_environment(monkeypatch):
    monkeypatch.setenv("RIVERVLN_LLM_BASE_URL", "http://127.0.0.1:9/v1")
    monkeypatch.setenv("RIVERVLN_LLM_MODEL", "qwen2.5:7b")
    cfg = LLMConfig.from_env(timeout_s=1.0)
    assert cfg.base_url.endswith("/v1") and cfg.model == "qwen2.5:7b" and cfg.timeout_s == 1.0
