"""Streamed greedy calls cut where the text starts to loop (EXEMPLAR_LLM_CUT_LOOPS)."""

from __future__ import annotations

import json

import httpx

from app.llm import LLM, MemoryLLMStore, OpenAICompatClient

LOOP_LINE = "cost_of_t_shirt = 36\n"


def sse(*pieces: str, finish: str | None = "length", usage: dict | None = None) -> bytes:
    events = [{"choices": [{"text": p, "index": 0, "finish_reason": None}]} for p in pieces]
    events.append({"choices": [{"text": "", "index": 0, "finish_reason": finish}]})
    if usage:
        events.append({"choices": [], "usage": usage})
    body = "".join(f"data: {json.dumps(e)}\n\n" for e in events) + "data: [DONE]\n\n"
    return body.encode()


class Server:
    """A llama-cpp-python lookalike: streams `pieces`, counts tokens as words + 1 (<bos>)."""

    def __init__(self, pieces, *, finish="length", usage=None):
        self.pieces, self.finish, self.usage = pieces, finish, usage
        self.bodies: list[dict] = []
        self.pieces_read = 0

    def __call__(self, request: httpx.Request) -> httpx.Response:
        body = json.loads(request.content)
        self.bodies.append(body)
        if request.url.path == "/extras/tokenize/count":
            return httpx.Response(200, json={"count": len(body["input"].split()) + 1})
        if not body.get("stream"):
            return httpx.Response(200, json={"choices": [{"text": "".join(self.pieces), "finish_reason": "stop"}],
                                             "usage": {"prompt_tokens": 5, "completion_tokens": 9}})
        server = self

        class Events(httpx.SyncByteStream):
            def __iter__(self):
                for line in sse(*server.pieces, finish=server.finish, usage=server.usage).split(b"\n\n"):
                    if line:
                        server.pieces_read += 1
                        yield line + b"\n\n"

        return httpx.Response(200, stream=Events(), headers={"content-type": "text/event-stream"})


def make(server: Server, **kwargs) -> tuple[LLM, MemoryLLMStore]:
    store = MemoryLLMStore()
    client = OpenAICompatClient("http://llm.test/v1", timeout_s=5, retries=0,
                                transport=httpx.MockTransport(server))
    return LLM(client, model="m", store=store, dialect="llama_cpp", cut_loops=True, **kwargs), store


def test_a_looping_answer_is_cut_to_one_copy_and_the_rest_is_never_read():
    server = Server(["a = 1\n"] + [LOOP_LINE] * 40)
    llm, _ = make(server)
    done = llm.complete("Q: ?\n", role="code_generation", max_tokens=256)
    assert done.text == "a = 1\n" + LOOP_LINE
    assert done.finish_reason == "cut"
    assert server.pieces_read < 10  # stopped reading after a few copies, not 40
    generated = "a = 1\n" + LOOP_LINE * (server.pieces_read - 1)
    # counted by the server's tokenizer, less the <bos> it adds to every text
    assert done.usage.prompt_tokens == 3 and done.usage.completion_tokens == len(generated.split())


def test_an_answer_that_does_not_loop_is_kept_whole_with_the_servers_usage():
    server = Server(["a = 1\n", "ans = a\n"], finish="stop", usage={"prompt_tokens": 7, "completion_tokens": 4})
    llm, store = make(server)
    done = llm.complete("Q: ?\n", role="code_generation", max_tokens=256)
    assert (done.text, done.finish_reason) == ("a = 1\nans = a\n", "stop")
    assert (done.usage.prompt_tokens, done.usage.completion_tokens) == (7, 4)
    assert server.bodies[0]["stream"] is True
    again = llm.complete("Q: ?\n", role="code_generation", max_tokens=256)
    assert again.cached and again.text == done.text


def test_sampled_calls_are_not_streamed():
    server = Server(["x\n"])
    llm, _ = make(server)
    llm.complete("Q", role="r", temperature=0.7)
    assert "stream" not in server.bodies[0]


def test_a_stream_the_server_ends_without_a_reason_is_asked_again_unstreamed():
    server = Server(["a = 1\n"], finish=None)
    llm, _ = make(server)
    done = llm.complete("Q", role="r")
    assert [("stream" in b) for b in server.bodies] == [True, False]
    assert (done.text, done.finish_reason, done.usage.completion_tokens) == ("a = 1\n", "stop", 9)


def test_cutting_is_off_for_other_dialects_and_when_disabled():
    server = Server(["x\n"])
    client = OpenAICompatClient("http://llm.test/v1", retries=0, transport=httpx.MockTransport(server))
    assert not LLM(client, model="m", dialect="openai", cut_loops=True).cut_loops
    off = LLM(client, model="m", dialect="llama_cpp", cut_loops=False)
    off.complete("Q", role="r")
    assert "stream" not in server.bodies[0]
    assert off.describe()["cut_loops"] is False


def test_a_counting_loop_is_cut_after_its_last_whole_line():
    lines = [f"answer = answer + {i}\n" for i in range(1, 40)]
    server = Server(["answer = 0\n"] + lines)
    llm, _ = make(server)
    done = llm.complete("Q", role="code_generation")
    assert done.finish_reason == "cut"
    assert done.text == "answer = 0\n" + "".join(lines[:8])  # 8 lines of one shape, then cut


def programs_people_wrote() -> list[str]:
    """The seed pools' programs and the public prompts' (PoT's and Code as Policies')."""
    from pathlib import Path

    from app.config import PROJECT_ROOT, get_settings

    data = Path(get_settings().paths.data_dir)
    programs = []
    for path in [*sorted((PROJECT_ROOT / "app" / "seeds").glob("*.jsonl")), *sorted((data / "pot").glob("*.jsonl"))]:
        programs += [json.loads(line)["answer"] for line in path.read_text().splitlines() if line.strip()]
    programs += [p.read_text() for p in sorted((data / "cap").glob("*.txt"))]
    return programs


def test_no_program_people_wrote_is_cut_at_any_line():
    from app.core.repetition import find_loop

    programs = programs_people_wrote()
    assert len(programs) > 30
    for program in programs:
        for end in [i + 1 for i, ch in enumerate(program) if ch == "\n"] + [len(program)]:
            assert find_loop(program[:end]) is None, program[:end][-300:]


def test_an_enumeration_is_cut_after_eight_lines():
    from app.core.repetition import cut_loop

    ordinals = ["first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth"]
    text = "num_copies = 10\n" + "".join(f"{o}_record_cost = 10 * 0.88\n" for o in ordinals) + "ninth_re"
    cut = cut_loop(text)
    assert cut is not None and cut.splitlines()[-1] == "eighth_record_cost = 10 * 0.88"
