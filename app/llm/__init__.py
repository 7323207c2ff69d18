"""The LLM layer: one small API over any OpenAI-compatible endpoint, cached and counted.

Calling it (any package; `role` is what token accounting groups by):

    llm = services.llm.get()         # the process's LLM (`app.services.Services`), built from the
                                     # EXEMPLAR_LLM_* settings on first use; starts the embedded
                                     # Gemma 3 270M if no endpoint is set
    done = llm.complete("Question: 2 + 3?\\n# Python code, return ans\\n",
                        role="code_generation", stop=["\\n\\n"], max_tokens=64)
    done.text, done.usage.prompt_tokens, done.cached

    # a role's prompt template from app/llm/prompts/<name>.toml, with its stops and limits
    done = llm.run("code_pot", examples=[{"question": "...", "answer": "ans = ..."}],
                   query={"question": "..."})
    llm.usage().as_dict()            # tokens, latency, cache hits/misses by role

`LLMProvider` is the one way to get the configured LLM. A process (the API, a worker, a CLI
command) holds one in its `app.services.Services`: it starts the LLM on first `provider.get()`
and stops it on `provider.close()`. A route takes it with `app.api.deps.LLMDep`; a one-off tool
without `Services` says `with LLMProvider(get_settings().llm) as provider: llm = provider.get()`.
`LLM(client, model=...)` wraps a client directly (tests, around a scripted server).

Failures are typed (`app.llm.errors`): `LLMUnavailable` (down, 5xx, 429 after retries),
`LLMTimeout` (slow: no answer within EXEMPLAR_LLM_TIMEOUT_S, retries included),
`LLMBadResponse` (garbage), `LLMRequestRejected` (4xx); each has `http_status` for the API.

Calls at temperature 0 are cached in the database (`llm_cache`, keyed by a hash of model,
prompt and parameters); every call is logged in `llm_calls` (role, tokens, latency, cached,
tag). Pass `tag=` (a job or benchmark run id) to sum one run's cost: `llm.usage(tag=...)`.
See docs/llm.md for the settings and for pointing at a real endpoint.
"""

from app.llm.client import OpenAICompatClient
from app.llm.completion import LLM, Completion, Usage
from app.llm.embedded import EmbeddedServer
from app.llm.errors import (
    LLMBadResponse,
    LLMError,
    LLMRateLimited,
    LLMRequestRejected,
    LLMTimeout,
    LLMUnavailable,
)
from app.llm.factory import LLMProvider
from app.llm.prompts import Prompt, PromptTemplate, render
from app.llm.store import CallRecord, LLMStore, MemoryLLMStore, UsageSummary

__all__ = [
    "LLM",
    "CallRecord",
    "Completion",
    "EmbeddedServer",
    "LLMBadResponse",
    "LLMError",
    "LLMProvider",
    "LLMRateLimited",
    "LLMRequestRejected",
    "LLMStore",
    "LLMTimeout",
    "LLMUnavailable",
    "MemoryLLMStore",
    "OpenAICompatClient",
    "Prompt",
    "PromptTemplate",
    "Usage",
    "UsageSummary",
    "render",
]
