"""The client as a user installs it: `pip install ./clients/python[langchain,dspy]` into a fresh
venv (nothing of the service in it), then the client, the LangChain selector in a
FewShotPromptTemplate and the DSPy module against the service on loopback with API keys on
(drive_adapters.py); and a client generated from openapi.yaml by openapi-python-client
running a user's whole flow (drive_generated.py). Both venvs come from the package index
(EXEMPLAR_TEST_CLIENT_VENV / EXEMPLAR_TEST_GENERATOR_VENV reuse a built one)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

from app.store.migrate import upgrade
from tests.integration.api.serving import serve
from tests.integration.clients.helpers import CLIENT_DIR, OPENAPI, admin_key, fresh_venv, worker

pytestmark = [pytest.mark.slow]
HERE = Path(__file__).resolve().parent
WAIT_S = "120"


@pytest.fixture
def stack(tmp_path, fake_llm_server):
    """(base URL, admin key, fake LLM): the API with keys on and a worker, on a fresh SQLite
    database, the scripted LLM server as their LLM."""
    url = f"sqlite:///{tmp_path / 'clients.db'}"
    upgrade(url)
    key = admin_key(url)
    env = {"EXEMPLAR_AUTH": "on", "EXEMPLAR_LLM_BASE_URL": fake_llm_server.base_url,
           "EXEMPLAR_LLM_MODEL": "fake-model", "EXEMPLAR_JOB_WAIT_TIMEOUT_S": WAIT_S,
           "EXEMPLAR_RATE_LIMIT_PER_MINUTE": "0"}
    with serve(url, env=env) as server, worker(url, tmp_path / "worker.log", env=env):
        yield server.base_url, key, fake_llm_server
        log = server.log()
    assert "Traceback" not in log, log[-6000:]


def _run(py: Path, script: Path, base_url: str, key: str, cwd: Path, *extra: str) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["EXEMPLAR_API_KEY"] = key
    proc = subprocess.run([str(py), str(script), base_url, *extra], capture_output=True, text=True,
                          timeout=900, env=env, cwd=cwd)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-8000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_installed_client_and_its_adapters(stack, tmp_path):
    base_url, key, _llm = stack
    source = tmp_path / "client-src"  # a copy: installing writes build/ next to the sources
    shutil.copytree(CLIENT_DIR, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    py = fresh_venv(tmp_path / "venv", f"{source}[langchain,dspy]", reuse_env="EXEMPLAR_TEST_CLIENT_VENV")
    seen = _run(py, HERE / "drive_adapters.py", base_url, key, tmp_path)
    assert seen["langchain_fixed"] and seen["dspy_demos"]


def test_a_generated_client_runs_a_users_whole_flow(stack, tmp_path):
    base_url, key, llm = stack
    py = fresh_venv(tmp_path / "gen-venv", "openapi-python-client==0.29.1",
                    reuse_env="EXEMPLAR_TEST_GENERATOR_VENV")
    subprocess.run([str(py), "-m", "openapi_python_client", "generate", "--path", str(OPENAPI),
                    "--output-path", str(tmp_path / "generated"), "--meta", "none"],
                   check=True, timeout=300, cwd=tmp_path, capture_output=True)
    llm.reply("ans = 12 * 5")  # the math solve's program
    seen = _run(py, HERE / "drive_generated.py", base_url, key, tmp_path, str(tmp_path / "generated"))
    assert seen["solve"]["ans"] == 60 and seen["tabletop"]["status"] == "succeeded"


def test_the_committed_models_are_generated_from_openapi_yaml(tmp_path):
    """clients/python/src/exemplar_client/models.py is what scripts/generate_models.py makes of
    openapi.yaml now (run the script after `exemplar openapi`)."""
    py = fresh_venv(tmp_path / "models-venv", "datamodel-code-generator==0.114.0", "black==26.12.0",
                    "isort==8.0.1", "pyyaml", reuse_env="EXEMPLAR_TEST_GENERATOR_VENV")
    committed = (CLIENT_DIR / "src" / "exemplar_client" / "models.py").read_text()
    script = tmp_path / "generate_models.py"
    shutil.copy(CLIENT_DIR / "scripts" / "generate_models.py", script)
    code = (f"import sys; sys.path.insert(0, {str(tmp_path)!r}); import generate_models as g; "
            f"from pathlib import Path; sys.stdout.write(g.render(Path({str(OPENAPI)!r})))")
    fresh = subprocess.run([str(py), "-c", code], check=True, capture_output=True, text=True,
                           timeout=300).stdout
    assert fresh == committed, "models.py is stale: run clients/python/scripts/generate_models.py"
