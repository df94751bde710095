"""The LLM decomposer: any OpenAI-compatible chat-completions endpoint (vLLM, Ollama, llama.cpp server).

The paper used Qwen2.5-7B-Instruct. The prompt restricts the model to the 7 phases, the 16 categories
and the attribute keys; the request asks for JSON-schema output; the answer is validated against the
same :class:`PhasePlan` schema. Errors (HTTP, timeout, malformed JSON, an invented phase) are retried
a bounded number of times, then the rule decomposer answers, with a warning. One call per
instruction: results are cached.

Configuration (``LLMConfig``) or environment: ``RIVERVLN_LLM_BASE_URL`` (e.g. http://127.0.0.1:8000/v1),
``RIVERVLN_LLM_MODEL`` (default Qwen2.5-7B-Instruct), ``RIVERVLN_LLM_API_KEY`` (optional).
"""

from __future__ import annotations

import json
import os
import urllib.error
import urllib.request
import warnings
from dataclasses import dataclass, replace

from rivervln.errors import RiverVLNError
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
    timeout_s: float = 20.0
    retries: int = 2  # extra attempts after the first
    temperature: float = 0.0

    @classmethod
    def from_env(cls, **overrides) -> LLMConfig:
        cfg = cls(base_url=os.environ.get("RIVERVLN_LLM_BASE_URL"),
                  model=os.environ.get("RIVERVLN_LLM_MODEL", cls.model),
                  api_key=os.environ.get("RIVERVLN_LLM_API_KEY"))
        return replace(cfg, **overrides)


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
        if text in self._cache:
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
        """One validated plan from the endpoint, or :class:`LLMUnavailable` after the retries."""
        errors = []
        for _ in range(1 + self.config.retries):
            try:
                content = self._post(text)
                data = json.loads(content)
                if isinstance(data, dict):
                    data = {"instruction": text, "phases": data.get("phases")}
                return PhasePlan.from_dict(data)
            except (urllib.error.URLError, TimeoutError, ConnectionError) as exc:
                errors.append(f"request failed: {exc}")
            except (json.JSONDecodeError, KeyError, TypeError, IndexError) as exc:
                errors.append(f"malformed answer: {exc}")
            except PlanFormatError as exc:
                errors.append(f"invalid plan: {exc}")
        raise LLMUnavailable("; ".join(errors))

    def _post(self, text: str) -> str:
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
        req = urllib.request.Request(cfg.base_url.rstrip("/") + "/chat/completions", json.dumps(body).encode(),
                                     headers, method="POST")
        self.calls += 1
        with urllib.request.urlopen(req, timeout=cfg.timeout_s) as resp:
            payload = json.loads(resp.read().decode("utf-8"))
        return payload["choices"][0]["message"]["content"]
