"""The LLM decomposer: any OpenAI-compatible chat-completions endpoint (vLLM, Ollama, llama.cpp server).

The paper used Qwen2.5-7B-Instruct. The prompt restricts the model to the 7 phases, the 16 categories
and the attribute keys; the request asks for JSON-schema output; the answer is validated against the
same :class:`PhasePlan` schema and then against the text by the rules' own completeness check (every
landmark, colour, side, ordinal and count the text names is in exactly one stage, in the text's order,
and the plan says nothing the text does not: :mod:`rivervln.language.plan_check`). Each request is bounded
(``http_json.post_json``: a wall-clock deadline, a body cap); any failure (network, protocol, size,
deadline, decoding, schema, disagreement with the text) is retried while attempts and the total
``deadline_s`` last, then the rule decomposer answers, with a warning. Results are cached per
instruction.

Configuration (``LLMConfig``) or environment: ``RIVERVLN_LLM_BASE_URL`` (e.g. http://127.0.0.1:8000/v1),
``RIVERVLN_LLM_MODEL`` (default Qwen2.5-7B-Instruct), ``RIVERVLN_LLM_API_KEY`` (optional). A setting
that is unknown, of another type or out of range (a key with a line break, an empty model name) is a
:class:`~rivervln.errors.ConfigError` before any request (at the command line, one line).
"""

from __future__ import annotations

import json
import os
import time
import urllib.parse
import warnings
from dataclasses import dataclass, fields, replace

from rivervln.errors import ConfigError, RiverVLNError
from rivervln.language.http_json import TransportError, post_json
from rivervln.language.plan_check import plan_disagreements
from rivervln.language.refusal import check_instruction
from rivervln.language.rules import read_plan
from rivervln.tasks.plan import ATTRIBUTE_KEYS, PHASES, PhasePlan, PlanFormatError
from rivervln.world.categories import CATEGORIES, COLORS


class LLMUnavailable(RiverVLNError):
    """The endpoint did not give a valid plan within the retries (the caller falls back to the rules)."""


@dataclass(frozen=True)
class LLMConfig:
    base_url: str | None = None
    model: str = "Qwen2.5-7B-Instruct"
    api_key: str | None = None
    timeout_s: float = 20.0  # s, the most one attempt may take, headers and body together
    deadline_s: float = 45.0  # s, the most one instruction may take, all attempts together
    max_body_bytes: int = 1_000_000  # a plan is a few kB; a larger answer is refused unread
    retries: int = 2  # extra attempts after the first
    temperature: float = 0.0

    def __post_init__(self):
        """Every field of its type and in range: a :class:`~rivervln.errors.ConfigError` naming it (the
        key itself never printed), before any request."""
        def number(value) -> bool:
            return isinstance(value, (int, float)) and not isinstance(value, bool)

        if self.base_url is not None and not isinstance(self.base_url, str):
            raise ConfigError(f"LLMConfig.base_url must be a URL (text) or None, got {type(self.base_url).__name__}")
        if not isinstance(self.model, str) or not self.model.strip():
            raise ConfigError("LLMConfig.model (RIVERVLN_LLM_MODEL) must name the endpoint's model, e.g. "
                              f"{type(self).model!r}; got {self.model!r:.60}")
        for name in ("timeout_s", "deadline_s"):
            value = getattr(self, name)
            if not (number(value) and 0 < value < float("inf")):
                raise ConfigError(f"LLMConfig.{name} must be a positive number of seconds, got {value!r:.60}")
        if not (number(self.temperature) and 0 <= self.temperature <= 2):
            raise ConfigError(f"LLMConfig.temperature must be a number in [0, 2], got {self.temperature!r:.60}")
        if not (isinstance(self.max_body_bytes, int) and not isinstance(self.max_body_bytes, bool)
                and self.max_body_bytes > 0):
            raise ConfigError(f"LLMConfig.max_body_bytes must be a positive integer, got {self.max_body_bytes!r:.60}")
        if not (isinstance(self.retries, int) and not isinstance(self.retries, bool) and 0 <= self.retries <= 100):
            raise ConfigError(f"LLMConfig.retries must be an integer in [0, 100], got {self.retries!r:.60}")
        if self.api_key is not None and (not isinstance(self.api_key, str)
                                         or any(ord(ch) < 32 or ord(ch) == 127 for ch in self.api_key)):
            raise ConfigError("LLMConfig.api_key (RIVERVLN_LLM_API_KEY) must be text without control characters "
                              "(line breaks, tabs)")

    def endpoint(self) -> str:
        """The chat-completions URL: ``/chat/completions`` after the base URL's path, its query kept."""
        try:
            parts = urllib.parse.urlsplit(self.base_url or "")
        except ValueError:  # not a URL at all: the request then fails and the rules answer
            return (self.base_url or "").rstrip("/") + "/chat/completions"
        return urllib.parse.urlunsplit(parts._replace(path=parts.path.rstrip("/") + "/chat/completions"))

    @classmethod
    def from_env(cls, **overrides) -> LLMConfig:
        return cls(base_url=os.environ.get("RIVERVLN_LLM_BASE_URL"),
                   model=os.environ.get("RIVERVLN_LLM_MODEL", cls.model),
                   api_key=os.environ.get("RIVERVLN_LLM_API_KEY")).with_options(**overrides)

    def with_options(self, **options) -> LLMConfig:
        """This config with ``options`` replacing its fields; an unknown one is a ConfigError."""
        unknown = sorted(set(options) - {f.name for f in fields(self)})
        if unknown:
            raise ConfigError(f"unknown LLM option(s) {unknown}; the options are {[f.name for f in fields(self)]}")
        return replace(self, **options)


SYSTEM_PROMPT = f"""You turn a boat navigation instruction into an ordered plan of semantic phases.
Answer with JSON only: {{"phases": [{{"phase": ..., "target": ..., "attributes": {{...}}}}, ...]}}.
Rules:
- "phase" is one of {list(PHASES)}.
- "target" is one of {list(CATEGORIES)}, or null only for a bare "stop" or a maneuver with no landmark.
- Each sub-goal with a target becomes three phases: search, approach, then pass | maneuver |
  stop-before-target | stop-near-target, all with the same target and attributes. A bare stop is one "stop".
- The plan ends with exactly one stop phase.
- "attributes" keys, only where the instruction says them: {list(ATTRIBUTE_KEYS)}; color in {list(COLORS)};
  side in [left, middle, right] (port = left, starboard = right; for a bridge opening); direction in [left, right]
  (for a maneuver); ordinal and count are integers ("the second bridge" -> ordinal 2, "three-arched bridge" ->
  count 3). Do not add relation.
- Keep every constraint of the instruction, never invent a target, keep the instruction's order.
Example: "Pass through the left opening of the bridge, then stop beside the red building." ->
{{"phases": [{{"phase": "search", "target": "bridge_opening", "attributes": {{"side": "left"}}}},
{{"phase": "approach", "target": "bridge_opening", "attributes": {{"side": "left"}}}},
{{"phase": "pass", "target": "bridge_opening", "attributes": {{"side": "left"}}}},
{{"phase": "search", "target": "building", "attributes": {{"color": "red"}}}},
{{"phase": "approach", "target": "building", "attributes": {{"color": "red"}}}},
{{"phase": "stop-near-target", "target": "building", "attributes": {{"color": "red"}}}}]}}"""

PLAN_JSON_SCHEMA = {
    "type": "object",
    "properties": {"phases": {"type": "array", "minItems": 1, "items": {
        "type": "object",
        "properties": {"phase": {"type": "string", "enum": list(PHASES)},
                       "target": {"type": ["string", "null"], "enum": [*CATEGORIES, None]},
                       "attributes": {"type": "object"}},
        "required": ["phase", "target", "attributes"]}}},
    "required": ["phases"],
}


class LLMDecomposer:
    """Decomposes with the endpoint, validates, retries, falls back to the rules; caches by instruction."""

    def __init__(self, config: LLMConfig):
        self.config = config
        self._cache: dict[str, PhasePlan] = {}
        self.calls = 0  # HTTP requests made

    @classmethod
    def from_env(cls, **overrides) -> LLMDecomposer:
        return cls(LLMConfig.from_env(**overrides))

    def decompose(self, text: str) -> PhasePlan:
        if check_instruction(text) in self._cache:  # bounded before it is sent or tokenised
            return self._cache[text]
        if not self.config.base_url:
            warnings.warn("no LLM endpoint configured (RIVERVLN_LLM_BASE_URL); using the rule decomposer",
                          stacklevel=2)
            plan = read_plan(text)
        else:
            try:
                plan = self.ask(text)
            except LLMUnavailable as exc:
                warnings.warn(f"LLM decomposition failed ({exc}); using the rule decomposer", stacklevel=2)
                plan = read_plan(text)
        self._cache[text] = plan
        return plan

    def ask(self, text: str) -> PhasePlan:
        """One plan from the endpoint that passes the schema and the text check, or
        :class:`LLMUnavailable` once the attempts or the total deadline are spent."""
        errors: list[str] = []
        end = time.monotonic() + self.config.deadline_s
        for _ in range(1 + self.config.retries):
            if time.monotonic() >= end:
                errors.append(f"total deadline of {self.config.deadline_s:g} s spent")
                break
            try:
                content = self._post(text, min(end, time.monotonic() + self.config.timeout_s))
                plan = _plan_from_content(text, content)
            except TransportError as exc:
                errors.append(f"request failed: {exc}")
                continue
            except PlanFormatError as exc:
                errors.append(f"invalid plan: {exc}")
                continue
            problems = plan_disagreements(plan, text)
            if not problems:
                return plan
            errors.append("plan disagrees with the text: " + "; ".join(problems))
        raise LLMUnavailable("; ".join(errors))

    def _post(self, text: str, deadline: float) -> str:
        cfg = self.config
        body = {
            "model": cfg.model, "temperature": cfg.temperature,
            "messages": [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": text}],
            "response_format": {"type": "json_schema",
                                "json_schema": {"name": "phase_plan", "schema": PLAN_JSON_SCHEMA}},
        }
        headers = {"Content-Type": "application/json"}
        if cfg.api_key:
            headers["Authorization"] = f"Bearer {cfg.api_key}"
        self.calls += 1
        payload = post_json(cfg.endpoint(), body, headers, deadline=deadline, max_bytes=cfg.max_body_bytes)
        try:
            content = payload["choices"][0]["message"]["content"]
        except (KeyError, IndexError, TypeError):
            raise TransportError("the answer is not a chat completion (no choices[0].message.content)") from None
        if not isinstance(content, str):
            raise TransportError("the completion's content is not text")
        return content


def _plan_from_content(text: str, content: str) -> PhasePlan:
    try:
        data = json.loads(content)
    except (ValueError, RecursionError) as exc:
        raise PlanFormatError(f"the model's answer is not JSON ({type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise PlanFormatError("the model's answer is not a JSON object")
    return PhasePlan.from_dict({"instruction": text, "phases": data.get("phases")})
