import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from rivervln.language import UnreadableInstruction, decompose
from rivervln.language.llm import LLMConfig, LLMDecomposer, LLMUnavailable

TEXT = "Pass through the left opening of the bridge, then stop beside the red building."
OPENING = [{"phase": p, "target": "bridge_opening", "attributes": {"side": "left"}}
           for p in ("search", "approach", "pass")]
BUILDING = [{"phase": p, "target": "building", "attributes": {"color": "red"}}
            for p in ("search", "approach", "stop-near-target")]
GOOD = {"phases": OPENING + BUILDING}
DROPPED = {"phases": OPENING + [{"phase": "stop", "target": None, "attributes": {}}]}  # lost the red building
INVENTED = {"phases": OPENING + [dict(s, target="crane") for s in BUILDING]}  # a crane the text never names


class FakeEndpoint(BaseHTTPRequestHandler):
    mode = "good"
    requests: list = []

    def do_POST(self):  # noqa: N802 - http.server's naming
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        type(self).requests.append(body)
        mode = type(self).mode
        try:
            if mode in BROKEN:
                return BROKEN[mode](self)
        except OSError:  # the client gave up, as it should
            return
        if mode == "timeout":
            time.sleep(1.5)
        if mode == "500":
            self.send_response(500)
            self.end_headers()
            self.wfile.write(b"internal error")
            return
        content = {"good": json.dumps(GOOD), "malformed": "{not json", "timeout": json.dumps(GOOD),
                   "dropped": json.dumps(DROPPED), "invented_target": json.dumps(INVENTED),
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


def _headers(h, length=None, status=200):
    h.send_response(status)
    h.send_header("Content-Type", "application/json")
    if length is not None:
        h.send_header("Content-Length", str(length))
    h.end_headers()


def _drip(h):  # a valid answer, one byte every 0.2 s (the 2 s of the issue, scaled to the test)
    payload = json.dumps({"choices": [{"message": {"content": json.dumps(GOOD)}}]}).encode()
    _headers(h, len(payload))
    for k in range(len(payload)):
        h.wfile.write(payload[k:k + 1])
        h.wfile.flush()
        time.sleep(0.2)


def _drip_headers(h):  # even the status line comes a byte at a time
    for ch in b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\n":
        h.wfile.write(bytes([ch]))
        h.wfile.flush()
        time.sleep(0.2)


def _huge_declared(h):
    _headers(h, 200_000_000)
    h.wfile.write(b"{" * 65536)


def _huge_streamed(h):  # no Content-Length: 200 MB until the client hangs up
    h.send_response(200)
    h.send_header("Connection", "close")
    h.end_headers()
    block = b" " * 65536
    for _ in range(200_000_000 // len(block)):
        h.wfile.write(block)


def _not_utf8(h):
    payload = b'{"choices": [{"message": {"content": "\xff\xfe\xfa"}}]}'
    _headers(h, len(payload))
    h.wfile.write(payload)


def _not_http(h):
    h.wfile.write(b"SSH-2.0-OpenSSH_9.6\r\n")


def _short_body(h):
    payload = json.dumps({"choices": [{"message": {"content": json.dumps(GOOD)}}]}).encode()
    _headers(h, len(payload) + 500)
    h.wfile.write(payload)
    h.close_connection = True


def _not_a_completion(h):
    payload = b'{"error": "model not loaded"}'
    _headers(h, len(payload))
    h.wfile.write(payload)


BROKEN = {"drip": _drip, "drip_headers": _drip_headers, "huge_declared": _huge_declared,
          "huge_streamed": _huge_streamed, "not_utf8": _not_utf8, "not_http": _not_http, "short_body": _short_body,
          "not_a_completion": _not_a_completion}


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    block_on_close = False


@pytest.fixture()
def endpoint():
    FakeEndpoint.requests = []
    server = _Server(("127.0.0.1", 0), FakeEndpoint)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/v1"
    server.shutdown()
    server.server_close()


def decomposer(url, **kw):
    return LLMDecomposer(LLMConfig(base_url=url, **({"timeout_s": 0.5, "retries": 1} | kw)))


def test_good_answer_is_validated_and_cached(endpoint):
    FakeEndpoint.mode = "good"
    d = decomposer(endpoint, api_key="secret")
    plan = d.decompose(TEXT)
    assert plan.instruction == TEXT and plan.to_dict()["phases"] == GOOD["phases"]
    assert d.decompose(TEXT) is plan and d.calls == 1, "one call per instruction"
    req = FakeEndpoint.requests[0]
    assert req["model"] == "Qwen2.5-7B-Instruct" and req["response_format"]["type"] == "json_schema"
    assert "stop-near-target" in req["messages"][0]["content"] and req["messages"][1]["content"] == TEXT


@pytest.mark.parametrize("mode", ["malformed", "invented", "500", "timeout", "dropped", "invented_target",
                                  "not_utf8", "not_http", "short_body", "not_a_completion", "huge_declared"])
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


def test_a_config_passed_in_is_used_instead_of_the_environment(endpoint, monkeypatch):
    FakeEndpoint.mode = "good"
    monkeypatch.setenv("RIVERVLN_LLM_BASE_URL", "http://127.0.0.1:9/v1")  # nothing listens there
    plan = decompose(TEXT, backend="llm", llm=LLMConfig(base_url=endpoint, timeout_s=0.5), retries=0)
    assert plan.to_dict()["phases"] == GOOD["phases"] and len(FakeEndpoint.requests) == 1


def test_config_from_environment(monkeypatch):
    monkeypatch.setenv("RIVERVLN_LLM_BASE_URL", "http://127.0.0.1:9/v1")
    monkeypatch.setenv("RIVERVLN_LLM_MODEL", "qwen2.5:7b")
    cfg = LLMConfig.from_env(timeout_s=1.0)
    assert cfg.base_url.endswith("/v1") and cfg.model == "qwen2.5:7b" and cfg.timeout_s == 1.0


@pytest.mark.parametrize("mode", ["drip", "drip_headers", "huge_streamed", "timeout"])
def test_slow_huge_and_dripping_servers_end_within_the_deadline(endpoint, mode):
    FakeEndpoint.mode = mode
    d = decomposer(endpoint, timeout_s=2.0, deadline_s=1.0, retries=3, max_body_bytes=100_000)
    start = time.monotonic()
    with pytest.warns(UserWarning, match="rule decomposer") as record:
        plan = d.decompose(TEXT)
    elapsed = time.monotonic() - start
    assert plan == decompose(TEXT)
    assert elapsed < 1.6, f"{mode}: decompose took {elapsed:.1f} s against a 1 s deadline"
    message = str(record[0].message)
    assert ("deadline" in message) or ("cap" in message), message


def test_a_plan_that_drops_a_landmark_is_named_in_the_warning(endpoint):
    FakeEndpoint.mode = "dropped"
    with pytest.warns(UserWarning, match=r"drops landmark\(s\) \['building'\]"):
        decomposer(endpoint, retries=0).decompose(TEXT)


def test_config_refuses_unbounded_settings():
    for bad in ({"timeout_s": 0}, {"deadline_s": float("inf")}, {"max_body_bytes": -1}, {"retries": -1}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            LLMConfig(base_url="http://127.0.0.1:9/v1", **bad)


def test_unreachable_endpoint_falls_back():
    d = LLMDecomposer(LLMConfig(base_url="http://127.0.0.1:9/v1", timeout_s=0.5, retries=1))
    with pytest.warns(UserWarning, match="request failed"):
        assert d.decompose(TEXT) == decompose(TEXT)


def _deep(h):  # a body nested 100,000 deep: json.loads raises RecursionError
    payload = b"[" * 100_000 + b"]" * 100_000
    _headers(h, len(payload))
    h.wfile.write(payload)


BROKEN["deep"] = _deep


def test_deeply_nested_answer_and_bad_urls_fall_back(endpoint):
    FakeEndpoint.mode = "deep"
    with pytest.warns(UserWarning, match="nested too deeply"):
        assert decomposer(endpoint).decompose(TEXT) == decompose(TEXT)
    for url in ("http://127.0.0.1:abc/v1", "http://127.0.0.1:99999/v1", "http://[::1/v1", "ftp://example/v1"):
        with pytest.warns(UserWarning, match="rule decomposer"):
            assert LLMDecomposer(LLMConfig(base_url=url, timeout_s=0.5, retries=0)).decompose(TEXT) == decompose(TEXT)


def test_endpoint_keeps_the_query_and_the_key_is_checked():
    assert LLMConfig(base_url="http://h:1/v1/?api-version=2024").endpoint() == \
        "http://h:1/v1/chat/completions?api-version=2024"
    assert LLMConfig(base_url="http://h:1/v1").endpoint() == "http://h:1/v1/chat/completions"
    with pytest.raises(ValueError, match="control characters"):
        LLMConfig(base_url="http://h:1/v1", api_key="abc\r\nX-Evil: 1")


def _stage(target, attributes, end="pass"):
    return [{"phase": p, "target": target, "attributes": attributes} for p in ("search", "approach", end)]


STOP = [{"phase": "stop", "target": None, "attributes": {}}]
LONG_TEXT = ", then ".join(["pass under the bridge"] * 40) + ", then stop."
STRUCTURE_CASES = {
    "a thousand stages for one bridge": ("Pass under the bridge, then stop.", _stage("bridge", {}) * 1000 + STOP,
                                         "stages where the text names 1"),
    "an ordinal never said": ("Pass under the bridge, then stop.", _stage("bridge", {"ordinal": 2}) + STOP,
                              "ordinal 2"),
    "a side never said": ("Pass under the bridge, then stop.", _stage("bridge_opening", {"side": "left"}) + STOP,
                          "side 'left'"),
    "the other turn": ("At the sign, turn left, then stop.",
                       _stage("direction_sign", {"direction": "right"}, "maneuver") + STOP, "direction 'right'"),
    "a count never said": ("Pass under the bridge, then stop.", _stage("bridge", {"count": 3}) + STOP, "count 3"),
    "four phases for forty stages": (LONG_TEXT, _stage("bridge", {}) + STOP, "differ from the rules' reading"),
    "a bare stop read as a stop near": ("Pass under the bridge, then stop.",
                                        _stage("bridge", {}) + _stage("bridge", {}, "stop-near-target"),
                                        "['bridge'] would stand for two stages"),
}


@pytest.mark.parametrize("name", STRUCTURE_CASES)
def test_a_plan_whose_structure_the_text_does_not_support_is_refused(name):
    from rivervln.language.plan_check import plan_disagreements
    from rivervln.tasks.plan import PhasePlan

    text, phases, says = STRUCTURE_CASES[name]
    problems = plan_disagreements(PhasePlan.from_dict({"instruction": text, "phases": phases}), text)
    assert any(says in p for p in problems), problems


def test_the_rules_own_plans_pass_the_check():
    from rivervln.language.plan_check import plan_disagreements

    for text in (TEXT, LONG_TEXT, "At the sign, turn left, then stop.",
                 "Pass under the second bridge through its left opening, then stop near the red lighthouse."):
        assert plan_disagreements(decompose(text), text) == []


UNREADABLE = "Pass under the bridge, then fly to the moon."  # the rules cannot place 'fly' and 'moon'
BRIDGE_LEAD_IN = [{"phase": p, "target": "bridge", "attributes": {}} for p in ("search", "approach")]
UNSTAGED_CASES = {  # plans for UNREADABLE: within its one landmark and one stop, but not stages the text supports
    "a thousand lead-ins before one pass": BRIDGE_LEAD_IN * 500 + _stage("bridge", {})[2:] + STOP,
    "a search with no approach": BRIDGE_LEAD_IN[:1] + _stage("bridge", {})[2:] + STOP,
    "a pass with no search and approach": _stage("bridge", {})[2:] + STOP,
    "a lead-in into a bare stop": BRIDGE_LEAD_IN + STOP,
    "a lead-in of another target": [dict(s, target="building") for s in BRIDGE_LEAD_IN] + _stage("bridge", {})[2:]
    + STOP,
}


@pytest.mark.parametrize("name", UNSTAGED_CASES)
def test_a_plan_for_a_text_the_rules_cannot_read_is_still_bounded_by_the_text(name):
    """Where the rules refuse the text there is no reading to compare with; the plan must still be stages
    (search, approach, then the stage's end, of one target and its attributes; a bare stop alone), so its
    phases are at most three per landmark the text names, plus the stop."""
    from rivervln.language import UnreadableInstruction
    from rivervln.language.plan_check import plan_disagreements
    from rivervln.tasks.plan import PhasePlan

    with pytest.raises(UnreadableInstruction):
        decompose(UNREADABLE)
    plan = PhasePlan.from_dict({"instruction": UNREADABLE, "phases": UNSTAGED_CASES[name]})
    assert any("stage" in p for p in plan_disagreements(plan, UNREADABLE)), name
    fine = PhasePlan.from_dict({"instruction": UNREADABLE, "phases": _stage("bridge", {}) + STOP})
    assert plan_disagreements(fine, UNREADABLE) == [], "the plan the text supports still passes"


def test_a_thousand_phase_answer_for_an_unreadable_text_is_not_used(endpoint):
    FakeEndpoint.mode = "thousand"
    with pytest.warns(UserWarning, match="rule decomposer"), pytest.raises(UnreadableInstruction):
        decomposer(endpoint, retries=0).decompose(UNREADABLE)


def _thousand(h):
    content = json.dumps({"phases": UNSTAGED_CASES["a thousand lead-ins before one pass"]})
    payload = json.dumps({"choices": [{"message": {"content": content}}]}).encode()
    _headers(h, len(payload))
    h.wfile.write(payload)


BROKEN["thousand"] = _thousand


@pytest.mark.parametrize("options, says", [({"api_key": "abc\ndef"}, "api_key"), ({"timeout_s": "soon"}, "timeout_s"),
                                           ({"temperature": float("nan")}, "temperature"),
                                           ({"model": ""}, "model"), ({"base_url": 8000}, "base_url"),
                                           ({"retries": True}, "retries"), ({"colour": "red"}, "colour")])
def test_a_bad_llm_setting_is_a_config_error_from_the_python_api(options, says):
    from rivervln.errors import ConfigError

    with pytest.raises(ConfigError, match=says):
        decompose(TEXT, backend="llm", llm=LLMConfig(base_url="http://127.0.0.1:9/v1"), **options)
    with pytest.raises(ConfigError, match="backend"):
        decompose(TEXT, backend="gpt")


@pytest.mark.parametrize("env", [{"RIVERVLN_LLM_API_KEY": "sk-SECRET\nX"}, {"RIVERVLN_LLM_API_KEY": "sk-SECRET\tX"},
                                 {"RIVERVLN_LLM_MODEL": ""}])
def test_a_bad_llm_setting_in_the_environment_is_one_line_at_the_command_line(monkeypatch, env):
    from click.testing import CliRunner

    from rivervln.cli import main

    monkeypatch.setenv("RIVERVLN_LLM_BASE_URL", "http://127.0.0.1:9/v1")
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    res = CliRunner().invoke(main, ["decompose", TEXT, "--backend", "llm"])
    assert res.exit_code == 1 and isinstance(res.exception, SystemExit), res.output
    assert res.output.startswith("Error: ConfigError: ") and len(res.output.strip().splitlines()) == 1, res.output
    assert "SECRET" not in res.output, "the key itself is never printed"


@pytest.mark.parametrize("text", ["Pass under the r\u0435d bridge, then stop.",  # a Cyrillic "е"
                                  "Pass under the r\u0336e\u0336d\u0336 bridge, then stop.",  # struck through
                                  "Pass under the \U0001F309, then stop.", "Pass under the 5th bridge, then stop."])
@pytest.mark.parametrize("colour", [None, "red"])
def test_a_text_holding_words_no_check_can_verify_takes_no_plan_from_elsewhere(text, colour):
    """The check could not tell a plan that read "rеd" as red from one that dropped it (any bridge passed,
    the red bridge failed): a text with such a word takes neither."""
    from rivervln.language.plan_check import plan_disagreements
    from rivervln.tasks.plan import PhasePlan

    phases = _stage("bridge", {"color": colour} if colour else {}) + STOP
    problems = plan_disagreements(PhasePlan.from_dict({"instruction": text, "phases": phases}), text)
    assert problems and "no check can verify" in problems[0], problems
