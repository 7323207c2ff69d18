import pytest


@pytest.fixture(scope="module")
def sandbox():
    """A real sandbox: the stages run their programs where LLM output would run."""
    from app.sandbox import Sandbox

    with Sandbox(workers=1) as pool:
        yield pool
