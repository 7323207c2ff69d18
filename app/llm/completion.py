"""The LLM service every other package calls: complete / chat / run a template, cached, counted."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, Literal

from app import metrics
from app.core.repetition import cut_loop, find_loop
from app.llm import prompts
from app.llm.client import OpenAICompatClient
from app.llm.errors import LLMBadResponse, LLMError
from app.llm.store import CachedCompletion, CallRecord, LLMStore, UsageSummary, cache_key

log = logging.getLogger(__name__)

Dialect = Literal["openai", "llama_cpp", "vllm"]
Api = Literal["completions", "chat"]

# How a few-shot completion prompt is sent to a chat-only endpoint (EXEMPLAR_LLM_API=chat).
CHAT_CONTINUE_SYSTEM = (
    "Continue the text the user gives, in exactly its format. Reply with the continuation only: "
    "no explanations, no code fences."
)


@dataclass(frozen=True)
class Usage:
    prompt_tokens: int = 0
    completion_tokens: int = 0

    @property
    def total_tokens(self) -> int:
        return self.prompt_tokens + self.completion_tokens


@dataclass(frozen=True)
class Completion:
    """What a call returns. `usage` is the size of this prompt and answer as the server counted
    them, also for a cache hit (`cached=True`), which cost no LLM call."""

    text: str
    usage: Usage
    cached: bool
    model: str
    role: str
    finish_reason: str | None = None
    latency_s: float = 0.0


@dataclass
class Counters:
    hits: int = 0
    misses: int = 0
    errors: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    calls_by_role: dict[str, int] = field(default_factory=dict)


class LLM:
    """One configured LLM: an endpoint, a model, a cache and an accounting log.

    Thread-safe; share one per process. The configured one comes from `app.llm.LLMProvider`
    (which starts the embedded model when no endpoint is configured); tests build one directly
    around a client.
    """

    def __init__(
        self,
        client: OpenAICompatClient,
        *,
        model: str,
        store: LLMStore | None = None,
        dialect: Dialect = "openai",
        api: Api = "completions",
        extra_body: Mapping[str, Any] | None = None,
        cache: bool = True,
        cut_loops: bool = False,
        on_close: Sequence[Callable[[], None]] = (),
    ):
        self.client = client
        self.model = model
        self.store = store
        self.dialect = dialect
        self.api = api
        self.extra_body = dict(extra_body or {})
        self.cache_enabled = cache
        # greedy calls are streamed and cut where the text starts to loop (app/core/repetition);
        # only on llama.cpp, whose tokenizer endpoint counts the tokens a cut call leaves uncounted
        self.cut_loops = bool(cut_loops) and dialect == "llama_cpp"
        self._count_overhead: int | None = None
        self.counters = Counters()
        self._counters_lock = threading.Lock()
        self._on_close = list(on_close)

    def close(self) -> None:
        """Close the HTTP client and stop the embedded server if this instance started it."""
        self.client.close()
        while self._on_close:
            try:
                self._on_close.pop()()
            except Exception:  # noqa: BLE001 - shutdown must go on
                log.exception("error while closing the LLM")

    def __enter__(self) -> LLM:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- calls ------------------------------------------------------------------------------

    def complete(
        self,
        prompt: str,
        *,
        role: str,
        stop: Sequence[str] | None = None,
        max_tokens: int = 256,
        temperature: float = 0.0,
        top_p: float | None = None,
        seed: int | None = None,
        repeat_penalty: float | None = None,
        cache: bool | None = None,
        tag: str | None = None,
        timeout_s: float | None = None,
        grammar: str | None = None,
    ) -> Completion:
        """Continue `prompt` (few-shot, base-model style) and return the text up to a stop.

        `grammar` (GBNF) constrains the answer on a llama.cpp server; other dialects have no
        such parameter, so there it is not sent and the caller must check the answer anyway.

        Cached when `cache` is true, or by default when `temperature` is 0 (sampled calls are
        not, so retries of a sampled call can differ; pass `seed` and `cache=True` to pin one).
        """
        if self.api == "chat":
            return self.chat(_continue_messages(prompt), role=role, stop=stop, max_tokens=max_tokens,
                             temperature=temperature, top_p=top_p, seed=seed, repeat_penalty=repeat_penalty,
                             cache=cache, tag=tag, timeout_s=timeout_s, grammar=grammar)  # fmt: skip
        params = self._params(stop, max_tokens, temperature, top_p, seed, repeat_penalty, grammar)
        return self._call("completion", prompt, params, role=role, cache=cache, temperature=temperature,
                          tag=tag, timeout_s=timeout_s)  # fmt: skip

    def chat(
        self,
        messages: Sequence[Mapping[str, str]],
        *,
        role: str,
        stop: Sequence[str] | None = None,
        max_tokens: int = 256,
        temperature: float = 0.0,
        top_p: float | None = None,
        seed: int | None = None,
        repeat_penalty: float | None = None,
        cache: bool | None = None,
        tag: str | None = None,
        timeout_s: float | None = None,
        grammar: str | None = None,
    ) -> Completion:
        """A chat completion (`/chat/completions`). The embedded base model has no chat template:
        it answers, usually with empty text; use `complete` for it. `grammar` as in `complete`."""
        params = self._params(stop, max_tokens, temperature, top_p, seed, repeat_penalty, grammar)
        plain = [{"role": str(m["role"]), "content": str(m["content"])} for m in messages]
        return self._call("chat", plain, params, role=role, cache=cache, temperature=temperature,
                          tag=tag, timeout_s=timeout_s)  # fmt: skip

    def run(
        self,
        template: str | prompts.PromptTemplate,
        examples: Sequence[Mapping[str, Any]] | None,
        query: Mapping[str, Any],
        *,
        header: str | None = None,
        tag: str | None = None,
        **overrides: Any,
    ) -> Completion:
        """Render a prompt template (`app/llm/prompts/<name>.toml`) and complete it with the
        template's role, stops, max_tokens and repeat_penalty; `overrides` go to `complete`.
        The text returned starts with the template's prefill, if it has one."""
        tpl = prompts.load(template) if isinstance(template, str) else template
        prompt = tpl.render(examples, query, header=header)
        kwargs: dict[str, Any] = {
            "role": prompt.role,
            "stop": prompt.stop,
            "max_tokens": prompt.max_tokens,
            "repeat_penalty": prompt.repeat_penalty,
            "tag": tag,
        }
        if prompt.grammar:
            kwargs["grammar"] = prompt.grammar
        kwargs.update(overrides)
        done = self.complete(prompt.text, **kwargs)
        return replace(done, text=prompt.prefill + done.text) if prompt.prefill else done

    async def acomplete(self, prompt: str, **kwargs: Any) -> Completion:
        """`complete` off the event loop (for async routes)."""
        import anyio.to_thread

        return await anyio.to_thread.run_sync(partial(self.complete, prompt, **kwargs))

    async def achat(self, messages: Sequence[Mapping[str, str]], **kwargs: Any) -> Completion:
        import anyio.to_thread

        return await anyio.to_thread.run_sync(partial(self.chat, messages, **kwargs))

    async def arun(self, template: str, examples: Any, query: Mapping[str, Any], **kwargs: Any) -> Completion:
        import anyio.to_thread

        return await anyio.to_thread.run_sync(partial(self.run, template, examples, query, **kwargs))

    def usage(self, *, tag: str | None = None) -> UsageSummary:
        """Token and cache sums by role, from the store (all processes sharing it)."""
        return self.store.usage(tag=tag) if self.store is not None else UsageSummary()

    def completion_key(
        self,
        prompt: str,
        *,
        role: str = "",
        stop: Sequence[str] | None = None,
        max_tokens: int = 256,
        temperature: float = 0.0,
        top_p: float | None = None,
        seed: int | None = None,
        repeat_penalty: float | None = None,
        cache: bool | None = None,
        tag: str | None = None,
        timeout_s: float | None = None,
        grammar: str | None = None,
    ) -> str | None:
        """The cache key `complete(prompt, ...)` with these arguments uses, None when that call
        is not cached: what a meter needs to charge a cache hit what its first call took
        (`app.evaluation.solvers.MeteredLLM`). `role`, `tag` and `timeout_s` do not change it."""
        params = self._params(stop, max_tokens, temperature, top_p, seed, repeat_penalty, grammar)
        if not self._cached(cache, temperature):
            return None
        if self.api == "chat":
            return cache_key(self.model, "chat", _continue_messages(prompt), params)
        return cache_key(self.model, "completion", prompt, params)

    def describe(self) -> dict[str, Any]:
        return {"model": self.model, "base_url": self.client.base_url, "api": self.api, "dialect": self.dialect,
                "cut_loops": self.cut_loops}

    # -- internals --------------------------------------------------------------------------

    def _params(self, stop, max_tokens, temperature, top_p, seed, repeat_penalty,
                grammar=None) -> dict[str, Any]:
        if max_tokens < 1:
            raise ValueError("max_tokens must be >= 1")
        params: dict[str, Any] = {"max_tokens": int(max_tokens), "temperature": float(temperature)}
        if stop:
            params["stop"] = list(stop)
        if top_p is not None:
            params["top_p"] = float(top_p)
        if seed is not None:
            params["seed"] = int(seed)
        if self.dialect == "llama_cpp":
            # llama.cpp's default 1.1 penalises the repeated names code needs (it stops before `ans =`).
            params["repeat_penalty"] = 1.0 if repeat_penalty is None else float(repeat_penalty)
            params["cache_prompt"] = True
            if grammar:
                params["grammar"] = grammar
            if self.cut_loops and temperature == 0:
                params["stream"] = True
        elif self.dialect == "vllm" and repeat_penalty is not None:
            params["repetition_penalty"] = float(repeat_penalty)
        params.update(self.extra_body)
        return params

    def _cached(self, cache: bool | None, temperature: float) -> bool:
        """Whether a call goes through the cache: `cache` if given, else temperature 0."""
        return self.store is not None and (cache if cache is not None else (self.cache_enabled and temperature == 0))

    def _call(self, kind, prompt, params, *, role, cache, temperature, tag, timeout_s) -> Completion:
        key = cache_key(self.model, kind, prompt, params) if self._cached(cache, temperature) else None
        started = time.monotonic()
        if key is not None:
            hit = self._cache_get(key)
            if hit is not None:
                latency = time.monotonic() - started
                self._account(CallRecord(role, self.model, kind, 0, 0, latency * 1000, True, key, tag=tag))
                return Completion(hit.text, Usage(hit.prompt_tokens, hit.completion_tokens), True, self.model,
                                  role, hit.finish_reason, latency)  # fmt: skip
        body = {"model": self.model, ("prompt" if kind == "completion" else "messages"): prompt, **params}
        try:
            if body.get("stream"):
                data = self._streamed(kind, prompt, body, timeout_s)
            elif kind == "completion":
                data = self.client.completions(body, timeout_s=timeout_s)
            else:
                data = self.client.chat_completions(body, timeout_s=timeout_s)
            text, finish, usage = _parse(data, kind, self.client.base_url)
        except LLMError as exc:
            latency = time.monotonic() - started
            self._account(CallRecord(role, self.model, kind, 0, 0, latency * 1000, False, key, ok=False,
                                     error=f"{type(exc).__name__}: {exc}"[:500], tag=tag))  # fmt: skip
            raise
        text = _cut_at_stop(text, params.get("stop") or ())
        latency = time.monotonic() - started
        self._account(CallRecord(role, self.model, kind, usage.prompt_tokens, usage.completion_tokens,
                                 latency * 1000, False, key, tag=tag))  # fmt: skip
        if key is not None:
            entry = CachedCompletion(text, finish, usage.prompt_tokens, usage.completion_tokens)
            self._cache_put(key, entry, role=role, prompt=prompt, params=params)
        return Completion(text, usage, False, self.model, role, finish, latency)

    def _streamed(self, kind: str, prompt: Any, body: dict[str, Any], timeout_s: float | None) -> dict[str, Any]:
        """The call streamed and cut at a loop; the tokens it used counted by the server when
        the stream carried no usage (llama-cpp-python sends none, and a cut stream never ends)."""
        path = "/completions" if kind == "completion" else "/chat/completions"
        data = self.client.stream(path, body, should_stop=lambda text: find_loop(text) is not None,
                                  timeout_s=timeout_s)
        choice = data["choices"][0]
        if not data.get("cut") and choice.get("finish_reason") is None:
            # ended early without a reason: a llama-cpp-python server started without
            # `--interrupt_requests false` ends a stream when another request waits
            log.warning("%s ended a stream early; asking again without streaming", self.client.base_url)
            plain = {k: v for k, v in body.items() if k != "stream"}
            if kind == "completion":
                return self.client.completions(plain, timeout_s=timeout_s)
            return self.client.chat_completions(plain, timeout_s=timeout_s)
        generated = choice["text"]
        if data.get("cut"):
            choice["text"] = cut_loop(generated) or generated
            choice["message"]["content"] = choice["text"]
        if not data.get("usage"):
            asked = prompt if isinstance(prompt, str) else "\n".join(m["content"] for m in prompt)
            # the tokenizer adds what begins every prompt (Gemma's <bos>): not generated
            if self._count_overhead is None:
                self._count_overhead = self.client.count_tokens("") or 0
            done = (self.client.count_tokens(generated) or 0) - self._count_overhead if generated else 0
            data["usage"] = {"prompt_tokens": self.client.count_tokens(asked) or 0,
                             "completion_tokens": max(0, done)}
        return data

    def _cache_get(self, key: str) -> CachedCompletion | None:
        try:
            return self.store.cache_get(key)
        except Exception:  # noqa: BLE001 - a broken cache must not break the call
            log.exception("LLM cache read failed")
            return None

    def _cache_put(self, key: str, entry: CachedCompletion, **details: Any) -> None:
        try:
            self.store.cache_put(key, self.model, entry, **details)
        except Exception:  # noqa: BLE001
            log.exception("LLM cache write failed")

    def _account(self, call: CallRecord) -> None:
        metrics.record_llm_call(call.role, ok=call.ok, cached=call.cached,
                                prompt_tokens=call.prompt_tokens,
                                completion_tokens=call.completion_tokens,
                                latency_s=call.latency_ms / 1000.0)
        with self._counters_lock:
            c = self.counters
            if not call.ok:
                c.errors += 1
            elif call.cached:
                c.hits += 1
            else:
                c.misses += 1
            c.prompt_tokens += call.prompt_tokens
            c.completion_tokens += call.completion_tokens
            c.calls_by_role[call.role] = c.calls_by_role.get(call.role, 0) + 1
        if self.store is not None:
            try:
                self.store.record(call)
            except Exception:  # noqa: BLE001
                log.exception("LLM call accounting failed")


def _continue_messages(prompt: str) -> list[dict[str, str]]:
    """A few-shot completion prompt as a chat-only endpoint gets it (EXEMPLAR_LLM_API=chat)."""
    return [{"role": "system", "content": CHAT_CONTINUE_SYSTEM}, {"role": "user", "content": prompt}]


def _parse(data: dict[str, Any], kind: str, endpoint: str) -> tuple[str, str | None, Usage]:
    choice = data["choices"][0]
    if kind == "completion":
        text = choice.get("text")
    else:
        text = (choice.get("message") or {}).get("content")
    if text is None:
        text = ""
    if not isinstance(text, str):
        raise LLMBadResponse(f"{endpoint}: completion text is {type(text).__name__}, not a string", endpoint=endpoint)
    usage = data.get("usage") or {}
    try:
        counted = Usage(int(usage.get("prompt_tokens") or 0), int(usage.get("completion_tokens") or 0))
    except (TypeError, ValueError) as exc:
        raise LLMBadResponse(f"{endpoint}: 'usage' token counts are not integers", endpoint=endpoint) from exc
    finish = choice.get("finish_reason")
    return text, (str(finish) if finish is not None else None), counted


def _cut_at_stop(text: str, stops: Sequence[str]) -> str:
    """Servers strip the stop they hit; some ignore stops (or the chat path): cut here too."""
    cut = len(text)
    for stop in stops:
        at = text.find(stop)
        if at != -1:
            cut = min(cut, at)
    return text[:cut]
