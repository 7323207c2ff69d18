"""`exemplar llm-server --host 0.0.0.0` (the compose stack's llm service) listens on every
interface and still probes itself on loopback."""

from __future__ import annotations

from app.llm.embedded import EmbeddedServer


def _flag(argv: list[str], name: str) -> str:
    return argv[argv.index(name) + 1]


def test_default_is_loopback_only():
    server = EmbeddedServer("/models/m.gguf", port=8931)
    assert _flag(server.command(), "--host") == "127.0.0.1"
    assert server.base_url == "http://127.0.0.1:8931/v1"


def test_every_interface_is_reached_on_loopback():
    server = EmbeddedServer("/models/m.gguf", port=8080, host="0.0.0.0")
    assert _flag(server.command(), "--host") == "0.0.0.0"
    assert server.base_url == "http://127.0.0.1:8080/v1"


def test_a_named_address_is_used_for_both():
    server = EmbeddedServer("/models/m.gguf", port=8080, host="10.0.0.5")
    assert _flag(server.command(), "--host") == "10.0.0.5"
    assert server.base_url == "http://10.0.0.5:8080/v1"
