"""The seams between the service's parts, as Protocols: what a caller may rely on, and what a
test double or another implementation must provide.

- `Encoder`: a sentence encoder. `app.embedders.loading.Embedder` (torch), `OpenVINOEmbedder`,
  `RemoteEmbedder` and the `MicroBatcher` around any of them (`app/embedders/`).
- `LanguageModel`: one configured LLM (`app.llm.LLM`); `LLMSource` hands it out, starting it on
  first use (`app.llm.LLMProvider`, the one `Services.llm` holds).
- `ProgramRunner`: runs a program in the sandbox and returns a `RunResult`
  (`app.sandbox.Sandbox`, and the `RoutedSandbox` of the math sandbox).
- `JobHandler`: runs one job (`app.jobs.registry.register_handler`, `app/job_kinds.py`).

They are structural: an implementation does not inherit from them. Only `TYPE_CHECKING`
imports below, so importing this module loads no model, sandbox or database driver.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    import numpy as np

    from app.jobs.registry import JobContext, JobOutput
    from app.llm.completion import Completion
    from app.llm.prompts import PromptTemplate
    from app.llm.store import UsageSummary
    from app.sandbox.host import RunResult

# A program's calls to the host (child LLM programs, action reports): (name, args, kwargs) ->
# the answer sent back into the sandbox (the same shape as `app.sandbox.host.HostHandler`).
HostHandler = Callable[[str, list[Any], dict[str, Any]], Any]


class Encoder(Protocol):
    """Texts in, (len(texts), dim) float32 rows of unit length out."""

    @property
    def name(self) -> str:
        """The model's name, recorded with every vector it made (a pool's `embedding_model`)."""
        ...

    @property
    def dim(self) -> int: ...

    def encode(self, texts: list[str]) -> np.ndarray: ...

    def encode_one(self, text: str) -> np.ndarray: ...


class LanguageModel(Protocol):
    """A completion endpoint behind a cache and an accounting log (`app.llm.LLM`)."""

    @property
    def model(self) -> str: ...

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
    ) -> Completion: ...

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
    ) -> Completion: ...

    def run(
        self,
        template: str | PromptTemplate,
        examples: Sequence[Mapping[str, Any]] | None,
        query: Mapping[str, Any],
        *,
        header: str | None = None,
        tag: str | None = None,
        **overrides: Any,
    ) -> Completion: ...

    def usage(self, *, tag: str | None = None) -> UsageSummary: ...

    def describe(self) -> dict[str, Any]: ...

    def close(self) -> None: ...


class LLMSource(Protocol):
    """Hands out the process's LLM, built on first `get()` (`app.llm.LLMProvider`)."""

    @property
    def endpoint(self) -> str: ...

    @property
    def started(self) -> bool: ...

    def get(self) -> LanguageModel: ...

    def start(self) -> bool: ...

    def readiness(self) -> dict[str, Any]: ...

    def close(self) -> None: ...


class ProgramRunner(Protocol):
    """Runs untrusted programs in warm sandboxes, from any number of threads; a failing program
    is a `RunResult` with an error, never a raise (`SandboxUnavailable` when it cannot run)."""

    @property
    def workers(self) -> int: ...

    @property
    def max_output_chars(self) -> int: ...

    def start(self) -> ProgramRunner: ...

    def run(
        self,
        code: str,
        *,
        timeout_s: float | None = None,
        context: dict[str, Any] | None = None,
        host_handler: HostHandler | None = None,
    ) -> RunResult: ...

    def status(self) -> dict[str, Any]: ...

    def close(self) -> None: ...


class JobHandler(Protocol):
    """Runs one job: its result, or a `JobOutput` when it has images. Raises `JobCancelled` to
    stop for a cancel, `RetryableJobError` for a failure worth another attempt."""

    def __call__(self, ctx: JobContext, /) -> dict[str, Any] | JobOutput: ...
