"""One real sandbox pool shared by the sandbox integration tests."""

import pytest

from app.sandbox import Sandbox


@pytest.fixture(scope="session")
def sandbox_pool():
    with Sandbox(workers=2, timeout_s=5.0, memory_mb=512) as pool:
        yield pool
